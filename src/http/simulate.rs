//! Simulation on request: a stored model's response to a step, pulse, sinusoid, an input series
//! or a stored log's input (then compared with the log's output).

use super::analysis::{band_error, response_steps, ResponseBand};
use super::error::AppError;
use super::extract::{Json, Path};
use super::logs::load_flight_log;
use super::models::{load_model, load_tf};
use super::respond::{negotiate, Table};
use super::{AppResult, AppState};
use crate::api::limits::{check_band, check_points};
use crate::api::{Input, LogInput, SimulateRequest};
use crate::identify::bands;
use crate::identify::experiment::{InputSignal, Selection};
use crate::log::FlightLog;
use crate::model::TransferFunction;
use crate::simulate::{forced_response, from_rest};
use crate::store::StoredLog;
use crate::store::StoredModel;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::Response;
use serde::Serialize;

#[derive(Serialize)]
struct Simulation {
    model_id: i64,
    #[serde(skip_serializing_if = "Option::is_none")]
    log: Option<LogComparison>,
    time: Vec<f64>,
    input: Vec<f64>,
    output: Vec<f64>,
    #[serde(flatten)]
    band: Option<ResponseBand>,
}

#[derive(Serialize)]
struct LogComparison {
    log_id: i64,
    input: String,
    output: Option<String>,
    measured: Option<Vec<f64>>,
    fit_percent: Option<f64>,
}

/// `POST /api/models/{id}/simulate`.
pub async fn simulate_model(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    headers: HeaderMap,
    Json(req): Json<SimulateRequest>,
) -> AppResult<Response> {
    // The whole stored model (its fit) is read only where it is needed, on a log's input (the
    // model's own selection on that log) and for a band; otherwise its transfer function, which
    // the model cache keeps.
    let model = match matches!(req.input, Input::Log(_)) || req.ci.is_some() {
        true => Some(load_model(&state, id).await?),
        false => None,
    };
    let unread = || AppError::Internal("the stored model was not read".into());
    // A generated input is checked and made from the request alone; a log's comes from the store.
    let mut sim = match (&req.input, req.generated()?) {
        (Input::Log(spec), _) => {
            let model = model.as_ref().ok_or_else(unread)?;
            simulate_on_log(&state, id, model, spec).await?
        }
        (_, None) => return Err(AppError::Internal("no input was generated".into())),
        (_, Some((time, input))) => {
            let tf = match &model {
                Some(m) => m.tf.clone(),
                None => load_tf(&state, id).await?,
            };
            let steps = response_steps(&tf, time.len());
            let r = state
                .compute_sized(steps, move || forced_response(&tf, &time, &input, None))
                .await??;
            Simulation {
                model_id: id,
                log: None,
                time: r.time,
                input: r.input,
                output: r.output,
                band: None,
            }
        }
    };
    if let Some(level) = req.ci {
        check_band(Some(level), sim.time.len())?;
        // A generated input drives the model from the zero state; a log's drives it from rest
        // at the log's first input and output levels (the simulation's first value).
        let from_rest = sim.log.is_some();
        let base = if from_rest {
            sim.output.first().copied().unwrap_or(0.0)
        } else {
            0.0
        };
        let fit = model.ok_or_else(unread)?.fit;
        let (time, input) = (sim.time.clone(), sim.input.clone());
        let band = state
            .compute(move || {
                let u0 = if from_rest {
                    input.first().copied().unwrap_or(0.0)
                } else {
                    0.0
                };
                let du: Vec<f64> = input.iter().map(|u| u - u0).collect();
                bands::response_band(&fit, &time, &du, level)
            })
            .await?
            .map_err(band_error)?;
        sim.band = Some(ResponseBand::new(level, band, base));
    }
    Ok(negotiate(&headers, StatusCode::OK, &sim, || {
        simulation_table(&sim)
    }))
}

fn simulation_table(sim: &Simulation) -> Table {
    let mut t = Table::default();
    t.push("time", sim.time.clone());
    t.push("input", sim.input.clone());
    t.push("output", sim.output.clone());
    if let Some(b) = &sim.band {
        b.push_columns(&mut t);
    }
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
    let asked = (spec.input.as_deref(), spec.output.as_deref(), spec.window);
    let signals = log_signals(&stored, &log, asked, own.selection.as_ref())?;
    let sig = signals.clone();
    // On the model's own window, its own fitted rest level; otherwise the log's first level.
    let offset = own
        .offset
        .filter(|_| spec.window.is_none() || spec.window == own.window());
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
        band: None,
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

/// What a model's fit selected on one of its source logs (input, output, window) and the
/// output level it rested that experiment at. Empty for a log the model was not fitted on.
#[derive(Debug, Clone, Default)]
pub(super) struct OwnSelection {
    pub selection: Option<Selection>,
    /// The output level the fit rested the experiment at (its fitted offset).
    pub offset: Option<f64>,
}

impl OwnSelection {
    pub fn window(&self) -> Option<[f64; 2]> {
        self.selection.as_ref().and_then(|s| s.window)
    }
}

pub(super) fn own_selection(model: &StoredModel, log_id: i64) -> OwnSelection {
    let Some(i) = model.sources.iter().position(|s| s.log_id == Some(log_id)) else {
        return OwnSelection::default();
    };
    let name = &model.sources[i].name;
    let data = model.fit.data();
    // The experiment of this source: the one at its position, else the first of its name.
    let Some(e) = (data.get(i).filter(|d| &d.name == name).map(|_| i))
        .or_else(|| data.iter().position(|d| &d.name == name))
    else {
        return OwnSelection::default();
    };
    OwnSelection {
        selection: Some(Selection::of(&data[e])),
        offset: model.fit.rest_level(e),
    }
}

/// The signals a simulation or a comparison runs on: the request's `input`, `output` and
/// `window` where given, else the model's own selection on this log, else the log's column
/// mapping (its input, or its reference schedule when it has no input column).
pub(super) fn log_signals(
    stored: &StoredLog,
    log: &FlightLog,
    asked: (Option<&str>, Option<&str>, Option<[f64; 2]>),
    own: Option<&Selection>,
) -> AppResult<LogSignals> {
    let (input, output, window) = asked;
    let input = match input {
        Some(text) => text
            .parse::<InputSignal>()
            .map_err(|e| AppError::invalid(e.code(), format!("input: {e}")))?,
        None => match (own, stored.meta.column("input"), &stored.meta.reference) {
            (Some(own), _, _) => own.input.clone(),
            (None, Some(column), _) => InputSignal::Column(column.to_string()),
            (None, None, Some(schedule)) => InputSignal::Schedule(schedule.clone()),
            (None, None, None) => {
                return Err(AppError::invalid(
                    "missing_input",
                    format!("log {}: name the input column (`input`), or upload it with columns=input=COLUMN or a reference", stored.id),
                ))
            }
        },
    };
    let output = output
        .map(str::to_string)
        .or_else(|| own.map(|s| s.output.clone()))
        .or_else(|| stored.meta.column("output").map(str::to_string));
    let window = window.or(own.and_then(|s| s.window));
    let part = match window {
        Some([t0, t1]) => log.window(t0, t1)?,
        None => log.clone(),
    };
    check_points("window", part.len())?;
    let measured = output
        .as_deref()
        .map(|n| part.column(n).map(<[f64]>::to_vec))
        .transpose()?;
    Ok(LogSignals {
        time: part.time().to_vec(),
        input: input.sample(&part)?,
        input_name: input.to_string(),
        measured,
        output_name: output,
    })
}

/// The model's response on a log's signals: from rest at the measured first level (or at
/// `offset`, a fit's own rest level), or from zero when there is no measured output.
pub(super) fn respond_from(
    tf: &TransferFunction,
    time: &[f64],
    u: &[f64],
    y: Option<&[f64]>,
    offset: Option<f64>,
) -> AppResult<Vec<f64>> {
    Ok(match (offset, y.and_then(|y| y.first())) {
        (Some(y0), _) | (None, Some(&y0)) => from_rest(tf, time, u, y0)?,
        (None, None) => forced_response(tf, time, u, None)?.output,
    })
}

/// MATLAB's `compare` fit %, the measure the fits report, over every sample.
pub(super) fn fit_percent(y: &[f64], yhat: &[f64]) -> f64 {
    crate::identify::stats::fit_percent_measured(y, yhat)
}
