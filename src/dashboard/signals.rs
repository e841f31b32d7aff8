//! A model's data as plotted: for each source log, the span the fit used, the input and the
//! measured output there, and the model's response to that input (the report's figure 8).

use crate::identify::experiment::{DataRef, Selection, Signals};
use crate::identify::stats::fit_percent_measured;
use crate::identify::FitKind;
use crate::log::FlightLog;
use crate::model::TransferFunction;
use crate::simulate::from_rest;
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

/// The traces of a model on the logs given (its source logs that still exist); a log whose
/// trace cannot be made gives the reason instead.
pub fn traces(
    model: &StoredModel,
    logs: &[FlightLog],
    theory: Option<&TransferFunction>,
) -> Vec<Result<Trace, String>> {
    let refs = model.fit.data();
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
        Some(&t0) if model.kind() == FitKind::PitchSine => t0,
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
    let selection = Selection {
        window: Some(span(model, log, &windows)),
        ..Selection::of(first)
    };
    let Signals {
        time,
        input,
        output: measured,
    } = selection.signals(log).map_err(|e| e.to_string())?;
    let y0 = *measured.first().ok_or("no samples in the window")?;
    // The fit's own simulation when it kept one for exactly these samples.
    let fit_percent = model.fit.fit_percent();
    let stored = match refs {
        [(index, _)] => model
            .fit
            .simulation(*index)
            .filter(|s| s.len() == time.len()),
        _ => None,
    };
    let (simulated, fit_percent, from_fit) = match (stored, fit_percent) {
        (Some(s), Some(f)) => (s.to_vec(), f, true),
        _ => {
            let s = from_rest(&model.tf, &time, &input, y0).map_err(|e| e.to_string())?;
            let f = fit_percent_measured(&measured, &s);
            (s, f, false)
        }
    };
    let theory = theory.and_then(|tf| from_rest(tf, &time, &input, y0).ok());
    Ok(Trace {
        log_name: log.name().to_string(),
        input_name: first.input.to_string(),
        output_name: first.output.clone(),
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
