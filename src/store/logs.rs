//! The `logs` table: uploaded flight logs, their raw bytes and what parsing them found.

use super::group::{self, Grouped};
use super::{from_json, on_db, on_tx, retrying, to_json, Db, Page, Tx};
use crate::log::{LogMeta, ReferenceSchedule};
use serde::Serialize;
use sqlx::FromRow;
use std::collections::BTreeMap;
use std::future::Future;

/// A parsed, validated upload about to be stored.
#[derive(Debug, Clone)]
pub struct NewLog {
    pub name: String,
    pub sha256: String,
    pub format: &'static str,
    pub bytes: Vec<u8>,
    pub time_column: String,
    pub columns: Vec<String>,
    pub samples: usize,
    pub sample_time: f64,
    pub duration: f64,
    pub meta: LogMeta,
}

/// A stored log without its bytes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StoredLog {
    pub id: i64,
    pub name: String,
    pub sha256: String,
    pub format: String,
    pub size: i64,
    pub time_column: String,
    pub columns: Vec<String>,
    pub samples: i64,
    pub sample_time: f64,
    pub duration: f64,
    #[serde(flatten)]
    pub meta: LogMeta,
    pub created_at: String,
}

#[derive(FromRow)]
struct LogRow {
    id: i64,
    name: String,
    sha256: String,
    format: String,
    size: i64,
    time_column: String,
    columns: String,
    samples: i64,
    sample_time: f64,
    duration: f64,
    drone: Option<String>,
    kp: Option<f64>,
    notes: Option<String>,
    mapping: Option<String>,
    reference: Option<String>,
    created_at: String,
}

impl LogRow {
    fn into_log(self) -> Result<StoredLog, sqlx::Error> {
        let mapping = match self.mapping {
            Some(text) => from_json("mapping", &text)?,
            None => BTreeMap::new(),
        };
        // Checked when it was uploaded, so parsing it again cannot fail but on a hand-edited row.
        let reference = self
            .reference
            .map(|text| {
                ReferenceSchedule::parse(&text).map_err(|e| sqlx::Error::ColumnDecode {
                    index: format!("logs.reference of log {}", self.id),
                    source: Box::new(e),
                })
            })
            .transpose()?;
        Ok(StoredLog {
            id: self.id,
            columns: from_json("columns", &self.columns)?,
            meta: LogMeta {
                drone: self.drone,
                kp: self.kp,
                notes: self.notes,
                mapping,
                reference,
            },
            name: self.name,
            sha256: self.sha256,
            format: self.format,
            size: self.size,
            time_column: self.time_column,
            samples: self.samples,
            sample_time: self.sample_time,
            duration: self.duration,
            created_at: self.created_at,
        })
    }
}

/// The columns of [`LogRow`], for `concat!` into static queries (sqlx 0.9 takes only
/// `'static` SQL, so no `format!`). The bytes are left out: listing must not load them.
macro_rules! log_columns {
    () => {
        "id, name, sha256, format, size, time_column, columns, samples, sample_time, duration, \
         drone, kp, notes, mapping, reference, created_at"
    };
}

/// Stores `log` unless a log with the same bytes exists; either way returns the stored log and
/// whether it is new. Large bytes already stored are found by their hash first, without
/// taking the write lock or handing the database the bytes; the uniqueness of sha256 settles
/// two identical uploads racing, on one instance or several: the second insert waits for the
/// first and then does nothing.
///
/// Logs under `LOOK_FIRST_BYTES` are inserted in groups ([`group`]); a larger one, whose write
/// is far longer than a commit, in a transaction of its own.
pub async fn insert(db: &Db, log: NewLog) -> Result<(StoredLog, bool), sqlx::Error> {
    if log.bytes.len() < LOOK_FIRST_BYTES {
        return group::insert(db, log).await;
    }
    if let Some(found) = by_sha256(db, &log.sha256).await? {
        return Ok((found, false));
    }
    retrying!(async {
        let mut tx = db.begin_write().await?;
        let stored = insert_in(&mut tx, &log).await?;
        tx.commit().await?;
        Ok(stored)
    })
}

/// Logs at least this large are looked for by their hash before they are inserted: below it,
/// the insert (which does nothing for bytes already stored) costs less than a query more.
const LOOK_FIRST_BYTES: usize = 1 << 20;

impl Grouped for NewLog {
    type Stored = (StoredLog, bool);
    fn insert_in<'a>(
        &'a self,
        tx: &'a mut Tx,
    ) -> impl Future<Output = Result<Self::Stored, sqlx::Error>> + Send + 'a {
        insert_in(tx, self)
    }
}

/// The stored log with the bytes whose SHA-256 is `$1`.
const BY_SHA256: &str = concat!("SELECT ", log_columns!(), " FROM logs WHERE sha256 = $1");

/// The stored log with these bytes, if any.
async fn by_sha256(db: &Db, sha256: &str) -> Result<Option<StoredLog>, sqlx::Error> {
    let row: Option<LogRow> = on_db!(db, p => sqlx::query_as(BY_SHA256)
        .bind(sha256)
        .fetch_optional(p)
        .await)?;
    row.map(LogRow::into_log).transpose()
}

/// Inserts `log` and returns it as stored, in one statement; the log already stored with the
/// same bytes when there is one.
async fn insert_in(tx: &mut Tx, log: &NewLog) -> Result<(StoredLog, bool), sqlx::Error> {
    let mapping = (!log.meta.mapping.is_empty()).then(|| to_json(&log.meta.mapping));
    on_tx!(tx, conn => {
        let inserted: Option<LogRow> = sqlx::query_as(concat!(
            "INSERT INTO logs (name, sha256, format, size, bytes, time_column, columns, samples, \
             sample_time, duration, drone, kp, notes, mapping, reference) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15) \
             ON CONFLICT (sha256) DO NOTHING RETURNING ",
            log_columns!()
        ))
        .bind(&log.name)
        .bind(&log.sha256)
        .bind(log.format)
        .bind(log.bytes.len() as i64)
        .bind(&log.bytes)
        .bind(&log.time_column)
        .bind(to_json(&log.columns))
        .bind(log.samples as i64)
        .bind(log.sample_time)
        .bind(log.duration)
        .bind(&log.meta.drone)
        .bind(log.meta.kp)
        .bind(&log.meta.notes)
        .bind(mapping)
        .bind(log.meta.reference.as_ref().map(|s| s.to_string()))
        .fetch_optional(&mut *conn)
        .await?;
        if let Some(row) = inserted {
            return Ok((row.into_log()?, true));
        }
        let row: LogRow = sqlx::query_as(BY_SHA256)
        .bind(&log.sha256)
        .fetch_one(&mut *conn)
        .await?;
        Ok((row.into_log()?, false))
    })
}

/// The log with this id, if any.
pub async fn get(db: &Db, id: i64) -> Result<Option<StoredLog>, sqlx::Error> {
    let row: Option<LogRow> = on_db!(db, p => sqlx::query_as(concat!(
        "SELECT ",
        log_columns!(),
        " FROM logs WHERE id = $1"
    ))
    .bind(id)
    .fetch_optional(p)
    .await)?;
    row.map(LogRow::into_log).transpose()
}

/// The log and its raw bytes, exactly as uploaded.
pub async fn get_with_bytes(db: &Db, id: i64) -> Result<Option<(StoredLog, Vec<u8>)>, sqlx::Error> {
    let Some(log) = get(db, id).await? else {
        return Ok(None);
    };
    Ok(get_bytes(db, id).await?.map(|b| (log, b)))
}

/// A log's raw bytes alone.
pub async fn get_bytes(db: &Db, id: i64) -> Result<Option<Vec<u8>>, sqlx::Error> {
    let bytes: Option<(Vec<u8>,)> = on_db!(db, p => sqlx::query_as("SELECT bytes FROM logs WHERE id = $1")
        .bind(id)
        .fetch_optional(p)
        .await)?;
    Ok(bytes.map(|(b,)| b))
}

/// One page of the logs in id order (oldest first), optionally those of one drone only.
pub async fn list(db: &Db, drone: Option<&str>, page: Page) -> Result<Vec<StoredLog>, sqlx::Error> {
    let rows: Vec<LogRow> = on_db!(db, p => sqlx::query_as(concat!(
        "SELECT ",
        log_columns!(),
        " FROM logs WHERE ($1 IS NULL OR drone = $1) AND id > $2 ORDER BY id LIMIT $3"
    ))
    .bind(drone)
    .bind(page.after)
    .bind(page.limit)
    .fetch_all(p)
    .await)?;
    rows.into_iter().map(LogRow::into_log).collect()
}

/// The newest `limit` logs (of `drone`, when given), in id order (oldest first).
pub async fn newest(
    db: &Db,
    drone: Option<&str>,
    limit: usize,
) -> Result<Vec<StoredLog>, sqlx::Error> {
    let rows: Vec<LogRow> = on_db!(db, p => sqlx::query_as(concat!(
        "SELECT ",
        log_columns!(),
        " FROM logs WHERE id IN (SELECT id FROM logs WHERE ($1 IS NULL OR drone = $1) \
         ORDER BY id DESC LIMIT $2) ORDER BY id"
    ))
    .bind(drone)
    .bind(i64::try_from(limit).unwrap_or(i64::MAX))
    .fetch_all(p)
    .await)?;
    rows.into_iter().map(LogRow::into_log).collect()
}

/// Deletes a log; false when there was none. Models fitted on it keep its name and sha256.
pub async fn delete(db: &Db, id: i64) -> Result<bool, sqlx::Error> {
    retrying!(async {
        let mut tx = db.begin_write().await?;
        let done = on_tx!(&mut tx, conn => sqlx::query("DELETE FROM logs WHERE id = $1")
            .bind(id)
            .execute(conn)
            .await?.rows_affected());
        tx.commit().await?;
        Ok::<_, sqlx::Error>(done > 0)
    })
}

#[cfg(test)]
mod tests {
    use super::group::{lock, queue, write_queue};
    use super::*;
    use std::collections::HashMap;

    fn log(k: usize, format: &'static str) -> NewLog {
        NewLog {
            name: format!("l{k}.csv"),
            sha256: format!("{k:064x}"),
            format,
            bytes: format!("t,h\n0,{k}\n").into_bytes(),
            time_column: "t".into(),
            columns: vec!["t".into(), "h".into()],
            samples: 1,
            sample_time: 0.01,
            duration: 0.0,
            meta: LogMeta::default(),
        }
    }

    /// Inserts that wait in the queue go in together, as they would have one by one: ten
    /// distinct logs all new, each its own id; then, in one batch, each distinct log once (the
    /// copy inserted beside it finds it, not new), and one the database refuses (a format its
    /// CHECK does not allow) fails alone, the others stored. The queue is marked as written,
    /// so that nothing is taken before all have joined, and then its writer is started.
    #[tokio::test]
    async fn logs_waiting_in_the_queue_are_inserted_together_and_a_bad_one_fails_alone() {
        let dir = tempfile::tempdir().expect("temp dir");
        let db = Db::connect(&dir.path().join("q.db").display().to_string(), 4)
            .await
            .expect("open");
        let Db::Sqlite(pool) = &db else {
            unreachable!("a path is SQLite")
        };
        let q = queue::<NewLog>(&db);
        let write_when_queued = |n: usize| {
            let (db, q) = (db.clone(), q.clone());
            async move {
                let started = std::time::Instant::now();
                while lock(&q).waiting.len() < n {
                    assert!(
                        started.elapsed().as_secs() < 10,
                        "the inserts did not queue"
                    );
                    tokio::time::sleep(std::time::Duration::from_millis(1)).await;
                }
                tokio::spawn(write_queue(db, q));
            }
        };
        // Ten good logs in one transaction: all new, each its own id.
        lock(&q).writing = true;
        let good: Vec<_> = (100..110)
            .map(|k| {
                let (db, log) = (db.clone(), log(k, "csv"));
                tokio::spawn(async move { insert(&db, log).await })
            })
            .collect();
        write_when_queued(10).await;
        let mut first = Vec::new();
        for task in good {
            let (stored, new) = task.await.expect("task").expect("stored");
            assert!(new);
            first.push(stored.id);
        }
        first.sort();
        first.dedup();
        assert_eq!(first.len(), 10);

        let started = std::time::Instant::now();
        while lock(&q).writing {
            assert!(started.elapsed().as_secs() < 10, "the writer did not end");
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
        lock(&q).writing = true;
        let mut tasks = Vec::new();
        for k in 0..20 {
            for copy in 0..2 {
                let format = if k == 7 && copy == 0 { "xyz" } else { "csv" };
                let (db, log) = (db.clone(), log(k, format));
                tasks.push(tokio::spawn(async move { (k, insert(&db, log).await) }));
            }
        }
        write_when_queued(40).await;
        let mut ids: HashMap<String, Vec<(i64, bool)>> = HashMap::new();
        let mut refused = 0;
        for task in tasks {
            match task.await.expect("task") {
                (_, Ok((stored, new))) => {
                    ids.entry(stored.sha256).or_default().push((stored.id, new))
                }
                (7, Err(e)) => {
                    refused += 1;
                    assert!(e.to_string().contains("CHECK"), "{e}");
                }
                (k, Err(e)) => panic!("log {k}: {e}"),
            }
        }
        assert_eq!(refused, 1);
        let stored: i64 = sqlx::query_scalar("SELECT count(*) FROM logs")
            .fetch_one(pool)
            .await
            .expect("count");
        assert_eq!(stored, 30);
        assert_eq!(ids.len(), 20);
        for (sha, mut got) in ids {
            got.sort_by_key(|(_, new)| !new);
            let copies = if sha == log(7, "csv").sha256 { 1 } else { 2 };
            assert_eq!(got.len(), copies, "{sha}: {got:?}");
            assert!(got[0].1, "{sha}: none of {got:?} was new");
            assert!(
                got[1..].iter().all(|&(id, new)| id == got[0].0 && !new),
                "{sha}: {got:?}"
            );
        }
    }

    /// On PostgreSQL (`QUADID_TEST_POSTGRES`) a log's bytes are TOASTed with lz4 where the
    /// server has it (the migration `log_bytes_lz4`), and read back exactly. 200 KB of a
    /// regular CSV: far over the 2 KB at which PostgreSQL compresses a value.
    #[tokio::test]
    async fn on_postgres_log_bytes_are_compressed_with_lz4_and_read_back_exactly() {
        let Some(db) = super::super::fresh_postgres("quadid_lz4").await else {
            return;
        };
        let Db::Postgres(pool) = &db else {
            unreachable!("a postgres URL")
        };
        // Whether the server has lz4, asked in a transaction rolled back, so that no
        // connection's own default stands in for the column's.
        let mut tx = pool.begin().await.expect("begin");
        let has_lz4 = sqlx::query("SET LOCAL default_toast_compression = lz4")
            .execute(&mut *tx)
            .await
            .is_ok();
        drop(tx);
        if !has_lz4 {
            println!("skipped: this PostgreSQL server has no lz4");
            return;
        }
        let column: String = sqlx::query_scalar(
            "SELECT attcompression::text FROM pg_attribute \
             WHERE attrelid = 'logs'::regclass AND attname = 'bytes'",
        )
        .fetch_one(pool)
        .await
        .expect("the column's compression");
        assert_eq!(column, "l", "the migration sets the column's method");
        let mut csv = String::from("t,h\n");
        for k in 0..20_000 {
            csv.push_str(&format!(
                "{:.2},{:.4}\n",
                k as f64 * 0.01,
                (k % 97) as f64 * 0.01
            ));
        }
        let bytes = csv.into_bytes();
        assert!(bytes.len() > 200_000);
        let new = NewLog {
            bytes: bytes.clone(),
            ..log(1, "csv")
        };
        let (stored, _) = insert(&db, new).await.expect("stored");
        let method: String =
            sqlx::query_scalar("SELECT pg_column_compression(bytes) FROM logs WHERE id = $1")
                .bind(stored.id)
                .fetch_one(pool)
                .await
                .expect("its compression");
        assert_eq!(method, "lz4");
        let read = get_bytes(&db, stored.id)
            .await
            .expect("reads")
            .expect("stored");
        assert_eq!(read, bytes);
    }
}
