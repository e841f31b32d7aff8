//! What a stored model's transfer function says by itself: Bode data, poles and zeros, and its
//! step response with the step metrics.

use super::error::AppError;
use super::extract::{Path, Query};
use super::models::{load_model, load_tf};
use super::respond::{negotiate, Table};
use super::{AppResult, AppState};
use crate::api::limits::{check_band, check_grid, check_points, grid_points};
use crate::identify::bands::{self, Band, BandError};
use crate::model::tf::{pairs, PoleDamping};
use crate::model::FrequencyResponse;
use crate::simulate::{
    settling_horizon, step_info, step_response, time_grid, StepInfo, TimeResponse,
};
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
    /// A confidence level (%): the bands of the magnitude and phase beside them.
    ci: Option<f64>,
}

#[derive(Serialize)]
struct Bode {
    model_id: i64,
    #[serde(flatten)]
    response: FrequencyResponse,
    phase_deg: Vec<f64>,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    band: Option<BodeBandView>,
}

/// A Bode band as the API names it.
#[derive(Serialize)]
struct BodeBandView {
    magnitude_lower: Vec<f64>,
    magnitude_upper: Vec<f64>,
    phase_lower: Vec<f64>,
    phase_upper: Vec<f64>,
    ci: BandInfo,
}

/// What a band is: its level, how it was drawn, and the parameter values left out.
#[derive(Serialize)]
pub(super) struct BandInfo {
    level: f64,
    method: &'static str,
    failed_draws: usize,
}

pub(super) fn band_error(e: BandError) -> AppError {
    match e {
        BandError::Level(_) => AppError::invalid("invalid_ci", format!("ci: {e}")),
        BandError::NoCovariance(_) => AppError::invalid("no_band", e.to_string()),
    }
}

pub(super) fn band_info(level: f64, b: &Band) -> BandInfo {
    BandInfo {
        level,
        method: b.method,
        failed_draws: b.failed_draws,
    }
}

/// A time response's band as the step and simulate answers carry it beside the response:
/// `lower`, `upper` and how it was drawn (`ci`).
#[derive(Serialize)]
pub(super) struct ResponseBand {
    lower: Vec<f64>,
    upper: Vec<f64>,
    ci: BandInfo,
}

impl ResponseBand {
    /// The band at `level`, shifted by `offset` (the level the response starts from).
    pub(super) fn new(level: f64, band: Band, offset: f64) -> Self {
        let shift = |v: Vec<f64>| v.into_iter().map(|x| x + offset).collect();
        Self {
            ci: band_info(level, &band),
            lower: shift(band.lower),
            upper: shift(band.upper),
        }
    }

    /// Its columns in a CSV answer.
    pub(super) fn push_columns(&self, t: &mut Table) {
        t.push("lower", self.lower.clone());
        t.push("upper", self.upper.clone());
    }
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

/// Model `id`'s transfer function, and its fit result when a band at a confidence level is
/// asked for (the band needs the parameters' covariance; the curve alone does not).
async fn tf_and_fit(
    state: &AppState,
    id: i64,
    ci: Option<f64>,
) -> AppResult<(crate::model::TransferFunction, Option<crate::identify::Fit>)> {
    if ci.is_some() {
        let model = load_model(state, id).await?;
        Ok((model.tf, Some(model.fit)))
    } else {
        Ok((load_tf(state, id).await?, None))
    }
}

/// The steps of work of `tf`'s time response over `points` samples, for
/// [`AppState::compute_sized`]: one state update (a square of the order) per sample.
pub(super) fn response_steps(tf: &crate::model::TransferFunction, points: usize) -> usize {
    let states = tf.den().len();
    points.saturating_mul(states * states)
}

/// `GET /api/models/{id}/bode`.
pub async fn get_bode(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    Query(q): Query<BodeQuery>,
    headers: HeaderMap,
) -> AppResult<Response> {
    let w = omega(&q)?;
    check_band(q.ci, w.len())?;
    let (tf, fit) = tf_and_fit(&state, id, q.ci).await?;
    let ci = q.ci;
    let steps = match ci {
        None => w.len() * (tf.num().len() + tf.den().len()),
        Some(_) => usize::MAX,
    };
    let (response, band) = state
        .compute_sized(steps, move || {
            let band = ci
                .zip(fit)
                .map(|(level, fit)| bands::bode_band(&fit, &w, level))
                .transpose();
            (tf.frequency_response(&w), band)
        })
        .await?;
    let band = band.map_err(band_error)?.map(|b| BodeBandView {
        ci: band_info(q.ci.unwrap_or_default(), &b.magnitude),
        magnitude_lower: b.magnitude.lower,
        magnitude_upper: b.magnitude.upper,
        phase_lower: b.phase.lower,
        phase_upper: b.phase.upper,
    });
    let phase_deg = response.phase.iter().map(|p| p.to_degrees()).collect();
    let bode = Bode {
        model_id: id,
        response,
        phase_deg,
        band,
    };
    Ok(negotiate(&headers, StatusCode::OK, &bode, || {
        let mut t = Table::default();
        t.push("omega", bode.response.omega.clone());
        t.push("magnitude", bode.response.magnitude.clone());
        t.push("magnitude_db", bode.response.magnitude_db.clone());
        t.push("phase", bode.response.phase.clone());
        t.push("phase_deg", bode.phase_deg.clone());
        if let Some(b) = &bode.band {
            t.push("magnitude_lower", b.magnitude_lower.clone());
            t.push("magnitude_upper", b.magnitude_upper.clone());
            t.push("phase_lower", b.phase_lower.clone());
            t.push("phase_upper", b.phase_upper.clone());
        }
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
    let tf = load_tf(&state, id).await?;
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
    /// A confidence level (%): the band of the step response beside it.
    ci: Option<f64>,
}

#[derive(Serialize)]
struct Step {
    model_id: i64,
    #[serde(flatten)]
    response: TimeResponse,
    info: Option<StepInfo>,
    #[serde(flatten)]
    band: Option<ResponseBand>,
}

/// `GET /api/models/{id}/step`: the unit step response and its metrics.
pub async fn get_step(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    Query(q): Query<StepQuery>,
    headers: HeaderMap,
) -> AppResult<Response> {
    let (tf, fit) = tf_and_fit(&state, id, q.ci).await?;
    let t_end = q.t_end.unwrap_or_else(|| settling_horizon(&tf));
    let dt = q.dt.unwrap_or(t_end / 1000.0);
    check_grid(t_end, dt)?;
    check_band(q.ci, grid_points(t_end, dt) as usize)?;
    let steady = Some(tf.dc_gain()).filter(|g| g.is_finite());
    let level = q.ci;
    let steps = match level {
        None => response_steps(&tf, grid_points(t_end, dt) as usize),
        Some(_) => usize::MAX,
    };
    let (response, band) = state
        .compute_sized(steps, move || {
            let time = time_grid(t_end, dt);
            let band = level
                .zip(fit)
                .map(|(l, fit)| bands::response_band(&fit, &time, &vec![1.0; time.len()], l))
                .transpose();
            (step_response(&tf, &time), band)
        })
        .await?;
    let response = response?;
    let band = band.map_err(band_error)?;
    let info = step_info(&response.time, &response.output, steady, 0.02);
    let step = Step {
        model_id: id,
        response,
        info,
        band: band.map(|b| ResponseBand::new(level.unwrap_or_default(), b, 0.0)),
    };
    Ok(negotiate(&headers, StatusCode::OK, &step, || {
        let mut t = Table::default();
        t.push("time", step.response.time.clone());
        t.push("input", step.response.input.clone());
        t.push("output", step.response.output.clone());
        if let Some(b) = &step.band {
            b.push_columns(&mut t);
        }
        t
    }))
}
