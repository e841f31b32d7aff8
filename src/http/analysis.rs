//! What a stored model's transfer function says by itself: Bode data, poles and zeros, and its
//! step response with the step metrics.

use super::error::AppError;
use super::extract::{Path, Query};
use super::limits::{check_points, grid_points, over_limit, MAX_POINTS};
use super::models::load_model;
use super::respond::{negotiate, Table};
use super::{AppResult, AppState};
use crate::model::tf::{pairs, PoleDamping};
use crate::model::{FrequencyResponse, TransferFunction};
use crate::simulate::{step_info, step_response, time_grid, StepInfo, TimeResponse};
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodeQuery {
    /// Comma-separated frequencies in rad/s; otherwise `n` log-spaced from `w_min` to `w_max`.
    w: Option<String>,
    w_min: Option<f64>,
    w_max: Option<f64>,
    n: Option<usize>,
}

#[derive(Serialize)]
struct Bode {
    model_id: i64,
    #[serde(flatten)]
    response: FrequencyResponse,
    phase_deg: Vec<f64>,
}

/// The frequency grid of a Bode request, its size checked before anything is allocated.
fn omega(q: &BodeQuery) -> AppResult<Vec<f64>> {
    let bad = |m: String| AppError::invalid("invalid_frequency", m);
    let w: Vec<f64> = match q.w.as_ref().filter(|w| !w.trim().is_empty()) {
        Some(list) => {
            check_points("w", list.split(',').count())?;
            list.split(',')
                .map(|x| {
                    x.trim()
                        .parse::<f64>()
                        .map_err(|_| bad(format!("w: {x:?} is not a number")))
                })
                .collect::<AppResult<_>>()?
        }
        None => {
            let (lo, hi, n) = (
                q.w_min.unwrap_or(0.01),
                q.w_max.unwrap_or(100.0),
                q.n.unwrap_or(200),
            );
            check_points("n", n)?;
            if !(lo > 0.0 && hi > lo && hi.is_finite()) || n < 2 {
                return Err(bad(format!(
                    "need 0 < w_min < w_max and n >= 2, got {lo}, {hi}, {n}"
                )));
            }
            let step = (hi / lo).ln() / (n - 1) as f64;
            (0..n).map(|k| lo * (step * k as f64).exp()).collect()
        }
    };
    if let Some(x) = w.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
        return Err(bad(format!(
            "frequencies must be finite and >= 0 rad/s, got {x}"
        )));
    }
    Ok(w)
}

/// `GET /api/models/{id}/bode`.
pub async fn get_bode(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    Query(q): Query<BodeQuery>,
    headers: HeaderMap,
) -> AppResult<Response> {
    let tf = load_model(&state, id).await?.tf;
    let w = omega(&q)?;
    let response = state.compute(move || tf.frequency_response(&w)).await?;
    let phase_deg = response.phase.iter().map(|p| p.to_degrees()).collect();
    let bode = Bode {
        model_id: id,
        response,
        phase_deg,
    };
    Ok(negotiate(&headers, StatusCode::OK, &bode, || {
        let mut t = Table::default();
        t.push("omega", bode.response.omega.clone());
        t.push("magnitude", bode.response.magnitude.clone());
        t.push("magnitude_db", bode.response.magnitude_db.clone());
        t.push("phase", bode.response.phase.clone());
        t.push("phase_deg", bode.phase_deg.clone());
        t
    }))
}

#[derive(Serialize)]
struct Poles {
    model_id: i64,
    poles: Vec<[f64; 2]>,
    zeros: Vec<[f64; 2]>,
    damping: Vec<PoleDamping>,
    /// Null when the model has a pole at the origin.
    dc_gain: Option<f64>,
    delay: f64,
    stable: bool,
}

/// `GET /api/models/{id}/poles`.
pub async fn get_poles(State(state): State<AppState>, Path(id): Path<i64>) -> AppResult<Response> {
    let tf = load_model(&state, id).await?.tf;
    let poles = tf.poles();
    let out = Poles {
        model_id: id,
        stable: poles.iter().all(|p| p.re < 0.0),
        poles: pairs(&poles),
        zeros: pairs(&tf.zeros()),
        damping: tf.damping(),
        dc_gain: Some(tf.dc_gain()).filter(|g| g.is_finite()),
        delay: tf.delay(),
    };
    Ok(axum::Json(out).into_response())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepQuery {
    t_end: Option<f64>,
    dt: Option<f64>,
}

#[derive(Serialize)]
struct Step {
    model_id: i64,
    #[serde(flatten)]
    response: TimeResponse,
    info: Option<StepInfo>,
}

/// A horizon that shows the response settle: seven time constants of the slowest pole past the
/// delay, within [1 s, 600 s].
fn default_horizon(tf: &TransferFunction) -> f64 {
    let slowest = tf
        .poles()
        .iter()
        .map(|p| p.re.abs())
        .filter(|s| *s > 1e-9)
        .fold(f64::INFINITY, f64::min);
    let t = if slowest.is_finite() {
        7.0 / slowest
    } else {
        10.0
    };
    (t + tf.delay()).clamp(1.0, 600.0)
}

/// `GET /api/models/{id}/step`: the unit step response and its metrics.
pub async fn get_step(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    Query(q): Query<StepQuery>,
    headers: HeaderMap,
) -> AppResult<Response> {
    let tf = load_model(&state, id).await?.tf;
    let t_end = q.t_end.unwrap_or_else(|| default_horizon(&tf));
    let dt = q.dt.unwrap_or(t_end / 1000.0);
    if !(t_end.is_finite() && t_end > 0.0 && dt.is_finite() && dt > 0.0) {
        return Err(AppError::invalid(
            "invalid_grid",
            format!("t_end and dt must be finite and > 0 s, got {t_end} and {dt}"),
        ));
    }
    if grid_points(t_end, dt) > MAX_POINTS as f64 {
        let found = format!("{} points", grid_points(t_end, dt));
        return Err(over_limit("t_end/dt", found, MAX_POINTS));
    }
    let steady = Some(tf.dc_gain()).filter(|g| g.is_finite());
    let response = state
        .compute(move || step_response(&tf, &time_grid(t_end, dt)))
        .await??;
    let info = step_info(&response.time, &response.output, steady, 0.02);
    let step = Step {
        model_id: id,
        response,
        info,
    };
    Ok(negotiate(&headers, StatusCode::OK, &step, || {
        let mut t = Table::default();
        t.push("time", step.response.time.clone());
        t.push("input", step.response.input.clone());
        t.push("output", step.response.output.clone());
        t
    }))
}
