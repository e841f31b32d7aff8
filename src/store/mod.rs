//! SQLite storage: opening the database, migrations, and one module per table.
//!
//! Every function takes the pool (or an open transaction) and returns domain types; the row
//! structs that sqlx fills stay private to their module. All SQL is static text with `?`
//! parameters: sqlx 0.9 refuses non-`'static` query strings, so no request data can reach the
//! SQL text itself.

pub mod logs;
pub mod models;

use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{Sqlite, SqlitePool, Transaction};
use std::path::Path;
use std::time::Duration;

pub use logs::{LogMeta, NewLog, StoredLog};
pub use models::{ModelFilter, ModelPatch, ModelSource, NewModel, StoredModel};

/// The migrations of migrations/, embedded at compile time (build.rs reruns on a change).
pub static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("./migrations");

/// How long a connection waits for another writer before giving up with "database is locked".
const BUSY_TIMEOUT: Duration = Duration::from_secs(5);

/// Opens (creating if needed) the database at `path` and applies the pending migrations.
///
/// WAL lets readers run while one writer commits; `synchronous=NORMAL` is durable against a
/// killed process in WAL mode (only a power cut can lose the last commits, never corrupt).
pub async fn open(path: &Path, max_connections: u32) -> Result<SqlitePool, sqlx::Error> {
    let options = SqliteConnectOptions::new()
        .filename(path)
        .create_if_missing(true)
        .journal_mode(SqliteJournalMode::Wal)
        .synchronous(SqliteSynchronous::Normal)
        .busy_timeout(BUSY_TIMEOUT)
        .foreign_keys(true);
    let pool = SqlitePoolOptions::new()
        .max_connections(max_connections.max(1))
        .acquire_timeout(Duration::from_secs(30))
        .connect_with(options)
        .await?;
    MIGRATOR.run(&pool).await?;
    Ok(pool)
}

/// Starts a write transaction that takes SQLite's write lock at once.
///
/// A deferred transaction that reads first and writes later can fail with SQLITE_BUSY at the
/// upgrade without waiting (in WAL mode another writer may have moved the snapshot on);
/// `BEGIN IMMEDIATE` waits for the lock under `busy_timeout` instead, so concurrent writers
/// queue rather than fail.
pub async fn begin_write(pool: &SqlitePool) -> Result<Transaction<'static, Sqlite>, sqlx::Error> {
    pool.begin_with("BEGIN IMMEDIATE").await
}

/// Whether an error is a violated foreign key (a referenced row vanished meanwhile).
pub fn is_foreign_key_violation(err: &sqlx::Error) -> bool {
    err.as_database_error()
        .is_some_and(|e| matches!(e.kind(), sqlx::error::ErrorKind::ForeignKeyViolation))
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
