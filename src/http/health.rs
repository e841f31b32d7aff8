//! `GET /healthz`: the process is up and its database answers; how busy its compute workers are.

use super::{AppResult, AppState};
use axum::extract::State;
use axum::Json;
use serde_json::{json, Value};

pub async fn healthz(State(state): State<AppState>) -> AppResult<Json<Value>> {
    state.db.ping().await?;
    let (workers, busy) = state.workers();
    Ok(Json(json!({
        "status": "ok",
        "version": env!("CARGO_PKG_VERSION"),
        "compute": { "workers": workers, "busy": busy },
    })))
}
