//! The `jobs` table: fits queued for the workers of any instance, claimed under a lease.
//!
//! A worker claims the oldest job that is queued, or running under a lease that ran out (its
//! instance died), and holds the lease by renewing it while it works. Finishing succeeds only
//! while the lease is still the worker's, in the same transaction as the models it stores, so a
//! job taken over by another instance is finished, and its models stored, exactly once. Lease
//! times are read from the database's clock, so instances' clocks need not agree.

use super::models::{self, NewModel};
use super::{from_json, on_db, retrying, to_json, Db, Page};
use serde::{Deserialize, Serialize};
use sqlx::FromRow;

/// Where a job stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobStatus {
    Queued,
    Running,
    Done,
    Failed,
}

impl JobStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Running => "running",
            Self::Done => "done",
            Self::Failed => "failed",
        }
    }

    fn parse(text: &str) -> Result<Self, sqlx::Error> {
        match text {
            "queued" => Ok(Self::Queued),
            "running" => Ok(Self::Running),
            "done" => Ok(Self::Done),
            "failed" => Ok(Self::Failed),
            other => Err(sqlx::Error::Decode(
                format!("unknown job status {other:?}").into(),
            )),
        }
    }
}

/// Why a job failed, in the service's error shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobError {
    pub code: String,
    pub message: String,
}

/// A job to queue: which fit, and its request body.
#[derive(Debug, Clone)]
pub struct NewJob {
    pub kind: String,
    pub request: serde_json::Value,
}

/// A stored job.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Job {
    pub id: i64,
    pub kind: String,
    pub status: JobStatus,
    pub attempts: i64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_ids: Option<Vec<i64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<JobError>,
    #[serde(skip)]
    pub request: serde_json::Value,
    pub created_at: String,
    pub updated_at: String,
}

#[derive(FromRow)]
struct JobRow {
    id: i64,
    kind: String,
    status: String,
    attempts: i64,
    model_ids: Option<String>,
    error: Option<String>,
    request: String,
    created_at: String,
    updated_at: String,
}

impl JobRow {
    fn into_job(self) -> Result<Job, sqlx::Error> {
        Ok(Job {
            id: self.id,
            kind: self.kind,
            status: JobStatus::parse(&self.status)?,
            attempts: self.attempts,
            model_ids: self
                .model_ids
                .map(|t| from_json("model_ids", &t))
                .transpose()?,
            error: self.error.map(|t| from_json("error", &t)).transpose()?,
            request: from_json("request", &self.request)?,
            created_at: self.created_at,
            updated_at: self.updated_at,
        })
    }
}

macro_rules! job_columns {
    () => {
        "id, kind, status, attempts, model_ids, error, request, created_at, updated_at"
    };
}

/// Each engine's clock: milliseconds since the Unix epoch, and the UTC timestamp text.
macro_rules! sqlite_ms {
    () => {
        "CAST((julianday('now') - 2440587.5) * 86400000 AS INTEGER)"
    };
}
macro_rules! sqlite_now {
    () => {
        "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')"
    };
}
macro_rules! pg_ms {
    () => {
        "CAST(EXTRACT(EPOCH FROM clock_timestamp()) * 1000 AS BIGINT)"
    };
}
macro_rules! pg_now {
    () => {
        "to_char(clock_timestamp() AT TIME ZONE 'UTC', 'YYYY-MM-DD\"T\"HH24:MI:SS.MS\"Z\"')"
    };
}

/// Queues a job; it is `queued` until a worker claims it.
pub async fn insert(db: &Db, job: &NewJob) -> Result<Job, sqlx::Error> {
    let request = to_json(&job.request);
    let row: JobRow = retrying!(async {
        on_db!(db, p => sqlx::query_as(concat!(
            "INSERT INTO jobs (kind, request) VALUES ($1, $2) RETURNING ",
            job_columns!()
        ))
        .bind(&job.kind)
        .bind(&request)
        .fetch_one(p)
        .await)
    })?;
    row.into_job()
}

/// The job with this id, if any.
pub async fn get(db: &Db, id: i64) -> Result<Option<Job>, sqlx::Error> {
    let row: Option<JobRow> = on_db!(db, p => sqlx::query_as(concat!(
        "SELECT ", job_columns!(), " FROM jobs WHERE id = $1"
    ))
    .bind(id)
    .fetch_optional(p)
    .await)?;
    row.map(JobRow::into_job).transpose()
}

/// One page of the jobs in id order, optionally those with one status only.
pub async fn list(db: &Db, status: Option<JobStatus>, page: Page) -> Result<Vec<Job>, sqlx::Error> {
    let status = status.map(JobStatus::as_str);
    let rows: Vec<JobRow> = on_db!(db, p => sqlx::query_as(concat!(
        "SELECT ", job_columns!(),
        " FROM jobs WHERE ($1 IS NULL OR status = $1) AND id > $2 ORDER BY id LIMIT $3"
    ))
    .bind(status)
    .bind(page.after)
    .bind(page.limit)
    .fetch_all(p)
    .await)?;
    rows.into_iter().map(JobRow::into_job).collect()
}

/// What the dashboard shows: every queued or running job (up to `limit`) and the `limit` most
/// recent of any status, newest first.
pub async fn recent(db: &Db, limit: i64) -> Result<Vec<Job>, sqlx::Error> {
    let rows: Vec<JobRow> = on_db!(db, p => sqlx::query_as(concat!(
        "SELECT ", job_columns!(), " FROM jobs WHERE id IN (",
        "SELECT id FROM (SELECT id FROM jobs WHERE status IN ('queued', 'running') ",
        "ORDER BY id DESC LIMIT $1) AS active ",
        "UNION SELECT id FROM (SELECT id FROM jobs ORDER BY id DESC LIMIT $1) AS latest",
        ") ORDER BY id DESC"
    ))
    .bind(limit)
    .fetch_all(p)
    .await)?;
    rows.into_iter().map(JobRow::into_job).collect()
}

/// Claims the oldest job that is queued or whose lease ran out, for `owner`, leased for
/// `lease_ms`; counts the attempt. `None` when there is nothing to do.
///
/// PostgreSQL: `FOR UPDATE SKIP LOCKED` lets workers of every instance claim at once, each a
/// different job, without waiting on each other. SQLite has one writer at a time, so the
/// single `UPDATE ... RETURNING` under the write lock is the claim.
pub async fn claim(db: &Db, owner: &str, lease_ms: i64) -> Result<Option<Job>, sqlx::Error> {
    let row: Option<JobRow> = retrying!(async {
        match db {
            Db::Sqlite(p) => {
                sqlx::query_as(concat!(
                "UPDATE jobs SET status = 'running', attempts = attempts + 1, lease_owner = $1, \
                     lease_until = ",
                sqlite_ms!(),
                " + $2, updated_at = ",
                sqlite_now!(),
                " WHERE id = (SELECT id FROM jobs WHERE status = 'queued' \
                     OR (status = 'running' AND lease_until < ",
                sqlite_ms!(),
                ") ORDER BY id LIMIT 1) \
                     RETURNING ",
                job_columns!()
            ))
                .bind(owner)
                .bind(lease_ms)
                .fetch_optional(p)
                .await
            }
            Db::Postgres(p) => {
                sqlx::query_as(concat!(
                "UPDATE jobs SET status = 'running', attempts = attempts + 1, lease_owner = $1, \
                     lease_until = ",
                pg_ms!(),
                " + $2, updated_at = ",
                pg_now!(),
                " WHERE id = (SELECT id FROM jobs WHERE status = 'queued' \
                     OR (status = 'running' AND lease_until < ",
                pg_ms!(),
                ") ORDER BY id LIMIT 1 \
                     FOR UPDATE SKIP LOCKED) RETURNING ",
                job_columns!()
            ))
                .bind(owner)
                .bind(lease_ms)
                .fetch_optional(p)
                .await
            }
        }
    })?;
    row.map(JobRow::into_job).transpose()
}

/// Extends `owner`'s lease on a running job; false when the lease is no longer its own.
pub async fn renew(db: &Db, id: i64, owner: &str, lease_ms: i64) -> Result<bool, sqlx::Error> {
    let done = retrying!(async {
        match db {
            Db::Sqlite(p) => sqlx::query(concat!(
                "UPDATE jobs SET lease_until = ",
                sqlite_ms!(),
                " + $1 \
                 WHERE id = $2 AND lease_owner = $3 AND status = 'running'"
            ))
            .bind(lease_ms)
            .bind(id)
            .bind(owner)
            .execute(p)
            .await
            .map(|r| r.rows_affected()),
            Db::Postgres(p) => sqlx::query(concat!(
                "UPDATE jobs SET lease_until = ",
                pg_ms!(),
                " + $1 \
                 WHERE id = $2 AND lease_owner = $3 AND status = 'running'"
            ))
            .bind(lease_ms)
            .bind(id)
            .bind(owner)
            .execute(p)
            .await
            .map(|r| r.rows_affected()),
        }
    })?;
    Ok(done > 0)
}

/// How a worker leaves a job it holds.
pub enum Outcome<'a> {
    /// The fit worked: store these models and mark the job done.
    Done(&'a [NewModel]),
    /// The fit failed for good.
    Failed(JobError),
    /// Give the job back to the queue (shutting down, or a fault worth another attempt).
    Release,
}

/// Finishes `owner`'s job with `outcome`, models and status in one transaction. Returns the
/// model ids stored, or `None` when the lease was lost (another worker has the job; nothing is
/// stored). A foreign-key violation (a source log deleted meanwhile) is returned as the error.
pub async fn finish(
    db: &Db,
    id: i64,
    owner: &str,
    outcome: &Outcome<'_>,
) -> Result<Option<Vec<i64>>, sqlx::Error> {
    retrying!(async {
        let mut tx = db.begin_write().await?;
        let mut ids = Vec::new();
        if let Outcome::Done(new) = outcome {
            for model in new.iter() {
                ids.push(models::insert(&mut tx, model).await?.id);
            }
        }
        let (status, model_ids, error) = match outcome {
            Outcome::Done(_) => ("done", Some(to_json(&ids)), None),
            Outcome::Failed(e) => ("failed", None, Some(to_json(e))),
            Outcome::Release => ("queued", None, None),
        };
        // The condition on the lease is what makes finishing happen once: a worker whose job
        // was taken over updates nothing, and its models roll back with this transaction.
        let updated = match &mut tx {
            super::Tx::Sqlite(t, _) => sqlx::query(concat!(
                "UPDATE jobs SET status = $1, model_ids = $2, error = $3, lease_owner = NULL, \
                 lease_until = NULL, updated_at = ",
                sqlite_now!(),
                " WHERE id = $4 AND lease_owner = $5 AND status = 'running'"
            ))
            .bind(status)
            .bind(&model_ids)
            .bind(&error)
            .bind(id)
            .bind(owner)
            .execute(&mut **t)
            .await?
            .rows_affected(),
            super::Tx::Postgres(t) => sqlx::query(concat!(
                "UPDATE jobs SET status = $1, model_ids = $2, error = $3, lease_owner = NULL, \
                 lease_until = NULL, updated_at = ",
                pg_now!(),
                " WHERE id = $4 AND lease_owner = $5 AND status = 'running'"
            ))
            .bind(status)
            .bind(&model_ids)
            .bind(&error)
            .bind(id)
            .bind(owner)
            .execute(&mut **t)
            .await?
            .rows_affected(),
        };
        if updated == 0 {
            return Ok(None); // dropping tx rolls the models back
        }
        tx.commit().await?;
        Ok(Some(ids))
    })
}
