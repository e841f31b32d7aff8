//! Stored models' default representations, kept once encoded, so that a GET of a model that has
//! not changed is a lookup rather than a database round trip and a decode and encode.
//!
//! Every entry carries the generation it was read in; a write that can change a model's view
//! (a rename, notes, tags, deleting a model or the log it names) starts a new generation before
//! it is answered, so the writer's next GET reads the database again. Writes by another process
//! are heard of by a watcher (`watch_commits`), and let everything kept go:
//! - on SQLite, whenever the file's `data_version` says another connection committed and the
//!   database's count of changes to models (`model_changes`, kept by triggers) has moved, so
//!   that the inserts of fits and uploads, which change no stored model, keep what is kept;
//!   within one poll ([`WATCH_EVERY`]);
//! - on PostgreSQL, where several instances share the database, by the notification the same
//!   triggers send on [`CHANNEL`] at each such commit, heard on a connection of the watcher's
//!   own. Until it listens, and from the moment its connection is lost until it listens again,
//!   nothing is kept or answered from the cache.
//!
//! What is kept is bounded in bytes: a representation leaves out the result's long arrays, so
//! it is a few KB, and the models themselves (whose arrays can be megabytes) are not kept.
//! Beside each representation, the model's transfer function is kept under the same rules (a
//! model's system never changes once stored), so a step response, a Bode plot or a simulation
//! starts from it without a round trip either.

use crate::log::FlightLog;
use crate::model::TransferFunction;
use crate::store::Db;
use axum::body::Bytes;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, RwLock};
use std::time::Duration;
use tokio::sync::watch;

/// The most bytes of representations kept by default (`QUADID_MODEL_CACHE_MB`); one that
/// would pass the budget empties the cache first.
pub const BUDGET_BYTES: usize = 32 << 20;

/// How often the watcher asks SQLite whether another connection committed.
pub const WATCH_EVERY: Duration = Duration::from_millis(5);

/// The PostgreSQL channel the triggers of `migrations/postgres` announce changes to models on.
pub const CHANNEL: &str = "quadid_model_changes";

pub struct ModelCache {
    enabled: bool,
    /// Whether changes made elsewhere are being heard of: false on PostgreSQL until the
    /// watcher listens, and while it has lost its connection.
    live: AtomicBool,
    /// The most bytes kept.
    budget: usize,
    generation: AtomicU64,
    entries: RwLock<Entries>,
}

/// The representations and transfer functions kept, each with the generation it was read
/// in, and their bytes.
#[derive(Default)]
struct Entries {
    by_id: HashMap<i64, (u64, Bytes)>,
    tfs: HashMap<i64, (u64, TransferFunction)>,
    bytes: usize,
}

/// What the cache keeps of a model (its representation, its transfer function): its size
/// and where it is kept.
trait Kept: Clone {
    fn bytes(&self) -> usize;
    fn of(entries: &Entries) -> &HashMap<i64, (u64, Self)>;
    fn of_mut(entries: &mut Entries) -> &mut HashMap<i64, (u64, Self)>;
}

impl Kept for Bytes {
    fn bytes(&self) -> usize {
        self.len()
    }
    fn of(entries: &Entries) -> &HashMap<i64, (u64, Self)> {
        &entries.by_id
    }
    fn of_mut(entries: &mut Entries) -> &mut HashMap<i64, (u64, Self)> {
        &mut entries.by_id
    }
}

impl Kept for TransferFunction {
    fn bytes(&self) -> usize {
        std::mem::size_of::<TransferFunction>() + 8 * (self.num().len() + self.den().len())
    }
    fn of(entries: &Entries) -> &HashMap<i64, (u64, Self)> {
        &entries.tfs
    }
    fn of_mut(entries: &mut Entries) -> &mut HashMap<i64, (u64, Self)> {
        &mut entries.tfs
    }
}

impl Entries {
    /// Room for `bytes` more within `budget`: everything is let go when they would pass it.
    fn make_room(&mut self, bytes: usize, budget: usize) {
        if self.bytes + bytes > budget {
            *self = Entries::default();
        }
        self.bytes += bytes;
    }
}

impl ModelCache {
    /// A cache for `db` of at most `budget` bytes (a budget of 0 keeps nothing). On SQLite it
    /// keeps from the start; on PostgreSQL from when [`watch_commits`] listens.
    pub fn for_db(db: &Db, budget: usize) -> Self {
        Self {
            enabled: budget > 0,
            live: AtomicBool::new(matches!(db, Db::Sqlite(_))),
            budget,
            generation: AtomicU64::new(0),
            entries: RwLock::new(Entries::default()),
        }
    }

    /// The generation a read that may fill the cache starts in: take it before reading.
    pub fn generation(&self) -> u64 {
        self.generation.load(Ordering::Acquire)
    }

    /// Model `id`'s representation, if it was kept in the current generation.
    pub fn get(&self, id: i64) -> Option<Bytes> {
        self.lookup(id)
    }

    /// Keeps `body` as model `id`'s representation, read in `generation`; nothing when a write
    /// has started a newer generation since (the body may predate it), or when the body alone
    /// is over the budget.
    pub fn put(&self, id: i64, generation: u64, body: Bytes) {
        self.keep(id, generation, body)
    }

    /// Model `id`'s transfer function, if it was kept in the current generation.
    pub fn get_tf(&self, id: i64) -> Option<TransferFunction> {
        self.lookup(id)
    }

    /// Keeps model `id`'s transfer function, read in `generation`, as [`put`](Self::put) keeps
    /// a representation.
    pub fn put_tf(&self, id: i64, generation: u64, tf: &TransferFunction) {
        self.keep(id, generation, tf.clone())
    }

    fn lookup<T: Kept>(&self, id: i64) -> Option<T> {
        if !self.keeps() {
            return None;
        }
        let now = self.generation();
        let entries = self.entries.read().unwrap_or_else(|e| e.into_inner());
        T::of(&entries)
            .get(&id)
            .filter(|(generation, _)| *generation == now)
            .map(|(_, value)| value.clone())
    }

    fn keep<T: Kept>(&self, id: i64, generation: u64, value: T) {
        let bytes = value.bytes();
        if !self.keeps() || generation != self.generation() || bytes > self.budget {
            return;
        }
        let mut entries = self.entries.write().unwrap_or_else(|e| e.into_inner());
        if let Some((_, old)) = T::of_mut(&mut entries).remove(&id) {
            entries.bytes -= old.bytes();
        }
        entries.make_room(bytes, self.budget);
        T::of_mut(&mut entries).insert(id, (generation, value));
    }

    /// Starts a new generation: everything kept so far is read again, and let go.
    pub fn invalidate(&self) {
        self.generation.fetch_add(1, Ordering::AcqRel);
        if self.enabled {
            *self.entries.write().unwrap_or_else(|e| e.into_inner()) = Entries::default();
        }
    }

    fn keeps(&self) -> bool {
        self.enabled && self.live.load(Ordering::SeqCst)
    }

    /// Whether changes made elsewhere are heard of. Going live starts a new generation first,
    /// so that nothing read while they were not (whose generation is older) is kept.
    fn set_live(&self, live: bool) {
        if live {
            self.invalidate();
            self.live.store(true, Ordering::SeqCst);
        } else {
            self.live.store(false, Ordering::SeqCst);
            self.invalidate();
        }
    }

    /// Whether nothing is kept (then nothing can be stale).
    fn is_empty(&self) -> bool {
        let entries = self.entries.read().unwrap_or_else(|e| e.into_inner());
        entries.by_id.is_empty() && entries.tfs.is_empty()
    }
}

/// Until `stop`, lets the state's model cache go whenever another connection changes a stored
/// model: on SQLite by `watch_sqlite`, on PostgreSQL by `listen_postgres`.
pub async fn watch_commits(state: super::AppState, stop: watch::Receiver<bool>) {
    match &state.db {
        Db::Sqlite(pool) => watch_sqlite(&state.models, pool, stop).await,
        Db::Postgres(pool) => listen_postgres(&state.models, pool, stop).await,
    }
}

/// Polls SQLite's `data_version` on a connection of its own every [`WATCH_EVERY`] while
/// anything is kept, and lets the cache go when another connection (another process's, or
/// this one's pool) has changed a stored model ([`Seen::changed`]). Should the watch fail (the
/// file gone), the cache is switched off by invalidating it on every poll.
async fn watch_sqlite(
    models: &ModelCache,
    pool: &sqlx::SqlitePool,
    mut stop: watch::Receiver<bool>,
) {
    use sqlx::ConnectOptions;
    let mut own = pool.connect_options().connect().await.ok();
    let mut seen = Seen::default();
    let mut tick = tokio::time::interval(WATCH_EVERY);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            _ = stop.wait_for(|stopped| *stopped) => return,
        }
        // An idle server with nothing kept does not poll. The first poll after a pause
        // compares with what was seen before it, so a change made meanwhile still
        // invalidates.
        if models.is_empty() {
            continue;
        }
        let changed = match own.as_mut() {
            Some(conn) => seen.changed(conn).await,
            None => true,
        };
        if changed {
            models.invalidate();
        }
    }
}

/// What the SQLite watcher last saw: the file's `data_version` and the count of changes to
/// models (`model_changes`, kept by the triggers of `migrations/sqlite`).
#[derive(Default)]
struct Seen {
    version: Option<i64>,
    count: Option<i64>,
}

impl Seen {
    /// Whether a stored model may have changed since the last call: the version moved (some
    /// other connection committed) and so did the count, or either could not be read. A
    /// commit of inserts alone (a fit's models, an upload's log) moves the version, not the
    /// count.
    async fn changed(&mut self, conn: &mut sqlx::SqliteConnection) -> bool {
        let version: Option<i64> = sqlx::query_scalar("PRAGMA data_version")
            .fetch_one(&mut *conn)
            .await
            .ok();
        if version.is_some() && version == self.version {
            return false;
        }
        // The count is read after the version, so a commit between the two is either counted
        // now or moves the version again for the next call.
        let count: Option<i64> = sqlx::query_scalar("SELECT count FROM model_changes WHERE id = 1")
            .fetch_one(&mut *conn)
            .await
            .ok();
        let changed = version.is_none() || count.is_none() || count != self.count;
        *self = Seen { version, count };
        changed
    }
}

/// Listens on [`CHANNEL`] on a connection of its own (not one of the pool's, which serve
/// requests) and lets the cache go at each notification. The cache is off until it listens;
/// when its connection is lost it is switched off again, and back on (everything kept before
/// let go) once a new connection listens, retried at growing intervals up to 5 s.
async fn listen_postgres(
    models: &ModelCache,
    pool: &sqlx::PgPool,
    mut stop: watch::Receiver<bool>,
) {
    let mut pause = Duration::from_millis(50);
    // Off from the start on PostgreSQL (`for_db`), and switched off below after each loss.
    loop {
        let subscribe = async {
            let own = sqlx::postgres::PgPoolOptions::new()
                .max_connections(1)
                .max_lifetime(None)
                .idle_timeout(None)
                .acquire_timeout(Duration::from_secs(10))
                .connect_with(pool.connect_options().as_ref().clone())
                .await?;
            let mut listener = sqlx::postgres::PgListener::connect_with(&own).await?;
            // A lost connection is said at once (`Ok(None)`), not mended behind our back.
            listener.eager_reconnect(false);
            listener.listen(CHANNEL).await?;
            Ok::<_, sqlx::Error>(listener)
        };
        let subscribed = tokio::select! {
            subscribed = subscribe => subscribed,
            _ = stop.wait_for(|stopped| *stopped) => return,
        };
        match subscribed {
            Ok(mut listener) => {
                models.set_live(true);
                pause = Duration::from_millis(50);
                loop {
                    tokio::select! {
                        heard = listener.try_recv() => match heard {
                            Ok(Some(_)) => models.invalidate(),
                            Ok(None) => {
                                tracing::warn!("lost the connection that hears of changes to models; the model cache is off until it is back");
                                break;
                            }
                            Err(e) => {
                                tracing::warn!(error = %e, "hearing of changes to models failed; the model cache is off until it is back");
                                break;
                            }
                        },
                        _ = stop.wait_for(|stopped| *stopped) => return,
                    }
                }
            }
            Err(e) => {
                tracing::warn!(error = %e, "cannot listen for changes to models; the model cache stays off")
            }
        }
        models.set_live(false);
        tokio::select! {
            _ = tokio::time::sleep(pause) => {}
            _ = stop.wait_for(|stopped| *stopped) => return,
        }
        pause = (pause * 2).min(Duration::from_secs(5));
    }
}

/// The most bytes of parsed logs kept ([`LogCache`]) by default (`QUADID_LOG_CACHE_MB`).
pub const LOG_BUDGET_BYTES: usize = 64 << 20;

/// Stored logs as parsed, so that fitting, simulating or comparing on a log that was read
/// before skips reading its bytes from the database and parsing them again. A stored log's
/// bytes never change, so an entry is keyed by what its parse depends on (the bytes' SHA-256,
/// the name its format is told by, the time column) and needs no invalidation: on PostgreSQL
/// and beside other processes it is as valid as on one SQLite file. Bounded in bytes like the
/// model cache; a log whose columns alone are over a quarter of the budget is not kept, and a
/// budget of 0 keeps nothing.
pub struct LogCache {
    budget: usize,
    entries: RwLock<LogEntries>,
}

impl Default for LogCache {
    fn default() -> Self {
        Self::with_budget(LOG_BUDGET_BYTES)
    }
}

#[derive(Default)]
struct LogEntries {
    by_key: HashMap<LogKey, Arc<FlightLog>>,
    bytes: usize,
}

/// What a stored log's parse depends on.
#[derive(Clone, PartialEq, Eq, Hash)]
pub struct LogKey {
    pub sha256: String,
    pub name: String,
    pub time_column: String,
}

impl LogCache {
    /// A cache of at most `budget` bytes of parsed logs.
    pub fn with_budget(budget: usize) -> Self {
        Self {
            budget,
            entries: RwLock::default(),
        }
    }

    pub fn get(&self, key: &LogKey) -> Option<Arc<FlightLog>> {
        let entries = self.entries.read().unwrap_or_else(|e| e.into_inner());
        entries.by_key.get(key).cloned()
    }

    /// Keeps `log` under `key`, unless it is too large to be worth a quarter of the budget.
    pub fn put(&self, key: LogKey, log: Arc<FlightLog>) {
        let size = footprint(&log);
        if size > self.budget / 4 {
            return;
        }
        let mut entries = self.entries.write().unwrap_or_else(|e| e.into_inner());
        if entries.by_key.contains_key(&key) {
            return;
        }
        if entries.bytes + size > self.budget {
            *entries = LogEntries::default();
        }
        entries.bytes += size;
        entries.by_key.insert(key, log);
    }
}

/// The bytes a parsed log holds: its samples and its names.
fn footprint(log: &FlightLog) -> usize {
    let names = log.column_names();
    let name_bytes: usize = names.iter().map(|n| n.len()).sum();
    (log.len() * (1 + names.len())) * std::mem::size_of::<f64>() + name_bytes + 64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cache() -> ModelCache {
        ModelCache {
            enabled: true,
            live: AtomicBool::new(true),
            budget: BUDGET_BYTES,
            generation: AtomicU64::new(0),
            entries: RwLock::new(Entries::default()),
        }
    }

    #[test]
    fn an_entry_lives_until_the_next_generation() {
        let c = cache();
        let g = c.generation();
        c.put(1, g, Bytes::from_static(b"one"));
        assert_eq!(c.get(1).as_deref(), Some(&b"one"[..]));
        assert_eq!(c.get(2), None);
        c.invalidate();
        assert_eq!(c.get(1), None);
        assert!(c.is_empty());
    }

    #[test]
    fn a_transfer_function_is_kept_as_a_body_is_and_counted_in_the_same_budget() {
        let c = cache();
        let tf = TransferFunction::with_delay(vec![2.0], vec![1.0, 3.0, 2.0], 0.1).expect("proper");
        let g = c.generation();
        c.put_tf(1, g, &tf);
        c.put_tf(1, g, &tf);
        assert_eq!(c.get_tf(1), Some(tf.clone()));
        assert_eq!(c.get_tf(2), None);
        assert_eq!(c.entries.read().expect("lock").bytes, tf.bytes());
        c.put(1, g, Bytes::from_static(b"one"));
        assert_eq!(c.entries.read().expect("lock").bytes, tf.bytes() + 3);
        // Read before a write, not kept after it; a write lets everything go.
        c.invalidate();
        c.put_tf(2, g, &tf);
        assert_eq!((c.get_tf(1), c.get_tf(2)), (None, None));
        assert!(c.is_empty());
    }

    #[test]
    fn a_body_read_before_a_write_is_not_kept_after_it() {
        let c = cache();
        let g = c.generation();
        c.invalidate();
        c.put(1, g, Bytes::from_static(b"old"));
        assert_eq!(c.get(1), None);
    }

    #[test]
    fn what_is_kept_stays_within_its_budget_and_a_disabled_cache_keeps_nothing() {
        let c = cache();
        let body = Bytes::from(vec![b'x'; BUDGET_BYTES / 3 + 1]);
        for id in 0..3 {
            c.put(id, 0, body.clone());
            // Keeping the same model again replaces it rather than counting it twice.
            c.put(id, 0, body.clone());
        }
        let entries = c.entries.read().expect("lock");
        assert!(entries.bytes <= BUDGET_BYTES);
        assert_eq!(entries.by_id.len(), 1);
        assert_eq!(entries.bytes, body.len());
        drop(entries);
        assert_eq!(c.get(2).map(|b| b.len()), Some(body.len()));
        c.put(9, 0, Bytes::from(vec![b'x'; BUDGET_BYTES + 1]));
        assert_eq!(c.get(9), None);
        let off = ModelCache {
            enabled: false,
            ..cache()
        };
        off.put(1, 0, Bytes::from_static(b"x"));
        assert_eq!(off.get(1), None);
    }

    /// A model row as a script (or another process) would insert it, returning its id.
    const INSERT_MODEL: &str = "INSERT INTO models (kind, name, method, tf, result, settings, \
        quadid_version) VALUES ('height', 'a', 'm', '{}', '{}', '{}', '0') RETURNING id";

    /// The SQLite watcher's poll, step by step against writes by another connection: inserts
    /// (a fit's models, an upload's log) move `data_version` but not the count, so what is
    /// kept stays; every change to what a representation shows (a model's row, its tags, its
    /// sources through its log's deletion, its deletion) is counted and lets it go.
    #[tokio::test]
    async fn on_sqlite_only_changes_to_stored_models_let_the_cache_go() {
        let dir = tempfile::tempdir().expect("temp dir");
        let url = dir.path().join("q.db").display().to_string();
        let Db::Sqlite(pool) = Db::connect(&url, 2).await.expect("open") else {
            unreachable!("a path is SQLite")
        };
        let Db::Sqlite(other) = Db::connect(&url, 1).await.expect("open again") else {
            unreachable!("a path is SQLite")
        };
        let mut conn = pool.acquire().await.expect("connection");
        let mut seen = Seen::default();
        assert!(
            seen.changed(&mut conn).await,
            "the first poll knows nothing yet"
        );
        assert!(!seen.changed(&mut conn).await, "nothing committed");

        let exec = |sql: &'static str| {
            let other = other.clone();
            async move {
                sqlx::query(sql).execute(&other).await.expect(sql);
            }
        };
        let id: i64 = sqlx::query_scalar(INSERT_MODEL)
            .fetch_one(&other)
            .await
            .expect("a model");
        exec("INSERT INTO logs (name, sha256, format, size, bytes, time_column, columns, samples, \
              sample_time, duration) VALUES ('l.csv', 'ab', 'csv', 1, x'00', 't', '[]', 1, 0.1, 0.1)")
        .await;
        let log: i64 = sqlx::query_scalar("SELECT id FROM logs")
            .fetch_one(&other)
            .await
            .expect("log id");
        sqlx::query(
            "INSERT INTO model_logs (model_id, position, log_id, log_name, log_sha256) \
             VALUES ($1, 0, $2, 'l.csv', 'ab')",
        )
        .bind(id)
        .bind(log)
        .execute(&other)
        .await
        .expect("a source");
        let before = seen.version;
        assert!(
            !seen.changed(&mut conn).await,
            "inserts change no stored model"
        );
        assert_ne!(seen.version, before, "the inserts were seen as commits");

        for (change, sql) in [
            ("a rename", "UPDATE models SET name = 'b'"),
            (
                "a tag",
                "INSERT INTO model_tags (model_id, tag) SELECT id, 'x' FROM models",
            ),
            ("a tag removed", "DELETE FROM model_tags"),
            ("its log deleted", "DELETE FROM logs"),
            ("its deletion", "DELETE FROM models"),
        ] {
            exec(sql).await;
            assert!(seen.changed(&mut conn).await, "{change} was missed");
            assert!(!seen.changed(&mut conn).await, "{change} seen twice");
        }
    }

    /// The PostgreSQL watcher against a real server (`QUADID_TEST_POSTGRES`): the cache is
    /// off until it listens; a model inserted by another connection keeps what is kept, a
    /// rename by it is heard at once (one notification, one new generation); when the
    /// listening connection is killed the cache goes off, and it comes back listening.
    #[tokio::test]
    async fn on_postgres_changes_to_stored_models_are_heard_and_a_lost_listener_comes_back() {
        let Some(db) = crate::store::fresh_postgres("quadid_cache").await else {
            return;
        };
        let Db::Postgres(pool) = &db else {
            unreachable!("a postgres URL")
        };
        let cache = Arc::new(ModelCache::for_db(&db, BUDGET_BYTES));
        assert!(!cache.keeps(), "off until it listens");
        let (stop, stopped) = watch::channel(false);
        let watcher = tokio::spawn({
            let (cache, pool) = (cache.clone(), pool.clone());
            async move { listen_postgres(&cache, &pool, stopped).await }
        });
        let until = |what: &'static str, cond: &dyn Fn() -> bool| {
            let started = std::time::Instant::now();
            let ok = loop {
                if cond() {
                    break true;
                }
                if started.elapsed() > Duration::from_secs(10) {
                    break false;
                }
                std::thread::sleep(Duration::from_millis(2));
            };
            assert!(ok, "not {what} after 10 s");
        };
        // A blocking wait would stall this test's single runtime thread, which the watcher
        // runs on: wait on another thread.
        let wait = |what: &'static str, cond: Box<dyn Fn() -> bool + Send>| {
            tokio::task::spawn_blocking(move || until(what, &*cond))
        };
        let c = cache.clone();
        wait("listening", Box::new(move || c.keeps()))
            .await
            .expect("wait");

        let id: i64 = sqlx::query_scalar(INSERT_MODEL)
            .fetch_one(pool)
            .await
            .expect("a model");
        let g = cache.generation();
        cache.put(id, g, Bytes::from_static(b"kept"));
        sqlx::query(INSERT_MODEL)
            .execute(pool)
            .await
            .expect("another model");
        sqlx::query("UPDATE models SET name = 'b' WHERE id = $1")
            .bind(id)
            .execute(pool)
            .await
            .expect("rename");
        let c = cache.clone();
        wait("heard", Box::new(move || c.generation() > g))
            .await
            .expect("wait");
        tokio::time::sleep(Duration::from_millis(300)).await;
        assert_eq!(cache.generation(), g + 1, "the inserts were announced too");
        assert_eq!(cache.get(id), None);

        let killed: Vec<bool> = sqlx::query_scalar(
            "SELECT pg_terminate_backend(pid) FROM pg_stat_activity \
             WHERE datname = current_database() AND query LIKE 'LISTEN%'",
        )
        .fetch_all(pool)
        .await
        .expect("terminate the listener");
        assert_eq!(killed, [true]);
        let g = cache.generation();
        // Off when the loss is seen (a new generation), on again (another) when it listens.
        let c = cache.clone();
        wait(
            "back",
            Box::new(move || c.generation() >= g + 2 && c.keeps()),
        )
        .await
        .expect("wait");
        let g = cache.generation();
        cache.put(id, g, Bytes::from_static(b"kept"));
        assert!(cache.get(id).is_some());
        sqlx::query("DELETE FROM models")
            .execute(pool)
            .await
            .expect("delete");
        let c = cache.clone();
        wait("heard again", Box::new(move || c.get(id).is_none()))
            .await
            .expect("wait");

        let _ = stop.send(true);
        watcher.await.expect("the watcher stops");
        db.close().await;
    }

    fn parsed(rows: usize) -> Arc<FlightLog> {
        let mut csv = String::from("t,h\n");
        for k in 0..rows {
            csv.push_str(&format!("{},{}\n", k as f64 * 0.01, k));
        }
        Arc::new(FlightLog::from_csv("a.csv", csv.as_bytes(), "t").expect("valid"))
    }

    fn key(sha: &str) -> LogKey {
        LogKey {
            sha256: sha.into(),
            name: "a.csv".into(),
            time_column: "t".into(),
        }
    }

    #[test]
    fn a_parsed_log_is_found_by_its_bytes_name_and_time_column_only() {
        let c = LogCache::default();
        let log = parsed(10);
        c.put(key("aa"), log.clone());
        assert!(Arc::ptr_eq(&c.get(&key("aa")).expect("kept"), &log));
        assert!(c.get(&key("bb")).is_none());
        let other_time = LogKey {
            time_column: "h".into(),
            ..key("aa")
        };
        assert!(c.get(&other_time).is_none());
        let other_name = LogKey {
            name: "a.mat".into(),
            ..key("aa")
        };
        assert!(c.get(&other_name).is_none());
    }

    #[test]
    fn parsed_logs_kept_stay_within_their_budget() {
        let c = LogCache::default();
        // 2 columns of 8 bytes: a log of this many rows is just under a quarter of the budget.
        let rows = LOG_BUDGET_BYTES / 4 / 16 - 64;
        let log = parsed(rows);
        assert!(footprint(&log) <= LOG_BUDGET_BYTES / 4);
        for i in 0..9 {
            c.put(key(&format!("{i}")), log.clone());
            let entries = c.entries.read().expect("lock");
            assert!(
                entries.bytes <= LOG_BUDGET_BYTES,
                "{} bytes kept",
                entries.bytes
            );
            assert_eq!(entries.bytes, entries.by_key.len() * footprint(&log));
        }
        assert!(c.get(&key("8")).is_some());
        let huge = parsed(LOG_BUDGET_BYTES / 4 / 16 + 64);
        c.put(key("huge"), huge);
        assert!(c.get(&key("huge")).is_none());
        let off = LogCache::with_budget(0);
        off.put(key("aa"), parsed(10));
        assert!(off.get(&key("aa")).is_none());
    }
}
