//! Time-domain figures: a log's measured response with the model's and the theory's over it
//! (figure 8), and the unit step response of a model without data.

use super::{dashed, labelled, solid, INPUT, MODEL, THEORY};
use crate::dashboard::signals::Trace;
use crate::identify::bands::response_band;
use crate::identify::Fit;
use crate::model::TransferFunction;
use crate::plot::{Axis, Plot, Svg, MEASURED};
use crate::simulate::{settling_horizon, step_response, time_grid};

/// Figure 8: the input, the measured output, the model's simulation and the theory's.
pub fn time_response(id: &str, trace: &Trace, theory_name: Option<&str>) -> Svg {
    let how = if trace.from_fit { "fit" } else { "fit here" };
    let title = format!(
        "{}: measured and simulated ({how} {:.2} %)",
        trace.log_name, trace.fit_percent
    );
    let y_axis = Axis::linear(&labelled(&trace.output_name));
    let mut plot = Plot::new(id, &title, Axis::linear("time (s)"), y_axis).size(1100.0, 400.0);
    // Shade the windows when the plot shows more than the one window the fit used.
    let starts_early = match (trace.time.first(), trace.windows.first()) {
        (Some(t), Some(w)) => *t < w[0] - 1e-9,
        _ => false,
    };
    if trace.windows.len() > 1 || starts_early {
        plot = trace
            .windows
            .iter()
            .fold(plot, |p, w| p.band(*w, "fit window"));
    }
    let t = &trace.time;
    plot = plot
        .with(dashed(
            &format!("input {}", trace.input_name),
            t,
            &trace.input,
            INPUT,
        ))
        .with(solid(
            &format!("measured {}", trace.output_name),
            t,
            &trace.measured,
            MEASURED,
        ));
    // The theory goes under the identified model, which is the figure's subject.
    if let (Some(y), Some(name)) = (&trace.theory, theory_name) {
        plot = plot.with(dashed(name, t, y, THEORY));
    }
    plot.with(solid("identified model", t, &trace.simulated, MODEL))
        .to_svg()
}

/// The unit step response of a fitted model with its 95 % band (see [`crate::identify::bands`]).
pub fn step_band(id: &str, tf: &TransferFunction, fit: &Fit) -> Option<Svg> {
    let t = time_grid(settling_horizon(tf), settling_horizon(tf) / 400.0);
    let y = step_response(tf, &t).ok()?.output;
    let band = response_band(fit, &t, &vec![1.0; t.len()], 95.0).ok()?;
    let y_axis = Axis::linear("output (per unit of input)");
    let plot = Plot::new(
        id,
        "Unit step response with its 95 % band",
        Axis::linear("time (s)"),
        y_axis,
    )
    .area("95 % band", &t, &band.lower, &band.upper, MODEL)
    .with(dashed("input step", &t, &vec![1.0; t.len()], INPUT))
    .with(solid("model", &t, &y, MODEL));
    Some(plot.to_svg())
}

/// The unit step response of the model (and the theory), for models without measured data.
pub fn step(
    id: &str,
    tf: &TransferFunction,
    theory: Option<(&str, &TransferFunction)>,
) -> Option<Svg> {
    let t = time_grid(settling_horizon(tf), settling_horizon(tf) / 600.0);
    let y = step_response(tf, &t).ok()?.output;
    let y_axis = Axis::linear("output (per unit of input)");
    let mut plot = Plot::new(id, "Unit step response", Axis::linear("time (s)"), y_axis)
        .with(dashed("input step", &t, &vec![1.0; t.len()], INPUT))
        .with(solid("model", &t, &y, MODEL));
    if let Some((name, theory)) = theory {
        if let Ok(r) = step_response(theory, &t) {
            plot = plot.with(dashed(name, &t, &r.output, THEORY));
        }
    }
    Some(plot.to_svg())
}
