//! `POST /api/compare`: several stored models on one log's input, each with its fit % on the
//! log's output, so prediction and measurement can be set side by side.

use super::error::AppError;
use super::extract::Json;
use super::logs::load_flight_log;
use super::models::load_model;
use super::respond::{negotiate, Table};
use super::simulate::{
    fit_percent, log_signals, own_selection, respond_from, LogSignals, OwnSelection,
};
use super::{AppResult, AppState};
use crate::api::CompareRequest;
use crate::dashboard::side_by_side::{parameter_rows, step_metrics, ParameterRow, StepMetrics};
use crate::store::StoredModel;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::Response;
use serde::Serialize;

#[derive(Serialize)]
struct Comparison {
    log_id: i64,
    input: String,
    output: String,
    time: Vec<f64>,
    measured: Vec<f64>,
    models: Vec<ModelOutput>,
    /// The models' parameters side by side with their intervals, flagged where two do not
    /// overlap.
    parameters: Vec<ParameterRow>,
    /// Each model's unit step metrics.
    step_metrics: Vec<StepMetrics>,
}

#[derive(Serialize)]
struct ModelOutput {
    model_id: i64,
    name: String,
    kind: crate::identify::FitKind,
    output: Vec<f64>,
    fit_percent: f64,
}

/// `POST /api/compare`: several models on one log's input, each with its fit % on its output.
pub async fn compare_models(
    State(state): State<AppState>,
    headers: HeaderMap,
    Json(req): Json<CompareRequest>,
) -> AppResult<Response> {
    req.check()?;
    let (stored, log) = load_flight_log(&state, req.log_id).await?;
    let mut compared = Vec::with_capacity(req.model_ids.len());
    for &id in &req.model_ids {
        compared.push(load_model(&state, id).await?);
    }
    // What the request leaves out comes from the first model's own fit on this log.
    let own = match compared.first() {
        Some(first) => own_selection(first, req.log_id),
        None => OwnSelection::default(),
    };
    let asked = (req.input.as_deref(), req.output.as_deref(), req.window);
    let sig = log_signals(&stored, &log, asked, own.selection.as_ref())?;
    let (Some(measured), Some(output)) = (sig.measured.clone(), sig.output_name.clone()) else {
        let message = format!(
            "log {}: name the output column (`output`) to compare with",
            req.log_id
        );
        return Err(AppError::invalid("missing_output", message));
    };
    let models =
        simulate_models(&state, &compared, &sig, &measured, req.log_id, req.window).await?;
    let (parameters, step_metrics) = state
        .compute(move || (parameter_rows(&compared), step_metrics(&compared)))
        .await?;
    let cmp = Comparison {
        log_id: req.log_id,
        input: sig.input_name,
        output,
        time: sig.time,
        measured,
        models,
        parameters,
        step_metrics,
    };
    Ok(negotiate(&headers, StatusCode::OK, &cmp, || table(&cmp)))
}

/// Each model on the log's input, from rest at the log's first levels.
async fn simulate_models(
    state: &AppState,
    stored: &[StoredModel],
    sig: &LogSignals,
    measured: &[f64],
    log_id: i64,
    window: Option<[f64; 2]>,
) -> AppResult<Vec<ModelOutput>> {
    let mut models = Vec::with_capacity(stored.len());
    for model in stored {
        // A model on its own window rests at its own fitted level.
        let own = own_selection(&model, log_id);
        let same_window = sig
            .time
            .first()
            .zip(own.window())
            .is_some_and(|(t0, w)| (t0 - w[0]).abs() < 1e-9 || window == Some(w));
        let offset = own.offset.filter(|_| same_window);
        let (tf, s, y) = (model.tf.clone(), sig.clone(), measured.to_vec());
        let yhat = state
            .compute(move || respond_from(&tf, &s.time, &s.input, Some(&y), offset))
            .await??;
        models.push(ModelOutput {
            model_id: model.id,
            kind: model.kind(),
            name: model.name.clone(),
            fit_percent: fit_percent(measured, &yhat),
            output: yhat,
        });
    }
    Ok(models)
}

/// time, measured, then one `model_ID` column per model.
fn table(cmp: &Comparison) -> Table {
    let mut t = Table::default();
    t.push("time", cmp.time.clone());
    t.push("measured", cmp.measured.clone());
    for m in &cmp.models {
        t.push(format!("model_{}", m.model_id), m.output.clone());
    }
    t
}
