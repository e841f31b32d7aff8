//! `GET /healthz`: the process is up (liveness), with how busy its compute workers are; it
//! touches no database, so it answers at once however loaded the store is. `GET /readyz`: the
//! database answers too (readiness), within 2 s, else 503.

use super::{AppError, AppResult, AppState};
use axum::extract::State;
use axum::Json;
use serde_json::{json, Value};
use std::time::Duration;

/// How long `/readyz` waits for the database before saying it is not ready.
const READY_WAIT: Duration = Duration::from_secs(2);

pub async fn healthz(State(state): State<AppState>) -> Json<Value> {
    let (workers, busy) = state.workers();
    Json(json!({
        "status": "ok",
        "version": env!("CARGO_PKG_VERSION"),
        "compute": { "workers": workers, "busy": busy },
    }))
}

pub async fn readyz(State(state): State<AppState>) -> AppResult<Json<Value>> {
    let not_ready = |why: String| AppError::Unavailable {
        code: "database_unavailable",
        message: format!("the database does not answer: {why}"),
    };
    match tokio::time::timeout(READY_WAIT, state.db.ping()).await {
        Ok(Ok(())) => Ok(Json(json!({ "status": "ready" }))),
        Ok(Err(e)) => Err(not_ready(e.to_string())),
        Err(_) => Err(not_ready(format!(
            "no answer within {} s",
            READY_WAIT.as_secs()
        ))),
    }
}
