//! `/api/logs`: uploading flight logs, listing and reading them, their data, deleting them.

use super::cache::LogKey;
use super::error::AppError;
use super::extract::{Path, Query};
use super::page::{listing, PageRequest};
use super::respond::{created, negotiate, Table};
use super::upload::{read_upload, Upload};
use super::{AppResult, AppState};
use crate::api::limits::check_points;
use crate::api::parse_meta;
use crate::log::{FlightLog, LogError};
use crate::store::{self, NewLog, StoredLog};
use axum::extract::{Request, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};

/// The time column of a CSV upload that names none.
pub const DEFAULT_TIME_COLUMN: &str = "t";

impl From<LogError> for AppError {
    fn from(e: LogError) -> Self {
        AppError::invalid(e.code(), e.to_string())
    }
}

/// `POST /api/logs`: 201 with the new log, or 200 with the stored one if these exact bytes
/// were uploaded before.
pub async fn create_log(State(state): State<AppState>, req: Request) -> AppResult<Response> {
    let upload = read_upload(&state, req).await?;
    let (new, parsed) = parse_upload(&state, upload).await?;
    // The first fit of a log just uploaded need not parse it again. (Keyed by what it was
    // parsed with: bytes stored before under another name keep their own key.)
    let key = LogKey {
        sha256: new.sha256.clone(),
        name: new.name.clone(),
        time_column: new.time_column.clone(),
    };
    let (log, is_new) = store::logs::insert(&state.db, new).await?;
    state.logs.put(key, std::sync::Arc::new(parsed));
    if is_new {
        Ok(created(&format!("/api/logs/{}", log.id), &log))
    } else {
        Ok(axum::Json(log).into_response())
    }
}

/// Validates an upload: the file parses as a flight log and the metadata names its columns.
/// The log to store, and its parsed data.
async fn parse_upload(state: &AppState, upload: Upload) -> AppResult<(NewLog, FlightLog)> {
    let meta = parse_meta(&upload.fields)?;
    let is_mat = upload.bytes.starts_with(b"MATLAB");
    let name = upload.fields.name.clone().filter(|n| !n.trim().is_empty());
    let name = name
        .or(upload.file_name)
        .unwrap_or_else(|| if is_mat { "upload.mat" } else { "upload.csv" }.into());
    let time = upload
        .fields
        .time
        .clone()
        .unwrap_or_else(|| DEFAULT_TIME_COLUMN.into());
    let (bytes, sha256) = (upload.bytes, upload.sha256);
    // Parsing a long log is CPU work: off the async threads, and behind the same bounded pool
    // as the fits, so a burst of large uploads cannot exhaust memory. (It was hashed as it
    // arrived.)
    let (log, bytes) = state
        .compute(move || (FlightLog::from_bytes(&name, &bytes, &time), bytes))
        .await?;
    let log = log?;
    for (role, column) in &meta.mapping {
        if column != log.time_name() {
            log.column(column)
                .map_err(|e| AppError::invalid(e.code(), format!("columns: {role}: {e}")))?;
        }
    }
    let new = NewLog {
        name: log.name().to_string(),
        sha256,
        format: if is_mat { "mat" } else { "csv" },
        // Without a copy when the body arrived as one buffer.
        bytes: Vec::from(bytes),
        time_column: log.time_name().to_string(),
        columns: log.column_names().into_iter().map(str::to_string).collect(),
        samples: log.len(),
        sample_time: log.sample_time(),
        duration: log.duration(),
        meta,
    };
    Ok((new, log))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ListQuery {
    drone: Option<String>,
    limit: Option<String>,
    cursor: Option<String>,
}

/// `GET /api/logs`: one page, `{"logs": [...], "next": cursor or null}`.
pub async fn list_logs(
    State(state): State<AppState>,
    Query(q): Query<ListQuery>,
) -> AppResult<axum::Json<serde_json::Value>> {
    let page = PageRequest::parse(q.limit.as_deref(), q.cursor.as_deref())?;
    let rows = store::logs::list(&state.db, q.drone.as_deref(), page.fetch()).await?;
    let (rows, next) = page.finish(rows, |l| l.id);
    Ok(listing("logs", &rows, next))
}

/// The log with this id, or a 404 naming it.
pub async fn load_log(state: &AppState, id: i64) -> AppResult<StoredLog> {
    store::logs::get(&state.db, id)
        .await?
        .ok_or(AppError::NotFound {
            resource: "log",
            id,
        })
}

/// A stored log and its parsed data: from the cache of parsed logs when these bytes were
/// parsed before under this name and time column, else read and parsed again (parsing is
/// fast; the bytes are the record).
pub async fn load_flight_log(state: &AppState, id: i64) -> AppResult<(StoredLog, FlightLog)> {
    let log = load_log(state, id).await?;
    let key = LogKey {
        sha256: log.sha256.clone(),
        name: log.name.clone(),
        time_column: log.time_column.clone(),
    };
    if let Some(parsed) = state.logs.get(&key) {
        return Ok((log, FlightLog::clone(&parsed)));
    }
    let bytes = store::logs::get_bytes(&state.db, id)
        .await?
        .ok_or(AppError::NotFound {
            resource: "log",
            id,
        })?;
    let (name, time) = (log.name.clone(), log.time_column.clone());
    let parsed = state
        .blocking(move || FlightLog::from_bytes(&name, &bytes, &time))
        .await?;
    // It parsed when it was stored, so failing now is the server's fault, not the client's.
    let parsed =
        parsed.map_err(|e| AppError::Internal(format!("stored log {id} no longer parses: {e}")))?;
    let parsed = std::sync::Arc::new(parsed);
    state.logs.put(key, parsed.clone());
    Ok((log, FlightLog::clone(&parsed)))
}

pub async fn get_log(
    State(state): State<AppState>,
    Path(id): Path<i64>,
) -> AppResult<axum::Json<StoredLog>> {
    Ok(axum::Json(load_log(&state, id).await?))
}

pub async fn delete_log(
    State(state): State<AppState>,
    Path(id): Path<i64>,
) -> AppResult<StatusCode> {
    let deleted = store::logs::delete(&state.db, id).await;
    // The models fitted on it now name no stored log.
    state.models.invalidate();
    if !deleted? {
        return Err(AppError::NotFound {
            resource: "log",
            id,
        });
    }
    Ok(StatusCode::NO_CONTENT)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataQuery {
    /// Comma-separated signal columns; all of them when absent.
    columns: Option<String>,
    /// `START,END` in seconds.
    window: Option<String>,
}

#[derive(Serialize)]
struct LogData {
    log_id: i64,
    time_column: String,
    time: Vec<f64>,
    columns: serde_json::Map<String, serde_json::Value>,
}

/// `GET /api/logs/{id}/data`: the samples as JSON, or as CSV for `Accept: text/csv`.
pub async fn get_log_data(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    Query(q): Query<DataQuery>,
    headers: HeaderMap,
) -> AppResult<Response> {
    let (stored, log) = load_flight_log(&state, id).await?;
    let log = match q.window.as_deref().filter(|w| !w.trim().is_empty()) {
        Some(w) => {
            let [t0, t1] = parse_window(w)?;
            log.window(t0, t1)?
        }
        None => log,
    };
    check_points("window", log.len())?;
    let names: Vec<String> = match q.columns.as_deref().filter(|c| !c.trim().is_empty()) {
        Some(list) => list.split(',').map(|c| c.trim().to_string()).collect(),
        None => stored.columns.clone(),
    };
    let mut table = Table::default();
    table.push(log.time_name(), log.time().to_vec());
    let mut columns = serde_json::Map::new();
    for name in &names {
        let values = log.column(name)?.to_vec();
        columns.insert(name.clone(), serde_json::json!(values));
        table.push(name.clone(), values);
    }
    let data = LogData {
        log_id: id,
        time_column: log.time_name().to_string(),
        time: log.time().to_vec(),
        columns,
    };
    Ok(negotiate(&headers, StatusCode::OK, &data, || table))
}

/// `START,END` in seconds, START < END.
pub fn parse_window(text: &str) -> AppResult<[f64; 2]> {
    let bad = || {
        AppError::invalid(
            "invalid_window",
            format!("window must be START,END in seconds, got {text:?}"),
        )
    };
    let (a, b) = text.split_once(',').ok_or_else(bad)?;
    let (a, b): (f64, f64) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if a.is_finite() && b.is_finite() && a < b {
        Ok([a, b])
    } else {
        Err(bad())
    }
}
