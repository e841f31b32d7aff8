//! A model's data as plotted: for each source log, the span the fit used, the input and the
//! measured output there, and the model's response to that input (the report's figure 8).

use crate::identify::experiment::DataRef;
use crate::identify::stats::fit_percent_measured;
use crate::log::{FlightLog, ReferenceSchedule};
use crate::model::TransferFunction;
use crate::simulate::forced_response;
use crate::store::StoredModel;

/// One log's measured response with the model's over it.
#[derive(Debug, Clone)]
pub struct Trace {
    pub log_name: String,
    pub input_name: String,
    pub output_name: String,
    pub time: Vec<f64>,
    pub input: Vec<f64>,
    pub measured: Vec<f64>,
    pub simulated: Vec<f64>,
    pub theory: Option<Vec<f64>>,
    /// The windows the fit used, shaded on the plot.
    pub windows: Vec<[f64; 2]>,
    /// True when `simulated` and `fit_percent` are the fit's own (stored with the model);
    /// false when simulated here from rest on the log's input.
    pub from_fit: bool,
    pub fit_percent: f64,
}

/// The data a fit names (log, columns, window), from its stored result.
pub fn data_refs(model: &StoredModel) -> Vec<DataRef> {
    model
        .result
        .get("data")
        .and_then(|d| serde_json::from_value(d.clone()).ok())
        .unwrap_or_default()
}

/// The traces of a model on the logs given (its source logs that still exist); a log whose
/// trace cannot be made gives the reason instead.
pub fn traces(
    model: &StoredModel,
    logs: &[FlightLog],
    theory: Option<&TransferFunction>,
) -> Vec<Result<Trace, String>> {
    let refs = data_refs(model);
    logs.iter()
        .filter_map(|log| {
            let own: Vec<(usize, &DataRef)> = refs
                .iter()
                .enumerate()
                .filter(|(_, r)| r.name == log.name())
                .collect();
            (!own.is_empty()).then(|| {
                trace(model, log, &own, theory).map_err(|e| format!("{}: {e}", log.name()))
            })
        })
        .collect()
}

/// The span a trace plots: from the first window's start (or, for a sine experiment, which is
/// one run from rest whose windows skip each segment's transient, from the log's start) to the
/// last window's end.
fn span(model: &StoredModel, log: &FlightLog, windows: &[[f64; 2]]) -> [f64; 2] {
    let end = windows
        .iter()
        .map(|w| w[1])
        .fold(f64::NEG_INFINITY, f64::max);
    let start = match log.time().first() {
        Some(&t0) if model.kind == "pitch-sine" => t0,
        _ => windows.iter().map(|w| w[0]).fold(f64::INFINITY, f64::min),
    };
    [start, end]
}

fn trace(
    model: &StoredModel,
    log: &FlightLog,
    refs: &[(usize, &DataRef)],
    theory: Option<&TransferFunction>,
) -> Result<Trace, String> {
    let first = refs[0].1;
    let windows: Vec<[f64; 2]> = refs.iter().map(|(_, r)| r.window).collect();
    let [start, end] = span(model, log, &windows);
    let part = log.window(start, end).map_err(|e| e.to_string())?;
    let time = part.time().to_vec();
    let input = input_signal(&part, &first.input)?;
    let measured = part
        .column(&first.output)
        .map_err(|e| e.to_string())?
        .to_vec();
    // The fit's own simulation when it kept one for exactly these samples.
    let stored = match refs {
        [(index, _)] => stored_simulation(model, *index).filter(|s| s.len() == time.len()),
        _ => None,
    };
    let from_fit = stored.is_some() && model.fit_percent.is_some();
    let simulated = match stored {
        Some(s) if from_fit => s,
        _ => from_rest(&model.tf, &time, &input, &measured)?,
    };
    let fit_percent = match model.fit_percent {
        Some(f) if from_fit => f,
        _ => fit_percent_measured(&measured, &simulated),
    };
    let theory = theory.and_then(|tf| from_rest(tf, &time, &input, &measured).ok());
    let (log_name, input_name, output_name) = (
        log.name().to_string(),
        first.input.clone(),
        first.output.clone(),
    );
    Ok(Trace {
        log_name,
        input_name,
        output_name,
        time,
        input,
        measured,
        simulated,
        theory,
        windows,
        from_fit,
        fit_percent,
    })
}

/// The fit's simulated output of window `index`, when the result kept it.
fn stored_simulation(model: &StoredModel, index: usize) -> Option<Vec<f64>> {
    serde_json::from_value(model.result.get("simulation")?.get(index)?.clone()).ok()
}

/// A logged column, or a reference schedule (`schedule 0@0,1@5`) sampled on the log's times.
pub fn input_signal(log: &FlightLog, name: &str) -> Result<Vec<f64>, String> {
    match name.strip_prefix("schedule ") {
        Some(text) => Ok(ReferenceSchedule::parse(text)
            .map_err(|e| e.to_string())?
            .sample(log.time())),
        None => log
            .column(name)
            .map(<[f64]>::to_vec)
            .map_err(|e| e.to_string()),
    }
}

/// ŷ = y₀ + G·(u − u₀): the system at rest at the first sample's levels, as the fits model an
/// experiment and as `POST /api/compare` simulates.
pub fn from_rest(
    tf: &TransferFunction,
    time: &[f64],
    u: &[f64],
    y: &[f64],
) -> Result<Vec<f64>, String> {
    let (Some(&u0), Some(&y0)) = (u.first(), y.first()) else {
        return Err("no samples in the window".into());
    };
    let du: Vec<f64> = u.iter().map(|v| v - u0).collect();
    let response = forced_response(tf, time, &du, None).map_err(|e| e.to_string())?;
    Ok(response.output.into_iter().map(|v| v + y0).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_response_from_rest_starts_at_the_measured_level() {
        let tf = TransferFunction::new(vec![1.0], vec![1.0, 1.0]).expect("valid");
        let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.05).collect();
        let u: Vec<f64> = t
            .iter()
            .map(|&x| if x >= 1.0 { 2.0 } else { 1.0 })
            .collect();
        let y = vec![0.5; t.len()];
        let yhat = from_rest(&tf, &t, &u, &y).expect("simulates");
        assert_eq!(yhat[0], 0.5);
        assert!(
            (yhat[199] - 1.5).abs() < 1e-3,
            "settles one unit up: {}",
            yhat[199]
        );
        assert!(from_rest(&tf, &[], &[], &[]).is_err());
    }
}
