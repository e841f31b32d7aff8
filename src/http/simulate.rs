//! Simulation on request: a stored model's response to a step, pulse, sinusoid, an input series
//! or a stored log's input (then compared with the log's output).

use super::error::AppError;
use super::extract::{Json, Path};
use super::limits::{check_points, grid_points, over_limit, MAX_POINTS};
use super::logs::load_flight_log;
use super::models::load_model;
use super::respond::{negotiate, Table};
use super::{AppResult, AppState};
use crate::log::FlightLog;
use crate::model::TransferFunction;
use crate::simulate::{forced_response, pulse_input, sine_input, time_grid};
use crate::store::StoredLog;
use crate::store::StoredModel;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::Response;
use serde::{Deserialize, Serialize};

fn one() -> f64 {
    1.0
}

/// The input signal of a simulation.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
enum Input {
    Step {
        #[serde(default = "one")]
        amplitude: f64,
        #[serde(default)]
        start: f64,
    },
    Pulse {
        #[serde(default = "one")]
        amplitude: f64,
        #[serde(default)]
        start: f64,
        width: f64,
    },
    Sine {
        #[serde(default = "one")]
        amplitude: f64,
        omega: f64,
        #[serde(default)]
        phase: f64,
    },
    Series {
        time: Vec<f64>,
        values: Vec<f64>,
    },
    Log(LogInput),
}

/// A stored log's signals; the columns default to the log's mapping (`input`, `output`) and
/// the input to its reference schedule.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct LogInput {
    log_id: i64,
    input: Option<String>,
    output: Option<String>,
    window: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulateRequest {
    input: Input,
    /// End of the time grid in seconds (generated inputs only; default 10).
    t_end: Option<f64>,
    /// Step of the time grid in seconds (generated inputs only; default t_end / 1000).
    dt: Option<f64>,
}

#[derive(Serialize)]
struct Simulation {
    model_id: i64,
    #[serde(skip_serializing_if = "Option::is_none")]
    log: Option<LogComparison>,
    time: Vec<f64>,
    input: Vec<f64>,
    output: Vec<f64>,
}

#[derive(Serialize)]
struct LogComparison {
    log_id: i64,
    input: String,
    output: Option<String>,
    measured: Option<Vec<f64>>,
    fit_percent: Option<f64>,
}

/// A time grid from 0 to `t_end` by `dt`, checked and bounded.
fn grid(t_end: Option<f64>, dt: Option<f64>) -> AppResult<Vec<f64>> {
    let t_end = t_end.unwrap_or(10.0);
    let dt = dt.unwrap_or(t_end / 1000.0);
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
    Ok(time_grid(t_end, dt))
}

/// Time and input of a generated signal.
fn generated(
    input: &Input,
    t_end: Option<f64>,
    dt: Option<f64>,
) -> AppResult<(Vec<f64>, Vec<f64>)> {
    if let Input::Series { time, values } = input {
        check_points("input.time", time.len())?;
        check_points("input.values", values.len())?;
        return Ok((time.clone(), values.clone()));
    }
    let t = grid(t_end, dt)?;
    let u = match *input {
        Input::Step { amplitude, start } => t
            .iter()
            .map(|&x| if x >= start { amplitude } else { 0.0 })
            .collect(),
        Input::Pulse {
            amplitude,
            start,
            width,
        } => pulse_input(&t, start, width, amplitude),
        Input::Sine {
            amplitude,
            omega,
            phase,
        } => sine_input(&t, amplitude, omega, phase),
        Input::Series { .. } | Input::Log(_) => unreachable!("handled above and by the caller"),
    };
    Ok((t, u))
}

/// `POST /api/models/{id}/simulate`.
pub async fn simulate_model(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    headers: HeaderMap,
    Json(req): Json<SimulateRequest>,
) -> AppResult<Response> {
    let model = load_model(&state, id).await?;
    let sim = match &req.input {
        Input::Log(spec) => simulate_on_log(&state, id, &model, spec).await?,
        other => {
            let (time, input) = generated(other, req.t_end, req.dt)?;
            let tf = model.tf;
            let r = state
                .compute(move || forced_response(&tf, &time, &input, None))
                .await??;
            Simulation {
                model_id: id,
                log: None,
                time: r.time,
                input: r.input,
                output: r.output,
            }
        }
    };
    Ok(negotiate(&headers, StatusCode::OK, &sim, || {
        simulation_table(&sim)
    }))
}

fn simulation_table(sim: &Simulation) -> Table {
    let mut t = Table::default();
    t.push("time", sim.time.clone());
    t.push("input", sim.input.clone());
    t.push("output", sim.output.clone());
    if let Some(measured) = sim.log.as_ref().and_then(|l| l.measured.clone()) {
        t.push("measured", measured);
    }
    t
}

async fn simulate_on_log(
    state: &AppState,
    id: i64,
    model: &StoredModel,
    spec: &LogInput,
) -> AppResult<Simulation> {
    let tf = model.tf.clone();
    let (stored, log) = load_flight_log(state, spec.log_id).await?;
    // What the request leaves out comes from the model's own fit on this log, when it has one.
    let own = own_selection(model, spec.log_id);
    let signals = log_signals(
        &stored,
        &log,
        spec.input.as_deref().or(own.input.as_deref()),
        spec.output.as_deref().or(own.output.as_deref()),
        spec.window.or(own.window),
        own.schedule.as_deref().filter(|_| spec.input.is_none()),
    )?;
    let sig = signals.clone();
    // On the model's own window, its own fitted rest level; otherwise the log's first level.
    let offset = own
        .offset
        .filter(|_| spec.window.is_none() || spec.window == own.window);
    let output = state
        .compute(move || respond_from(&tf, &sig.time, &sig.input, sig.measured.as_deref(), offset))
        .await??;
    let fit = signals.measured.as_ref().map(|y| fit_percent(y, &output));
    let log = LogComparison {
        log_id: spec.log_id,
        input: signals.input_name,
        output: signals.output_name,
        measured: signals.measured,
        fit_percent: fit,
    };
    Ok(Simulation {
        model_id: id,
        log: Some(log),
        time: signals.time,
        input: signals.input,
        output,
    })
}

/// The input (and output, when known) of a log over a window.
#[derive(Debug, Clone)]
pub(super) struct LogSignals {
    pub time: Vec<f64>,
    pub input: Vec<f64>,
    pub input_name: String,
    pub measured: Option<Vec<f64>>,
    pub output_name: Option<String>,
}

/// What a model's fit selected on one of its source logs: the input column (or the schedule it
/// used as reference), the output, the window. Empty for a log the model was not fitted on.
#[derive(Debug, Clone, Default)]
pub(super) struct OwnSelection {
    pub input: Option<String>,
    pub schedule: Option<String>,
    pub output: Option<String>,
    pub window: Option<[f64; 2]>,
    /// The output level the fit rested the experiment at (its fitted offset).
    pub offset: Option<f64>,
}

pub(super) fn own_selection(model: &StoredModel, log_id: i64) -> OwnSelection {
    #[derive(Deserialize)]
    struct Result {
        #[serde(default)]
        data: Vec<crate::identify::experiment::DataRef>,
        #[serde(default)]
        params: Vec<crate::identify::Param>,
    }
    #[derive(Deserialize)]
    struct Settings {
        #[serde(default)]
        reference: Option<String>,
    }
    let Some(i) = model.sources.iter().position(|s| s.log_id == Some(log_id)) else {
        return OwnSelection::default();
    };
    let Ok(result) = serde_json::from_value::<Result>(model.result.clone()) else {
        return OwnSelection::default();
    };
    let name = &model.sources[i].name;
    let data = &result.data;
    let Some(e) = (data.get(i).filter(|d| &d.name == name).map(|_| i))
        .or_else(|| data.iter().position(|d| &d.name == name))
    else {
        return OwnSelection::default();
    };
    let d = &data[e];
    let offset = result
        .params
        .iter()
        .find(|p| p.name == format!("h0[{e}]") || p.name == format!("y0[{e}]"))
        .map(|p| p.value);
    let schedule = serde_json::from_value::<Settings>(model.settings.clone())
        .ok()
        .and_then(|s| s.reference)
        .filter(|_| d.input.starts_with("schedule "));
    OwnSelection {
        input: (!d.input.starts_with("schedule ")).then(|| d.input.clone()),
        schedule,
        output: Some(d.output.clone()),
        window: Some(d.window),
        offset,
    }
}

pub(super) fn log_signals(
    stored: &StoredLog,
    log: &FlightLog,
    input: Option<&str>,
    output: Option<&str>,
    window: Option<[f64; 2]>,
    schedule: Option<&str>,
) -> AppResult<LogSignals> {
    let log = match window {
        Some([t0, t1]) => log.window(t0, t1)?,
        None => log.clone(),
    };
    check_points("window", log.len())?;
    let mapped = |role: &str| stored.meta.mapping.get(role).cloned();
    let input_name = input.map(str::to_string).or_else(|| mapped("input"));
    let reference = schedule
        .map(str::to_string)
        .or_else(|| stored.meta.reference.clone());
    let (input, input_name) = match (input_name, &reference) {
        (Some(name), _) => (log.column(&name)?.to_vec(), name),
        (None, Some(schedule)) => {
            let s = crate::log::ReferenceSchedule::parse(schedule).map_err(|e| AppError::Internal(e.to_string()))?;
            (s.sample(log.time()), format!("schedule {schedule}"))
        }
        (None, None) => {
            return Err(AppError::invalid(
                "missing_input",
                format!("log {}: name the input column (`input`), or upload it with columns=input=COLUMN or a reference", stored.id),
            ))
        }
    };
    let output_name = output.map(str::to_string).or_else(|| mapped("output"));
    let measured = output_name
        .as_deref()
        .map(|n| log.column(n).map(<[f64]>::to_vec))
        .transpose()?;
    Ok(LogSignals {
        time: log.time().to_vec(),
        input,
        input_name,
        measured,
        output_name,
    })
}

/// ŷ = y₀ + G·(u − u₀): the system at rest at the first sample's levels, as the fits model an
/// experiment. Without a measured output, the plain response from zero.
/// With `offset` (a fit's own rest level), resting there rather than at the first sample.
pub(super) fn respond_from(
    tf: &TransferFunction,
    time: &[f64],
    u: &[f64],
    y: Option<&[f64]>,
    offset: Option<f64>,
) -> AppResult<Vec<f64>> {
    let Some(y) = y else {
        return Ok(forced_response(tf, time, u, None)?.output);
    };
    let (u0, y0) = (u[0], offset.unwrap_or(y[0]));
    let du: Vec<f64> = u.iter().map(|v| v - u0).collect();
    Ok(forced_response(tf, time, &du, None)?
        .output
        .into_iter()
        .map(|v| v + y0)
        .collect())
}

/// MATLAB's `compare` fit %, the measure the fits report, over every sample.
pub(super) fn fit_percent(y: &[f64], yhat: &[f64]) -> f64 {
    crate::identify::stats::fit_percent_measured(y, yhat)
}
