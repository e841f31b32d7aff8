//! `/api/jobs` and the job workers: fits queued with `"async": true`, run by whichever
//! instance claims them first.
//!
//! Every instance runs `job_workers` workers over the one database (see `store::jobs`). A
//! worker claims a job under a lease, renews the lease while the fit runs, and finishes the job
//! (its models and its status in one transaction) only if the lease is still its own; an
//! instance killed mid-job stops renewing, and after the lease runs out another instance's
//! worker claims the job and runs it again from its request. A job is attempted at most
//! [`MAX_ATTEMPTS`] times. The fit itself is [`fits::fit_models`], the synchronous routes'
//! code.

use super::error::AppError;
use super::extract::{Path, Query};
use super::fits::{self, FitKind};
use super::page::{listing, PageRequest};
use super::{AppResult, AppState};
use crate::store::jobs::{JobError, Outcome};
use crate::store::{self, Job, JobStatus, NewJob, NewModel};
use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use serde_json::{json, Value};
use tokio::sync::watch;
use tokio::task::JoinHandle;

/// How many times a job is started before it is given up as failed.
pub const MAX_ATTEMPTS: i64 = 3;

/// Queues a fit request as a job: 202 with `{"job": {...}}` and its `Location`.
pub async fn enqueue(state: &AppState, kind: FitKind, body: Value) -> AppResult<Response> {
    if !body.is_object() {
        return Err(AppError::invalid(
            "invalid_body",
            "the body must be a JSON object of fit options",
        ));
    }
    let job = store::jobs::insert(
        &state.db,
        &NewJob {
            kind: kind.as_str().to_string(),
            request: body,
        },
    )
    .await?;
    state.jobs_wake.notify_one();
    let location = format!("/api/jobs/{}", job.id);
    Ok((
        StatusCode::ACCEPTED,
        [(header::LOCATION, location)],
        axum::Json(json!({ "job": job })),
    )
        .into_response())
}

pub async fn get_job(State(state): State<AppState>, Path(id): Path<i64>) -> AppResult<Response> {
    let job = store::jobs::get(&state.db, id)
        .await?
        .ok_or(AppError::NotFound {
            resource: "job",
            id,
        })?;
    Ok(axum::Json(job).into_response())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ListQuery {
    status: Option<JobStatus>,
    limit: Option<String>,
    cursor: Option<String>,
}

/// `GET /api/jobs`: one page in id order, `{"jobs": [...], "next": cursor or null}`.
pub async fn list_jobs(
    State(state): State<AppState>,
    Query(q): Query<ListQuery>,
) -> AppResult<Response> {
    let page = PageRequest::parse(q.limit.as_deref(), q.cursor.as_deref())?;
    let jobs = store::jobs::list(&state.db, q.status, page.fetch()).await?;
    let (jobs, next) = page.finish(jobs, |j| j.id);
    Ok(listing("jobs", &jobs, next).into_response())
}

/// Starts this instance's workers; they stop claiming when `stop` turns true, and give back
/// (re-queue) a job they hold.
pub fn start_workers(state: &AppState, stop: watch::Receiver<bool>) -> Vec<JoinHandle<()>> {
    let instance = instance_name();
    (0..state.config.job_workers)
        .map(|i| {
            let owner = format!("{instance}/{i}");
            tokio::spawn(work(state.clone(), owner, stop.clone()))
        })
        .collect()
}

/// A name unique to this process, for lease ownership and logs.
fn instance_name() -> String {
    let host = std::env::var("HOSTNAME").unwrap_or_else(|_| "host".into());
    let started = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    format!("{host}:{}:{started:x}", std::process::id())
}

fn lease_ms(state: &AppState) -> i64 {
    state.config.job_lease.as_millis() as i64
}

async fn work(state: AppState, owner: String, mut stop: watch::Receiver<bool>) {
    while !*stop.borrow() {
        match store::jobs::claim(&state.db, &owner, lease_ms(&state)).await {
            Ok(Some(job)) => {
                tracing::info!(job = job.id, attempt = job.attempts, %owner, "job claimed");
                run(&state, &owner, job, &mut stop).await;
            }
            Ok(None) => idle(&state, &mut stop).await,
            Err(e) => {
                tracing::warn!(error = %e, "claiming a job failed");
                idle(&state, &mut stop).await;
            }
        }
    }
}

async fn idle(state: &AppState, stop: &mut watch::Receiver<bool>) {
    tokio::select! {
        _ = tokio::time::sleep(state.config.job_poll) => {}
        _ = state.jobs_wake.notified() => {}
        _ = stop.changed() => {}
    }
}

/// Runs a claimed job to its end, or gives it back.
async fn run(state: &AppState, owner: &str, job: Job, stop: &mut watch::Receiver<bool>) {
    let result = if job.attempts > MAX_ATTEMPTS {
        Err(AppError::Unprocessable {
            code: "job_abandoned",
            message: format!("the job was started {MAX_ATTEMPTS} times and never finished"),
        })
    } else {
        match under_lease(state, owner, &job, stop).await {
            Some(result) => result,
            None => return,
        }
    };
    let error;
    let outcome = match &result {
        Ok(models) => Outcome::Done(models),
        Err(e) if worth_retrying(e) && job.attempts < MAX_ATTEMPTS => {
            tracing::warn!(job = job.id, error = %e, "job failed on a server fault: re-queued");
            Outcome::Release
        }
        Err(e) => {
            error = job_error(e);
            Outcome::Failed(error)
        }
    };
    finish(state, owner, &job, &outcome).await;
}

/// The fit of `job`, while its lease is renewed; `None` if the lease was lost or the instance
/// is stopping (then the job is given back).
async fn under_lease(
    state: &AppState,
    owner: &str,
    job: &Job,
    stop: &mut watch::Receiver<bool>,
) -> Option<AppResult<Vec<NewModel>>> {
    let hold = state.config.job_hold;
    let kind = FitKind::parse(&job.kind);
    let request = job.request.clone();
    let fit = async move {
        // Test-only: QUADID_JOB_HOLD_MS keeps a claimed job running this long before its fit,
        // so a test can kill the instance mid-job. Zero (the default) in service.
        if !hold.is_zero() {
            tokio::time::sleep(hold).await;
        }
        match kind {
            Some(kind) => fits::fit_models(state, kind, request).await,
            None => Err(AppError::Internal("a job of an unknown kind".into())),
        }
    };
    tokio::pin!(fit);
    let mut renew = tokio::time::interval(state.config.job_lease / 3);
    renew.tick().await;
    loop {
        tokio::select! {
            result = &mut fit => return Some(result),
            _ = renew.tick() => {
                match store::jobs::renew(&state.db, job.id, owner, lease_ms(state)).await {
                    Ok(true) => {}
                    Ok(false) => {
                        tracing::warn!(job = job.id, "job lease lost: another instance has it");
                        return None;
                    }
                    Err(e) => tracing::warn!(job = job.id, error = %e, "renewing a job lease failed"),
                }
            }
            _ = stop.changed() => {
                finish(state, owner, job, &Outcome::Release).await;
                return None;
            }
        }
    }
}

async fn finish(state: &AppState, owner: &str, job: &Job, outcome: &Outcome<'_>) {
    match store::jobs::finish(&state.db, job.id, owner, outcome).await {
        Ok(Some(ids)) => tracing::info!(job = job.id, models = ?ids, "job finished"),
        Ok(None) => tracing::warn!(
            job = job.id,
            "job lease lost before finishing: nothing stored"
        ),
        Err(e) if store::is_foreign_key_violation(&e) => {
            let gone = JobError {
                code: "log_deleted".into(),
                message: "a source log was deleted while the model was built".into(),
            };
            let _ = store::jobs::finish(&state.db, job.id, owner, &Outcome::Failed(gone)).await;
        }
        // The lease runs out and another worker takes the job up again.
        Err(e) => tracing::error!(job = job.id, error = %e, "finishing a job failed"),
    }
}

/// Server faults may pass; a client's mistake or data that cannot be fitted will not.
fn worth_retrying(e: &AppError) -> bool {
    e.status().is_server_error()
}

/// The error a failed job shows, as a response would: server faults without their details.
fn job_error(e: &AppError) -> JobError {
    let message = match e.status().is_server_error() {
        true => {
            tracing::error!(error = %e, "job failed");
            "internal server error; the server log has the details".to_string()
        }
        false => e.to_string(),
    };
    JobError {
        code: e.code().to_string(),
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_client_mistake_is_not_retried_and_shows_its_message() {
        let e = AppError::invalid("invalid_option", "kp: must be positive");
        assert!(!worth_retrying(&e));
        assert_eq!(job_error(&e).message, "kp: must be positive");
        let e = AppError::Internal("disk on fire".into());
        assert!(worth_retrying(&e));
        assert!(!job_error(&e).message.contains("disk"));
    }

    #[test]
    fn a_job_status_reads_as_its_lowercase_name() {
        let s: JobStatus = serde_json::from_value(json!("running")).unwrap();
        assert_eq!(s, JobStatus::Running);
    }
}
