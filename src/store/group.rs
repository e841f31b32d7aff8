//! Group commit on SQLite: inserts of one kind into one file join that file's queue, and one
//! writer task (started when the queue fills from empty, ended when it is empty again) inserts
//! everything waiting in one transaction under the file's write turn (a statement each, one
//! commit for all), then gives each its result once that is committed. Under a burst the
//! commits, and the round trips to SQLite's worker thread that begin and commit each, are
//! shared; alone, an insert is made as before. A request given up meanwhile does not break
//! off the others' inserts.
//!
//! Small logs (see [`super::logs::insert`]) and the models of each fit
//! ([`super::models::insert_all`]) are inserted this way.

use super::{retrying, write_turn, Tx, WriteTurn};
use sqlx::SqlitePool;
use std::collections::HashMap;
use std::future::Future;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use tokio::sync::oneshot;

/// Something inserted in groups: what it gives back once stored, how it is inserted inside a
/// transaction, and the queues of its kind.
pub(super) trait Grouped: Send + Sync + Sized + 'static {
    type Stored: Send + 'static;
    /// This kind's queues, one per SQLite file.
    fn queues() -> &'static Queues<Self>;
    /// Inserts `self` inside `tx`. All of it is one item: should one of its statements fail,
    /// none of it is stored.
    fn insert_in<'a>(
        &'a self,
        tx: &'a mut Tx,
    ) -> impl Future<Output = Result<Self::Stored, sqlx::Error>> + Send + 'a;
}

/// The queues of one kind of insert, by SQLite file.
pub(super) type Queues<T> = Mutex<HashMap<PathBuf, Arc<Mutex<Queue<T>>>>>;

type Inserted<T> = Result<<T as Grouped>::Stored, sqlx::Error>;

/// An item waiting for its insert, and where its result goes.
pub(super) struct Waiting<T: Grouped> {
    item: T,
    done: oneshot::Sender<Inserted<T>>,
}

/// The items waiting for their insert into one SQLite file, and whether a writer task is
/// inserting them.
pub(super) struct Queue<T: Grouped> {
    pub(super) waiting: Vec<Waiting<T>>,
    pub(super) writing: bool,
}

impl<T: Grouped> Default for Queue<T> {
    fn default() -> Self {
        Self {
            waiting: Vec::new(),
            writing: false,
        }
    }
}

/// The queue of `T` for the SQLite file `path`.
pub(super) fn queue<T: Grouped>(path: &Path) -> Arc<Mutex<Queue<T>>> {
    lock(T::queues())
        .entry(path.to_path_buf())
        .or_default()
        .clone()
}

pub(super) fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Inserts `item` with whatever else of its kind is waiting for `pool`'s file (module docs).
pub(super) async fn insert<T: Grouped>(pool: &SqlitePool, item: T) -> Inserted<T> {
    let path = pool.connect_options().get_filename().to_path_buf();
    let queue = queue::<T>(&path);
    let (done, result) = oneshot::channel();
    let start_writer = {
        let mut q = lock(&queue);
        q.waiting.push(Waiting { item, done });
        !std::mem::replace(&mut q.writing, true)
    };
    if start_writer {
        tokio::spawn(write_queue(pool.clone(), path, queue));
    }
    result
        .await
        .unwrap_or_else(|_| Err(sqlx::Error::WorkerCrashed))
}

/// The writer task of one file's queue: takes everything waiting, inserts it, and again,
/// until the queue is empty.
pub(super) async fn write_queue<T: Grouped>(
    pool: SqlitePool,
    path: PathBuf,
    queue: Arc<Mutex<Queue<T>>>,
) {
    /// Should the task end any other way than by finding the queue empty (a panic, the
    /// runtime shutting down), the items still waiting are let go (each insert then fails
    /// rather than waits for ever) and the next item starts a writer again.
    struct Ended<T: Grouped> {
        queue: Arc<Mutex<Queue<T>>>,
        emptied: bool,
    }
    impl<T: Grouped> Drop for Ended<T> {
        fn drop(&mut self) {
            if !self.emptied {
                let mut q = lock(&self.queue);
                q.waiting.clear();
                q.writing = false;
            }
        }
    }
    let mut ended = Ended {
        queue: queue.clone(),
        emptied: false,
    };
    loop {
        let batch = {
            let mut q = lock(&queue);
            if q.waiting.is_empty() {
                q.writing = false;
                ended.emptied = true;
                return;
            }
            std::mem::take(&mut q.waiting)
        };
        let turn = write_turn(&path).await;
        insert_batch(&pool, &path, turn, batch).await;
    }
}

/// Inserts `batch` in one transaction under `turn`, and gives each its result once it is
/// committed. Should the transaction fail (a statement's error, or the commit), each item is
/// then inserted in a transaction of its own, so one that cannot be stored fails alone.
async fn insert_batch<T: Grouped>(
    pool: &SqlitePool,
    path: &Path,
    turn: WriteTurn,
    batch: Vec<Waiting<T>>,
) {
    let mut turn = Some(turn);
    let together = retrying!(insert_together(pool, path, turn.take(), &batch));
    match together {
        Ok(stored) => {
            for (waiting, stored) in batch.into_iter().zip(stored) {
                let _ = waiting.done.send(Ok(stored));
            }
        }
        Err(e) if batch.len() == 1 => {
            if let Some(waiting) = batch.into_iter().next() {
                let _ = waiting.done.send(Err(e));
            }
        }
        Err(_) => {
            for waiting in batch {
                let alone = std::slice::from_ref(&waiting);
                let stored = retrying!(insert_together(pool, path, None, alone));
                let _ = waiting.done.send(stored.map(|mut one| one.remove(0)));
            }
        }
    }
}

/// The items of `batch` inserted in one transaction, under `turn` or the file's next.
async fn insert_together<T: Grouped>(
    pool: &SqlitePool,
    path: &Path,
    turn: Option<WriteTurn>,
    batch: &[Waiting<T>],
) -> Result<Vec<T::Stored>, sqlx::Error> {
    let turn = match turn {
        Some(turn) => turn,
        None => write_turn(path).await,
    };
    let mut tx = Tx::Sqlite(pool.begin_with("BEGIN IMMEDIATE").await?, turn);
    let mut stored = Vec::with_capacity(batch.len());
    for waiting in batch {
        stored.push(waiting.item.insert_in(&mut tx).await?);
    }
    tx.commit().await?;
    Ok(stored)
}
