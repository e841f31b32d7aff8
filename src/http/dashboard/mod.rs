//! The dashboard's routes: each loads what its page shows from the store and renders it with
//! [`crate::dashboard`], the pages themselves, functions of the stored models and logs.
//!
//! Pages are rendered on the server, plots included (SVG from [`crate::plot`]), so nothing is
//! fetched from elsewhere and nothing is built at run time; a small script embedded in the
//! binary sends the forms to the JSON API with the bearer token the user typed (kept in the
//! browser's localStorage). Reads are open and writes go through the API, so the page follows
//! the API's token rule by construction. Every page is sent with a Content-Security-Policy that
//! allows only this server's own script and style, as a second line behind the escaping.

mod query;
mod selection;

use super::extract::Path;
use super::logs::load_flight_log;
use super::models::{load_model, Include, ModelView};
use super::{AppResult, AppState};
use crate::dashboard::{compare, downloads, index, model_page, RECENT};
use crate::log::FlightLog;
use crate::store::{self, ModelFilter, StoredModel};
use axum::extract::{RawQuery, State};
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use query::PageQuery;

const SCRIPT: &str = include_str!("assets/dashboard.js");
const STYLE: &str = include_str!("assets/dashboard.css");
const CSP: &str = "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; \
                   form-action 'self'; base-uri 'none'; frame-ancestors 'none'";

/// A response with a body, its content type and the headers every dashboard answer has.
fn respond(body: String, content_type: &'static str) -> Response {
    let mut response = body.into_response();
    let headers = response.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    headers.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(CSP),
    );
    headers.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    headers.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    // frame-ancestors in the CSP, and the same for browsers that only know the older header.
    headers.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    response
}

fn page_response(html: String) -> Response {
    respond(html, "text/html; charset=utf-8")
}

/// A download: `attachment` with a file name made of the model's id only.
fn download(body: String, content_type: &'static str, id: i64, ext: &str) -> Response {
    let mut response = respond(body, content_type);
    let disposition = format!("attachment; filename=\"quadid-model-{id}.{ext}\"");
    if let Ok(v) = HeaderValue::from_str(&disposition) {
        response
            .headers_mut()
            .insert(header::CONTENT_DISPOSITION, v);
    }
    response
}

/// Rows read oldest first (one more than [`RECENT`] at most), newest first and cut to
/// [`RECENT`], with whether any were cut.
fn newest_first<T>(mut rows: Vec<T>) -> (Vec<T>, bool) {
    rows.reverse();
    let more = rows.len() > RECENT;
    rows.truncate(RECENT);
    (rows, more)
}

/// `GET /`.
pub async fn index(State(state): State<AppState>, RawQuery(raw): RawQuery) -> AppResult<Response> {
    let q = PageQuery::parse(raw.as_deref());
    let filter = ModelFilter {
        kind: q.get("kind").map(str::to_string),
        log: q.int("log")?,
        drone: q.get("drone").map(str::to_string),
        tag: q.get("tag").map(str::to_string),
    };
    let kinds = store::models::kinds(&state.db).await?;
    let (models, more_models) =
        newest_first(store::models::newest(&state.db, &filter, RECENT + 1).await?);
    let (logs, more_logs) = newest_first(store::logs::newest(&state.db, None, RECENT + 1).await?);
    let jobs = store::jobs::recent(&state.db, 20).await?;
    let data = index::IndexData {
        models,
        more_models,
        kinds,
        logs,
        more_logs,
        jobs,
        filter,
        token_required: state.config.token.is_some(),
    };
    Ok(page_response(
        state.compute(move || index::render(&data)).await?,
    ))
}

/// The model's source logs that still exist, parsed; one that fails to load is left out (the
/// page says so) rather than failing the page.
async fn source_logs(state: &AppState, model: &StoredModel) -> Vec<FlightLog> {
    let mut out = Vec::new();
    for id in model.sources.iter().filter_map(|s| s.log_id) {
        match load_flight_log(state, id).await {
            Ok((_, log)) => out.push(log),
            Err(e) => {
                tracing::warn!(model = model.id, log = id, error = %e, "source log not loaded for the model page")
            }
        }
    }
    out
}

/// `GET /models/{id}`.
pub async fn model_page(State(state): State<AppState>, Path(id): Path<i64>) -> AppResult<Response> {
    let model = load_model(&state, id).await?;
    let logs = source_logs(&state, &model).await;
    let (recent_models, _) =
        newest_first(store::models::newest(&state.db, &ModelFilter::default(), RECENT).await?);
    let (recent_logs, _) = newest_first(store::logs::newest(&state.db, None, RECENT).await?);
    let data = model_page::PageData {
        model,
        logs,
        recent_models,
        recent_logs,
        token_required: state.config.token.is_some(),
    };
    Ok(page_response(
        state.compute(move || model_page::render(&data)).await?,
    ))
}

/// `GET /drones/{drone}/validation`: the drone's cross-validation matrix.
pub async fn drone_validation_page(
    State(state): State<AppState>,
    Path(drone): Path<String>,
) -> AppResult<Response> {
    let m = super::validate::drone_matrix(&state, drone).await?;
    let token = state.config.token.is_some();
    Ok(page_response(
        state
            .compute(move || crate::dashboard::validation::render(&m, token))
            .await?,
    ))
}

/// `GET /compare?log=ID&models=1,2`.
pub async fn compare_page(
    State(state): State<AppState>,
    RawQuery(raw): RawQuery,
) -> AppResult<Response> {
    let q = PageQuery::parse(raw.as_deref());
    let log_id = q.int("log")?.ok_or_else(|| {
        super::AppError::invalid("missing_log", "name the log: /compare?log=ID&models=1,2")
    })?;
    let ids = q.ints("models")?;
    if ids.is_empty() {
        return Err(super::AppError::invalid(
            "no_models",
            "tick at least one model: /compare?log=ID&models=1,2",
        ));
    }
    crate::api::limits::check_ids("models", &ids)?;
    let (stored, flight) = load_flight_log(&state, log_id).await?;
    let mut models = Vec::with_capacity(ids.len());
    for id in ids {
        models.push(load_model(&state, id).await?);
    }
    let given = [q.get("input"), q.get("output"), q.get("window")];
    let cols = selection::choose(&stored, &models, given)?;
    let token = state.config.token.is_some();
    let changed_only = q.get("changed").is_some_and(|v| v == "1" || v == "true");
    let html = state
        .compute(move || compare::render(&stored, &flight, models, &cols, changed_only, token))
        .await??;
    Ok(page_response(html))
}

/// `GET /models/{id}/download.json`: the model as `GET /api/models/{id}?include=` with every
/// long array gives it (a download is the whole record).
pub async fn download_json(
    State(state): State<AppState>,
    Path(id): Path<i64>,
) -> AppResult<Response> {
    let view = ModelView::with(load_model(&state, id).await?, Include::ALL);
    let body = serde_json::to_string_pretty(&view)
        .map_err(|e| super::AppError::Internal(e.to_string()))?;
    Ok(download(body, "application/json", id, "json"))
}

/// `GET /models/{id}/download.m`.
pub async fn download_matlab(
    State(state): State<AppState>,
    Path(id): Path<i64>,
) -> AppResult<Response> {
    let model = load_model(&state, id).await?;
    Ok(download(
        downloads::matlab(&model),
        "text/plain; charset=utf-8",
        id,
        "m",
    ))
}

/// `GET /models/{id}/download.py`.
pub async fn download_python(
    State(state): State<AppState>,
    Path(id): Path<i64>,
) -> AppResult<Response> {
    let model = load_model(&state, id).await?;
    Ok(download(
        downloads::python(&model),
        "text/plain; charset=utf-8",
        id,
        "py",
    ))
}

pub async fn script() -> Response {
    respond(SCRIPT.to_string(), "text/javascript; charset=utf-8")
}

pub async fn style() -> Response {
    respond(STYLE.to_string(), "text/css; charset=utf-8")
}
