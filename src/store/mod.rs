//! Storage on SQLite or PostgreSQL: opening the database, migrations, and one module per table.
//!
//! # One code path for two engines
//! [`Db`] is an enum over sqlx's two native pools, and [`Tx`] over their transactions. Each
//! store function is written once: the `on_db!`/`on_tx!` macros expand the same body in both
//! arms, so the SQL text, the row structs (`#[derive(FromRow)]` is generic over the row type)
//! and the mapping to domain types are shared, and each arm is compiled against its own
//! driver's types. The SQL uses `$1` parameters, which both drivers take, and only the few
//! statements that must differ are written twice (the clock, the job claim's `SKIP LOCKED`).
//! sqlx's `Any` driver was the alternative; it was not taken because it erases column types
//! to a handful (no native BYTEA/BLOB distinctions in decoding errors, integers widened),
//! needs drivers installed at run time, and the engine-specific statements would still need
//! a runtime switch on the backend name.
//!
//! What both engines store alike: ids are 64-bit integers, timestamps are UTC text
//! `YYYY-MM-DDTHH:MM:SS.sssZ` written by the database, JSON is TEXT (never JSONB, which would
//! reformat numbers), floats are 8-byte doubles, log bytes are BLOB / BYTEA.
//!
//! Every write runs in one transaction and is retried, a bounded number of times, when the
//! database reports a transient conflict (PostgreSQL serialisation failure, deadlock or lock
//! timeout; SQLite busy or locked), so those never reach a client. All SQL is static text:
//! sqlx 0.9 refuses non-`'static` query strings, so no request data can reach the SQL itself.

mod group;
pub mod jobs;
pub mod logs;
pub mod models;

use sqlx::postgres::{PgConnectOptions, PgPoolOptions};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{PgPool, Postgres, Sqlite, SqlitePool, Transaction};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Arc;
use std::time::Duration;

pub use crate::log::LogMeta;
pub use jobs::{Job, JobStatus, NewJob};
pub use logs::{NewLog, StoredLog};
pub use models::{ModelFilter, ModelPatch, ModelSource, NewModel, StoredModel};

/// The SQLite migrations, embedded at compile time (build.rs reruns on a change).
pub static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("./migrations/sqlite");
/// The PostgreSQL migrations; sqlx's migrator holds an advisory lock while it runs them, so
/// instances starting together migrate one after the other.
pub static PG_MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("./migrations/postgres");

/// How long a connection waits for another writer before giving up with "database is locked".
const BUSY_TIMEOUT: Duration = Duration::from_secs(5);
/// How many times a write is tried when the database says to try again.
const WRITE_ATTEMPTS: u32 = 8;

/// An open database: a pool of either engine.
#[derive(Debug, Clone)]
pub enum Db {
    Sqlite(SqlitePool),
    Postgres(PgPool),
}

impl From<SqlitePool> for Db {
    fn from(pool: SqlitePool) -> Self {
        Db::Sqlite(pool)
    }
}

impl From<PgPool> for Db {
    fn from(pool: PgPool) -> Self {
        Db::Postgres(pool)
    }
}

/// A write transaction on either engine.
pub enum Tx {
    /// With this process's turn at the database file (see [`Db::begin_write`]).
    Sqlite(Transaction<'static, Sqlite>, WriteTurn),
    Postgres(Transaction<'static, Postgres>),
}

/// One writer at a time per SQLite file within this process, held for a write transaction's
/// life.
pub struct WriteTurn(#[allow(dead_code)] tokio::sync::OwnedMutexGuard<()>);

/// The turn of the SQLite file `path` among this process's writers.
async fn write_turn(path: &Path) -> WriteTurn {
    static TURNS: std::sync::LazyLock<
        std::sync::Mutex<HashMap<PathBuf, Arc<tokio::sync::Mutex<()>>>>,
    > = std::sync::LazyLock::new(Default::default);
    let turn = TURNS
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
        .entry(path.to_path_buf())
        .or_default()
        .clone();
    WriteTurn(turn.lock_owned().await)
}

/// Expands `$body` once per engine with `$pool` bound to that engine's pool.
macro_rules! on_db {
    ($db:expr, $pool:ident => $body:expr) => {
        match $db {
            $crate::store::Db::Sqlite($pool) => $body,
            $crate::store::Db::Postgres($pool) => $body,
        }
    };
}

/// Expands `$body` once per engine with `$conn` bound to the transaction's connection.
macro_rules! on_tx {
    ($tx:expr, $conn:ident => $body:expr) => {
        match $tx {
            $crate::store::Tx::Sqlite(t, _) => {
                let $conn = &mut **t;
                $body
            }
            $crate::store::Tx::Postgres(t) => {
                let $conn = &mut **t;
                $body
            }
        }
    };
}

/// Runs `$attempt` (an expression making a fresh future) until it succeeds, fails for good, or
/// has been tried [`WRITE_ATTEMPTS`] times, with a short growing pause between tries.
macro_rules! retrying {
    ($attempt:expr) => {{
        let mut tries = 0u32;
        loop {
            tries += 1;
            match $attempt.await {
                Err(e) if tries < $crate::store::write_attempts() && $crate::store::is_transient(&e) => {
                    tracing::debug!(error = %e, tries, "transient database conflict: retrying");
                    $crate::store::pause(tries).await;
                }
                other => break other,
            }
        }
    }};
}

pub(crate) use {on_db, on_tx, retrying};

pub(crate) fn write_attempts() -> u32 {
    WRITE_ATTEMPTS
}

/// The pause before try `tries + 1`: 5, 10, 20, ... ms, at most 200 ms, staggered a little by
/// the clock so two instances that collided do not collide again in step.
pub(crate) async fn pause(tries: u32) {
    let base = (5u64 << tries.min(6)).min(200);
    let jitter = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos() as u64 % (base + 1))
        .unwrap_or(0);
    tokio::time::sleep(Duration::from_millis(base + jitter)).await;
}

/// Whether the database asks for the transaction to be tried again.
pub fn is_transient(err: &sqlx::Error) -> bool {
    let Some(db) = err.as_database_error() else {
        return false;
    };
    match db.code().as_deref() {
        // PostgreSQL: serialization_failure, deadlock_detected, lock_not_available.
        Some("40001" | "40P01" | "55P03") => true,
        // SQLite (extended codes): BUSY, BUSY_RECOVERY, BUSY_SNAPSHOT, BUSY_TIMEOUT, LOCKED.
        Some("5" | "261" | "517" | "773" | "6" | "262") => true,
        _ => false,
    }
}

impl Db {
    /// Opens the database `url` names: `postgres://` or `postgresql://` for PostgreSQL, a
    /// path or `sqlite://path` for SQLite (created if missing). Migrates it either way.
    pub async fn connect(url: &str, max_connections: u32) -> Result<Db, sqlx::Error> {
        if url.starts_with("postgres://") || url.starts_with("postgresql://") {
            return open_postgres(url, max_connections).await.map(Db::Postgres);
        }
        let path = url
            .strip_prefix("sqlite://")
            .or_else(|| url.strip_prefix("sqlite:"))
            .unwrap_or(url);
        open(Path::new(path), max_connections).await.map(Db::Sqlite)
    }

    /// Which engine this is, for logs and messages.
    pub fn engine(&self) -> &'static str {
        match self {
            Db::Sqlite(_) => "sqlite",
            Db::Postgres(_) => "postgres",
        }
    }

    /// Starts a write transaction; on SQLite it takes the write lock at once.
    ///
    /// A deferred SQLite transaction that reads first and writes later can fail with
    /// SQLITE_BUSY at the upgrade without waiting; `BEGIN IMMEDIATE` waits for the lock under
    /// `busy_timeout` instead, so concurrent writers queue rather than fail. Within one
    /// process the writers first queue for their turn at the file: SQLite's busy handler
    /// waits by sleeping (1, 2, 5, … up to 100 ms at a time), so writers left to find the lock
    /// taken wait far longer than the commit before them takes; the turn hands the lock on as
    /// soon as it is free, and busy_timeout is left for other processes. PostgreSQL runs at
    /// READ COMMITTED, where the statements used here wait on row locks, not fail.
    pub async fn begin_write(&self) -> Result<Tx, sqlx::Error> {
        Ok(match self {
            Db::Sqlite(p) => {
                let turn = write_turn(p.connect_options().get_filename()).await;
                Tx::Sqlite(p.begin_with("BEGIN IMMEDIATE").await?, turn)
            }
            Db::Postgres(p) => Tx::Postgres(p.begin().await?),
        })
    }

    /// Answers one trivial query: the database is reachable.
    pub async fn ping(&self) -> Result<(), sqlx::Error> {
        on_db!(self, p => sqlx::query("SELECT 1").execute(p).await.map(|_| ()))
    }

    /// Rows in one of the tables, for tests and diagnostics.
    pub async fn count(&self, table: &str) -> Result<i64, sqlx::Error> {
        let sql = match table {
            "logs" => "SELECT COUNT(*) FROM logs",
            "models" => "SELECT COUNT(*) FROM models",
            "model_logs" => "SELECT COUNT(*) FROM model_logs",
            "model_tags" => "SELECT COUNT(*) FROM model_tags",
            "jobs" => "SELECT COUNT(*) FROM jobs",
            _ => return Err(sqlx::Error::RowNotFound),
        };
        on_db!(self, p => sqlx::query_scalar(sql).fetch_one(p).await)
    }

    pub async fn close(&self) {
        on_db!(self, p => p.close().await)
    }
}

impl Tx {
    pub async fn commit(self) -> Result<(), sqlx::Error> {
        match self {
            Tx::Sqlite(t, _turn) => t.commit().await,
            Tx::Postgres(t) => t.commit().await,
        }
    }
}

/// Opens (creating if needed) the SQLite database at `path` and applies the pending migrations.
///
/// WAL lets readers run while one writer commits; `synchronous=NORMAL` is durable against a
/// killed process in WAL mode (only a power cut can lose the last commits, never corrupt).
pub async fn open(path: &Path, max_connections: u32) -> Result<SqlitePool, sqlx::Error> {
    // No connection checkpoints the WAL when it commits: SQLite's automatic checkpoint runs
    // inside the commit that passes 1 000 pages, so one write in every few (every upload of a
    // large log) waited for the WAL's copy into the file and its fsync (a 64 MB log: 0.2 s to
    // write, 0.3 s more to checkpoint). `checkpoint` does it instead, from a task of the
    // server's own, and SQLite does it when the last connection closes.
    let options = SqliteConnectOptions::new()
        .filename(path)
        .create_if_missing(true)
        .journal_mode(SqliteJournalMode::Wal)
        .synchronous(SqliteSynchronous::Normal)
        .busy_timeout(BUSY_TIMEOUT)
        .foreign_keys(true)
        .pragma("wal_autocheckpoint", "0");
    // A connection to a file cannot drop: sqlx's ping before every acquire would only add a
    // round trip to the connection's worker thread (two context switches) to every request.
    let pool = SqlitePoolOptions::new()
        .max_connections(max_connections.max(1))
        .test_before_acquire(false)
        .acquire_timeout(Duration::from_secs(30))
        .connect_with(options)
        .await?;
    MIGRATOR.run(&pool).await.map_err(newer_schema)?;
    Ok(pool)
}

/// Copies what SQLite's WAL holds into the database file as far as no reader still needs it
/// (a passive checkpoint: it waits for no reader and no writer). Returns the WAL's frames and
/// how many of them are now in the file. On PostgreSQL, nothing.
pub async fn checkpoint(db: &Db) -> Result<Option<(i64, i64)>, sqlx::Error> {
    let Db::Sqlite(pool) = db else {
        return Ok(None);
    };
    let (_busy, frames, copied): (i64, i64, i64) = sqlx::query_as("PRAGMA wal_checkpoint(PASSIVE)")
        .fetch_one(pool)
        .await?;
    Ok(Some((frames, copied)))
}

/// Connects to PostgreSQL at `url` and applies the pending migrations under sqlx's advisory
/// lock, so several instances may start at once.
pub async fn open_postgres(url: &str, max_connections: u32) -> Result<PgPool, sqlx::Error> {
    let options = PgConnectOptions::from_str(url)?.application_name("quadid");
    let pool = PgPoolOptions::new()
        .max_connections(max_connections.max(1))
        .acquire_timeout(Duration::from_secs(30))
        .connect_with(options)
        .await?;
    PG_MIGRATOR.run(&pool).await.map_err(newer_schema)?;
    Ok(pool)
}

/// The schema a database is at is the list of migrations it records (`_sqlx_migrations`): one
/// this build does not have means a newer quadid wrote it, and this one refuses it, saying so,
/// rather than reading or writing rows it does not understand.
fn newer_schema(e: sqlx::migrate::MigrateError) -> sqlx::Error {
    match e {
        sqlx::migrate::MigrateError::VersionMissing(version) => {
            let known = MIGRATOR.iter().map(|m| m.version).max().unwrap_or(0);
            sqlx::Error::Configuration(
                format!(
                    "the database's schema is newer than this quadid's: it has migration {version}, \
                     and quadid {} knows migrations up to {known}; run the quadid that wrote it \
                     (or a newer one)",
                    env!("CARGO_PKG_VERSION")
                )
                .into(),
            )
        }
        other => other.into(),
    }
}

/// Copies a live SQLite database to `dest`, a new file, consistent as of one moment (SQLite's
/// `VACUUM INTO`, which reads under a transaction while writers go on): the restore is to start
/// the server on the copy. PostgreSQL databases are backed up with PostgreSQL's own tools.
pub async fn backup(db: &Db, dest: &Path) -> Result<(), sqlx::Error> {
    let Db::Sqlite(pool) = db else {
        return Err(sqlx::Error::Configuration(
            "backup copies SQLite databases; back up PostgreSQL with pg_dump".into(),
        ));
    };
    if dest.exists() {
        return Err(sqlx::Error::Configuration(
            format!(
                "{}: the backup's destination exists already",
                dest.display()
            )
            .into(),
        ));
    }
    sqlx::query("VACUUM INTO $1")
        .bind(dest.display().to_string())
        .execute(pool)
        .await?;
    Ok(())
}

/// Whether an error is a violated foreign key (a referenced row vanished meanwhile).
pub fn is_foreign_key_violation(err: &sqlx::Error) -> bool {
    err.as_database_error()
        .is_some_and(|e| matches!(e.kind(), sqlx::error::ErrorKind::ForeignKeyViolation))
}

/// One page of a list: at most `limit` rows with ids above `after`, in id order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Page {
    pub after: i64,
    pub limit: i64,
}

impl Page {
    /// Everything: the dashboard's view.
    pub const ALL: Page = Page {
        after: 0,
        limit: i64::MAX,
    };
}

/// JSON text of a value for a TEXT column.
fn to_json<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("serialising plain data to JSON cannot fail")
}

/// Parses a JSON column, turning malformed stored JSON into a decode error.
fn from_json<T: serde::de::DeserializeOwned>(column: &str, text: &str) -> Result<T, sqlx::Error> {
    serde_json::from_str(text).map_err(|e| sqlx::Error::ColumnDecode {
        index: column.to_string(),
        source: Box::new(e),
    })
}

/// A fresh PostgreSQL database on the server of `QUADID_TEST_POSTGRES` (an admin URL), its
/// name made of `prefix`, the process id and the clock; `None`, saying so, when it is not set.
#[cfg(test)]
pub(crate) async fn fresh_postgres(prefix: &str) -> Option<Db> {
    let Some(admin) = std::env::var("QUADID_TEST_POSTGRES")
        .ok()
        .filter(|u| !u.trim().is_empty())
    else {
        println!("skipped: set QUADID_TEST_POSTGRES to an admin URL to run this test");
        return None;
    };
    let admin_pool = PgPool::connect(&admin).await.expect("admin");
    let name = format!(
        "{prefix}_{}_{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .expect("clock")
            .subsec_nanos()
    );
    // The name is made of letters, digits and underscores only: safe to splice.
    sqlx::query(sqlx::AssertSqlSafe(format!("CREATE DATABASE {name}")))
        .execute(&admin_pool)
        .await
        .expect("create a database");
    let url = match admin.rfind('/') {
        Some(at) => format!("{}/{name}", &admin[..at]),
        None => unreachable!("an admin URL names its database"),
    };
    Some(Db::connect(&url, 2).await.expect("open"))
}
