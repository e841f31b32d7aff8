//! Group commit: inserts of one kind into one database join that database's queue in this
//! process, and one writer task (started when the queue fills from empty, ended when it is
//! empty again) inserts everything waiting in one write transaction (a statement each, one
//! commit for all), then gives each its result once that is committed. Under a burst the
//! commits are shared (on SQLite the file's one write lock and the round trips to its worker
//! thread that begin and commit each; on PostgreSQL the WAL flush of each commit); alone, an
//! insert is made as before. A request given up meanwhile does not break off the others'
//! inserts.
//!
//! Small logs (see [`super::logs::insert`]) and the models of each fit
//! ([`super::models::insert_all`]) are inserted this way.

use super::{retrying, Db, Tx};
use std::any::TypeId;
use std::collections::HashMap;
use std::future::Future;
use std::sync::{Arc, Mutex};
use tokio::sync::oneshot;

/// Something inserted in groups: what it gives back once stored, and how it is inserted
/// inside a transaction.
pub(super) trait Grouped: Send + Sync + Sized + 'static {
    type Stored: Send + 'static;
    /// Inserts `self` inside `tx`. All of it is one item: should one of its statements fail,
    /// none of it is stored.
    fn insert_in<'a>(
        &'a self,
        tx: &'a mut Tx,
    ) -> impl Future<Output = Result<Self::Stored, sqlx::Error>> + Send + 'a;
}

type Inserted<T> = Result<<T as Grouped>::Stored, sqlx::Error>;

/// An item waiting for its insert, and where its result goes.
pub(super) struct Waiting<T: Grouped> {
    item: T,
    done: oneshot::Sender<Inserted<T>>,
}

/// The items waiting for their insert into one database, and whether a writer task is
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

/// Which database `db` writes to: pools of one SQLite file, or of one PostgreSQL database,
/// share a queue.
fn key(db: &Db) -> String {
    match db {
        Db::Sqlite(p) => format!("sqlite:{}", p.connect_options().get_filename().display()),
        Db::Postgres(p) => {
            let o = p.connect_options();
            format!(
                "postgres://{}:{}/{}",
                o.get_host(),
                o.get_port(),
                o.get_database().unwrap_or_default()
            )
        }
    }
}

/// The queue of `T` for `db`: one per kind of insert and database.
pub(super) fn queue<T: Grouped>(db: &Db) -> Arc<Mutex<Queue<T>>> {
    type Any = Arc<dyn std::any::Any + Send + Sync>;
    static QUEUES: std::sync::LazyLock<Mutex<HashMap<(TypeId, String), Any>>> =
        std::sync::LazyLock::new(Default::default);
    let any = lock(&QUEUES)
        .entry((TypeId::of::<T>(), key(db)))
        .or_insert_with(|| Arc::new(Mutex::new(Queue::<T>::default())))
        .clone();
    any.downcast()
        .unwrap_or_else(|_| unreachable!("each queue is kept under its own kind's TypeId"))
}

pub(super) fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Inserts `item` with whatever else of its kind is waiting for `db` (module docs).
pub(super) async fn insert<T: Grouped>(db: &Db, item: T) -> Inserted<T> {
    let queue = queue::<T>(db);
    let (done, result) = oneshot::channel();
    let start_writer = {
        let mut q = lock(&queue);
        q.waiting.push(Waiting { item, done });
        !std::mem::replace(&mut q.writing, true)
    };
    if start_writer {
        tokio::spawn(write_queue(db.clone(), queue));
    }
    result
        .await
        .unwrap_or_else(|_| Err(sqlx::Error::WorkerCrashed))
}

/// The writer task of one file's queue: takes everything waiting, inserts it, and again,
/// until the queue is empty.
pub(super) async fn write_queue<T: Grouped>(db: Db, queue: Arc<Mutex<Queue<T>>>) {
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
        insert_batch(&db, batch).await;
    }
}

/// Inserts `batch` in one transaction, and gives each its result once it is committed.
/// Should the transaction fail (a statement's error, or the commit), each item is then
/// inserted in a transaction of its own, so one that cannot be stored fails alone.
async fn insert_batch<T: Grouped>(db: &Db, batch: Vec<Waiting<T>>) {
    let together = retrying!(insert_together(db, &batch));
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
                let stored = retrying!(insert_together(db, alone));
                let _ = waiting.done.send(stored.map(|mut one| one.remove(0)));
            }
        }
    }
}

/// The items of `batch` inserted in one write transaction.
async fn insert_together<T: Grouped>(
    db: &Db,
    batch: &[Waiting<T>],
) -> Result<Vec<T::Stored>, sqlx::Error> {
    let mut tx = db.begin_write().await?;
    let mut stored = Vec::with_capacity(batch.len());
    for waiting in batch {
        stored.push(waiting.item.insert_in(&mut tx).await?);
    }
    tx.commit().await?;
    Ok(stored)
}
