//! `GET /healthz`: the process is up and its database answers.

use super::{AppResult, AppState};
use axum::extract::State;
use axum::Json;
use serde_json::{json, Value};

pub async fn healthz(State(state): State<AppState>) -> AppResult<Json<Value>> {
    state.db.ping().await?;
    Ok(Json(
        json!({ "status": "ok", "version": env!("CARGO_PKG_VERSION") }),
    ))
}
