//! Stored models' default representations, kept once encoded, so that a GET of a model that has
//! not changed is a lookup rather than a database round trip and a decode and encode.
//!
//! Every entry carries the generation it was read in; a write that can change a model's view
//! (a rename, notes, tags, deleting a model or the log it names) starts a new generation before
//! it is answered, so the writer's next GET reads the database again. Writes by another process
//! on the same SQLite file are seen by a watcher of SQLite's `data_version`, which changes
//! whenever any other connection commits: they invalidate the cache within one poll
//! ([`WATCH_EVERY`]). On PostgreSQL, where several instances share the database and none sees
//! another's writes, the cache is off. What is kept is bounded in bytes: a representation
//! leaves out the result's long arrays, so it is a few KB, and the models themselves (whose
//! arrays can be megabytes) are not kept. Beside each representation, the model's transfer
//! function is kept under the same rules (a model's system never changes once stored), so a
//! step response, a Bode plot or a simulation starts from it without a round trip either.

use crate::log::FlightLog;
use crate::model::TransferFunction;
use crate::store::Db;
use axum::body::Bytes;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, RwLock};
use std::time::Duration;
use tokio::sync::watch;

/// The most bytes of representations kept by default (`QUADID_MODEL_CACHE_MB`); one that
/// would pass the budget empties the cache first.
pub const BUDGET_BYTES: usize = 32 << 20;

/// How often the watcher asks SQLite whether another connection committed.
pub const WATCH_EVERY: Duration = Duration::from_millis(5);

pub struct ModelCache {
    enabled: bool,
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
    /// A cache for `db` of at most `budget` bytes: on for SQLite, off (never holding anything)
    /// for PostgreSQL or a budget of 0.
    pub fn for_db(db: &Db, budget: usize) -> Self {
        Self {
            enabled: matches!(db, Db::Sqlite(_)) && budget > 0,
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
        if !self.enabled {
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
        if !self.enabled || generation != self.generation() || bytes > self.budget {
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

    /// Whether nothing is kept (then nothing can be stale).
    fn is_empty(&self) -> bool {
        let entries = self.entries.read().unwrap_or_else(|e| e.into_inner());
        entries.by_id.is_empty() && entries.tfs.is_empty()
    }
}

/// Until `stop`, polls SQLite's `data_version` on a connection of its own every
/// [`WATCH_EVERY`] while anything is kept, and invalidates the state's model cache when
/// another connection (another process's, or this one's pool) has committed. On PostgreSQL it
/// returns at once. Should the watch fail (the file gone), the cache is switched off by
/// invalidating it on every poll.
pub async fn watch_commits(state: super::AppState, mut stop: watch::Receiver<bool>) {
    let Db::Sqlite(pool) = &state.db else {
        return;
    };
    use sqlx::ConnectOptions;
    let mut own = pool.connect_options().connect().await.ok();
    let mut last = None;
    let mut tick = tokio::time::interval(WATCH_EVERY);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            _ = stop.wait_for(|stopped| *stopped) => return,
        }
        // An idle server with nothing kept does not poll. The first poll after a pause
        // compares with the version before it, so a commit made meanwhile still invalidates.
        if state.models.is_empty() {
            continue;
        }
        let version: Option<i64> = match own.as_mut() {
            Some(conn) => sqlx::query_scalar("PRAGMA data_version")
                .fetch_one(&mut *conn)
                .await
                .ok(),
            None => None,
        };
        if version.is_none() || version != last {
            state.models.invalidate();
        }
        last = version;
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
