//! Stored models as loaded, and their default representations once encoded, so that a GET of a
//! model that has not changed (or a simulation of it) is a lookup rather than a database round
//! trip and a decode and encode.
//!
//! Every entry carries the generation it was read in; a write that can change a model's view
//! (a rename, notes, tags, deleting a model or the log it names) starts a new generation before
//! it is answered, so the writer's next GET reads the database again. Writes by another process
//! on the same SQLite file are seen by a watcher of SQLite's `data_version`, which changes
//! whenever any other connection commits: they invalidate the cache within one poll
//! ([`WATCH_EVERY`]). On PostgreSQL, where several instances share the database and none sees
//! another's writes, the cache is off.

use crate::store::{Db, StoredModel};
use axum::body::Bytes;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, RwLock};
use std::time::Duration;
use tokio::sync::watch;

/// The most models kept; one more empties the cache (its entries are a few KB each).
const CAPACITY: usize = 4096;

/// How often the watcher asks SQLite whether another connection committed.
pub const WATCH_EVERY: Duration = Duration::from_millis(5);

pub struct ModelCache {
    enabled: bool,
    generation: AtomicU64,
    entries: RwLock<HashMap<i64, Entry>>,
}

/// What is kept of one model, read in `generation`: the model as loaded, and its default
/// representation once a GET has encoded it.
struct Entry {
    generation: u64,
    model: Option<Arc<StoredModel>>,
    body: Option<Bytes>,
}

impl ModelCache {
    /// A cache for `db`: on for SQLite, off (never holding anything) for PostgreSQL.
    pub fn for_db(db: &Db) -> Self {
        Self {
            enabled: matches!(db, Db::Sqlite(_)),
            generation: AtomicU64::new(0),
            entries: RwLock::new(HashMap::new()),
        }
    }

    /// The generation a read that may fill the cache starts in: take it before reading.
    pub fn generation(&self) -> u64 {
        self.generation.load(Ordering::Acquire)
    }

    /// Model `id` as loaded, if it was kept in the current generation.
    pub fn model(&self, id: i64) -> Option<Arc<StoredModel>> {
        self.current(id, |e| e.model.clone())
    }

    /// Model `id`'s default representation, if it was kept in the current generation.
    pub fn body(&self, id: i64) -> Option<Bytes> {
        self.current(id, |e| e.body.clone())
    }

    fn current<T>(&self, id: i64, part: impl Fn(&Entry) -> Option<T>) -> Option<T> {
        if !self.enabled {
            return None;
        }
        let now = self.generation();
        let entries = self.entries.read().unwrap_or_else(|e| e.into_inner());
        entries
            .get(&id)
            .filter(|e| e.generation == now)
            .and_then(part)
    }

    /// Keeps model `id` as loaded in `generation`.
    pub fn put_model(&self, id: i64, generation: u64, model: Arc<StoredModel>) {
        self.put(id, generation, |e| e.model = Some(model));
    }

    /// Keeps `body` as model `id`'s default representation, encoded in `generation`.
    pub fn put_body(&self, id: i64, generation: u64, body: Bytes) {
        self.put(id, generation, |e| e.body = Some(body));
    }

    /// Nothing is kept when a write has started a newer generation since `generation` (what
    /// was read may predate it).
    fn put(&self, id: i64, generation: u64, set: impl FnOnce(&mut Entry)) {
        if !self.enabled || generation != self.generation() {
            return;
        }
        let mut entries = self.entries.write().unwrap_or_else(|e| e.into_inner());
        if entries.len() >= CAPACITY && !entries.contains_key(&id) {
            entries.clear();
        }
        let entry = entries.entry(id).or_insert(Entry {
            generation,
            model: None,
            body: None,
        });
        if entry.generation != generation {
            *entry = Entry {
                generation,
                model: None,
                body: None,
            };
        }
        set(entry);
    }

    /// Starts a new generation: everything kept so far is read again, and let go.
    pub fn invalidate(&self) {
        self.generation.fetch_add(1, Ordering::AcqRel);
        if self.enabled {
            self.entries
                .write()
                .unwrap_or_else(|e| e.into_inner())
                .clear();
        }
    }

    /// Whether nothing is kept (then nothing can be stale).
    fn is_empty(&self) -> bool {
        self.entries
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .is_empty()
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

#[cfg(test)]
mod tests {
    use super::*;

    fn cache() -> ModelCache {
        ModelCache {
            enabled: true,
            generation: AtomicU64::new(0),
            entries: RwLock::new(HashMap::new()),
        }
    }

    #[test]
    fn an_entry_lives_until_the_next_generation() {
        let c = cache();
        let g = c.generation();
        c.put_body(1, g, Bytes::from_static(b"one"));
        assert_eq!(c.body(1).as_deref(), Some(&b"one"[..]));
        assert_eq!(c.body(2), None);
        assert!(c.model(1).is_none());
        c.invalidate();
        assert_eq!(c.body(1), None);
        // A part kept in a new generation does not bring back the other part of an old one.
        c.put_body(1, g, Bytes::from_static(b"stale"));
        assert_eq!(c.body(1), None);
    }

    #[test]
    fn a_body_read_before_a_write_is_not_kept_after_it() {
        let c = cache();
        let g = c.generation();
        c.invalidate();
        c.put_body(1, g, Bytes::from_static(b"old"));
        assert_eq!(c.body(1), None);
    }

    #[test]
    fn a_full_cache_starts_again_and_a_disabled_one_keeps_nothing() {
        let c = cache();
        for id in 0..CAPACITY as i64 + 1 {
            c.put_body(id, 0, Bytes::from_static(b"x"));
        }
        assert_eq!(c.entries.read().expect("lock").len(), 1);
        let off = ModelCache {
            enabled: false,
            ..cache()
        };
        off.put_body(1, 0, Bytes::from_static(b"x"));
        assert_eq!(off.body(1), None);
    }
}
