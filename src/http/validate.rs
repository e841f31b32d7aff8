//! `POST /api/models/{id}/validate`: a stored model judged on stored logs (MATLAB's `compare`
//! and `resid` as one report, see [`crate::identify::validate`]).

use super::error::AppError;
use super::extract::{Json, Path};
use super::logs::load_flight_log;
use super::models::load_model;
use super::{AppResult, AppState};
use crate::api::ValidateRequest;
use crate::dashboard::validation::{self as matrix, CrossValidation};
use crate::identify::pitch::{plan_pitch, PitchPlan, PitchPlanOptions};
use crate::identify::plan::{self, Plan, PlanOptions};
use crate::identify::{self, Fit, ValidateOptions, Validation};
use crate::store::{self, ModelFilter};
use axum::extract::State;
use serde::Serialize;

#[derive(Serialize)]
pub struct LogValidation {
    log_id: i64,
    #[serde(flatten)]
    validation: Validation,
}

#[derive(Serialize)]
pub struct ValidationReport {
    model_id: i64,
    /// Every log passes.
    pass: bool,
    validations: Vec<LogValidation>,
}

/// `POST /api/models/{id}/validate`.
pub async fn validate_model(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    Json(req): Json<ValidateRequest>,
) -> AppResult<axum::Json<ValidationReport>> {
    let (ids, lags) = req.check()?;
    let model = load_model(&state, id).await?;
    let mut validations = Vec::with_capacity(ids.len());
    for log_id in ids {
        let (stored, log) = load_flight_log(&state, log_id).await?;
        let opts = ValidateOptions {
            kp: req.kp.or(stored.meta.kp),
            window: req.window,
            input: req.input.clone(),
            output: req.output.clone(),
            reference: req
                .reference
                .clone()
                .or_else(|| stored.meta.reference.clone()),
            lags,
        };
        let fit = model.fit.clone();
        let validation = state
            .compute(move || identify::validate(&fit, &log, &opts))
            .await?
            .map_err(|e| AppError::invalid(e.code(), format!("log {log_id}: {e}")))?;
        validations.push(LogValidation { log_id, validation });
    }
    Ok(axum::Json(ValidationReport {
        model_id: id,
        pass: validations.iter().all(|v| v.validation.pass),
        validations,
    }))
}

/// Every model of a drone judged on every log of it (the newest [`matrix::MAX_SIDE`] of each).
pub(super) async fn drone_matrix(state: &AppState, drone: String) -> AppResult<CrossValidation> {
    let filter = ModelFilter {
        drone: Some(drone.clone()),
        ..Default::default()
    };
    // One more than the matrix shows of each, for it to tell that there were more.
    let models = store::models::newest(&state.db, &filter, matrix::MAX_SIDE + 1).await?;
    let stored = store::logs::newest(&state.db, Some(&drone), matrix::MAX_SIDE + 1).await?;
    let skip = stored.len().saturating_sub(matrix::MAX_SIDE);
    let mut logs = Vec::with_capacity(stored.len() - skip);
    for s in stored.into_iter().skip(skip) {
        logs.push(load_flight_log(state, s.id).await?);
    }
    // The log list was cut to the newest here; say so if it was longer.
    let cut = skip > 0;
    let mut m = state
        .compute(move || matrix::matrix(&drone, models, logs))
        .await?;
    m.limited |= cut;
    Ok(m)
}

/// `GET /api/drones/{drone}/validation`.
pub async fn drone_validation(
    State(state): State<AppState>,
    Path(drone): Path<String>,
) -> AppResult<axum::Json<CrossValidation>> {
    Ok(axum::Json(drone_matrix(&state, drone).await?))
}

/// A plan as the route answers it: height flights or pitch tests, by the model's kind.
#[derive(Debug, serde::Serialize)]
#[serde(untagged)]
pub enum PlanAnswer {
    Height(Plan),
    Pitch(PitchPlan),
}

/// `POST /api/models/{id}/plan`: the experiments that would shrink the model's intervals most,
/// height flights for a height loop model (see [`crate::identify::plan`]) and sinusoid tests
/// for a pitch-sine model (see [`crate::identify::pitch::plan`]); the body is the plan's
/// limits, all optional, those of the model's kind.
pub async fn plan_model(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    Json(body): Json<serde_json::Map<String, serde_json::Value>>,
) -> AppResult<axum::Json<PlanAnswer>> {
    let model = load_model(&state, id).await?;
    let fit = model.fit;
    let options = |what: &str, e: serde_json::Error| {
        AppError::invalid("invalid_json", format!("{what} plan options: {e}"))
    };
    let body = serde_json::Value::Object(body);
    let answer = match fit {
        Fit::PitchSine(f) => {
            let opts: PitchPlanOptions =
                serde_json::from_value(body).map_err(|e| options("pitch", e))?;
            state
                .compute(move || plan_pitch(&f, &opts).map(PlanAnswer::Pitch))
                .await?
        }
        fit => {
            let opts: PlanOptions =
                serde_json::from_value(body).map_err(|e| options("height", e))?;
            state
                .compute(move || plan::plan(&fit, &opts).map(PlanAnswer::Height))
                .await?
        }
    };
    answer
        .map(axum::Json)
        .map_err(|e| AppError::invalid(e.code(), e.to_string()))
}
