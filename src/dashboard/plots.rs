//! The figures of a model's page: which of the lab's figures the model has, drawn, each with a
//! caption that says what it shows and where a number comes from.

use super::figures::{self, FreqPoint};
use super::html::{sig, Html};
use super::signals;
use super::summary::Theory;
use crate::identify::bands;
use crate::log::FlightLog;
use crate::model::TransferFunction;
use crate::plot::Svg;
use crate::store::StoredModel;

pub fn section(m: &StoredModel, logs: &[FlightLog], theory: Option<&Theory>) -> Html {
    let mut h = Html::new();
    h.raw("<section id=\"figures\"><h2>Figures</h2><div class=\"figures\">");
    let named = theory.map(|t| (t.name.as_str(), &t.tf));
    time_figures(&mut h, m, logs, theory);
    bode_figure(&mut h, m, named);
    let rational = m.fit.rational_part();
    let delay = m.fit.delay();
    let caption = if delay > 0.0 {
        format!("Report figure 9. Poles (×) and zeros (○) of the rational part; the delay e^(−sT), T = {} s, is not drawn.", sig(delay))
    } else {
        "Report figure 9. Poles (×) and zeros (○).".to_string()
    };
    let regions = bands::pole_regions(&m.fit, 95.0).unwrap_or_default();
    let caption = if regions.is_empty() {
        caption
    } else {
        format!("{caption} Dashed: each pole's 95 % confidence ellipse, from the parameters' covariance (400 draws, each pole's position, the ellipse of their spread).")
    };
    figure(
        &mut h,
        &[figures::pole_zero("pole-zero", &rational, named, &regions)],
        &caption,
    );
    root_locus_figure(&mut h, m);
    h.raw("</div></section>");
    h.append(residual_section(m, logs));
    h
}

/// The residual tests (MATLAB's `resid`) of the model on each of its own logs: what
/// `quadid validate` and `POST /api/models/{id}/validate` report, drawn.
fn residual_section(m: &StoredModel, logs: &[FlightLog]) -> Html {
    let mut h = Html::new();
    if !m.fit.kind().is_fitted() || logs.is_empty() {
        return h;
    }
    h.raw(
        "<section id=\"residuals\"><h2>Residual tests on its own logs</h2><div class=\"figures\">",
    );
    for (k, log) in logs.iter().enumerate() {
        match validate_on_own(m, log) {
            Ok(v) => {
                let [auto, cross] = figures::correlations(&format!("residuals-{k}"), &v);
                let auto_caption = format!(
                    "{}: the autocorrelation of the residuals ({}), judged by the Ljung-Box test at 1 %; dashed, the lag-by-lag 99 % band. {}",
                    v.log, v.residuals, v.verdict
                );
                figure(&mut h, &[auto], &auto_caption);
                let cross_caption = format!(
                    "{}: the cross-correlation of the input (prewhitened) with the residuals, judged by Haugh's test at 1 %; dashed, the lag-by-lag 99 % band.",
                    v.log
                );
                figure(&mut h, &[cross], &cross_caption);
            }
            Err(e) => note(&mut h, &format!("{}: no residual tests: {e}", log.name())),
        }
    }
    h.raw("</div></section>");
    h
}

/// The validation of a model on one of its source logs, with the fit's own gain and window.
fn validate_on_own(
    m: &StoredModel,
    log: &FlightLog,
) -> Result<crate::identify::Validation, crate::identify::IdentifyError> {
    use crate::identify::{Fit, ValidateOptions};
    let e = m.fit.data().iter().position(|d| d.name == log.name());
    let mut opts = ValidateOptions::default();
    match &m.fit {
        // A height fit's segment is found again as the fit found it, at its own kp.
        Fit::Height(f) => {
            opts.kp = e.and_then(|e| f.kp.get(e)).or(f.kp.first()).copied();
            opts.window = f.settings.window;
        }
        _ => opts.window = e.map(|e| m.fit.data()[e].window),
    }
    crate::identify::validate(&m.fit, log, &opts)
}

/// What the shaded bands are, for the captions of the figures that have them.
const BAND_CAPTION: &str = " Shaded: the 95 % band, the envelope of the responses of parameter values over the surface of the parameters' 95 % confidence region (their intervals with their correlations, the delay included), so the whole true response lies in it whenever the true parameters lie in the region.";

fn figure(h: &mut Html, svgs: &[Svg], caption: &str) {
    figure_in(h, "<figure class=\"fig\">", svgs, caption);
}

/// A figure with its own opening tag (`fig wide` spans the grid's row).
fn figure_in(h: &mut Html, open: &'static str, svgs: &[Svg], caption: &str) {
    h.raw(open);
    svgs.iter().for_each(|s| {
        h.svg(s);
    });
    h.raw("<figcaption>")
        .text(caption)
        .raw("</figcaption></figure>");
}

fn note(h: &mut Html, text: &str) {
    h.raw("<p class=\"note\">").text(text).raw("</p>");
}

/// Figure 8 for each source log, or the step response when the model has no data.
fn time_figures(h: &mut Html, m: &StoredModel, logs: &[FlightLog], theory: Option<&Theory>) {
    let traces = signals::traces(m, logs, theory.map(|t| &t.tf));
    for (k, trace) in traces.iter().enumerate() {
        match trace {
            Ok(t) => {
                let how = if t.from_fit {
                    "The simulation and fit % are the fit's own (samples the log repeats are left out of the fit %)."
                } else {
                    "Simulated here from rest on the log's input; the fit % is over the plotted samples."
                };
                let caption = format!(
                    "Report figure 8: the measured {} of {} and the model's response to {}. {how}",
                    t.output_name, t.log_name, t.input_name
                );
                let svg = figures::time_response(
                    &format!("time-response-{k}"),
                    t,
                    theory.map(|t| t.name.as_str()),
                );
                figure_in(h, "<figure class=\"fig wide\">", &[svg], &caption);
            }
            Err(e) => note(h, &format!("No measured response to show: {e}")),
        }
    }
    if !traces.is_empty() {
        if let Some(svg) = figures::step_band("step-band", &m.tf, &m.fit) {
            figure(
                h,
                &[svg],
                &format!("The model's unit step response.{BAND_CAPTION}"),
            );
        }
    }
    if traces.is_empty() {
        let named = theory.map(|t| (t.name.as_str(), &t.tf));
        if let Some(svg) = figures::step("step", &m.tf, named) {
            let why = if m.sources.is_empty() {
                "The model has no source log"
            } else {
                "The model's source logs are gone or hold no time response"
            };
            figure(
                h,
                &[svg],
                &format!("{why}, so this is its unit step response."),
            );
        }
    }
}

/// The measured frequency points a pitch fit kept: ω, |G| in dB, phase in radians.
fn measured_points(m: &StoredModel) -> Vec<FreqPoint> {
    m.fit
        .frequency_points()
        .iter()
        .map(|p| FreqPoint {
            w: p.w,
            magnitude_db: p.magnitude_db,
            phase: p.phase,
        })
        .collect()
}

fn bode_figure(h: &mut Html, m: &StoredModel, theory: Option<(&str, &TransferFunction)>) {
    let points = measured_points(m);
    let omega = figures::frequency_grid(&m.fit.rational_part(), &points, m.fit.delay());
    let band = bands::bode_band(&m.fit, &omega, 95.0).ok();
    let svgs = figures::bode("bode", &m.tf, &omega, &points, theory, band.as_ref());
    let mut caption = String::from(if points.is_empty() {
        "Bode plot of the model."
    } else {
        "Report figures 10 and 13: the model's Bode plot over the measured frequency points (○)."
    });
    if band.is_some() {
        caption.push_str(BAND_CAPTION);
    }
    if m.fit.delay_in_loop() {
        caption.push_str(
            " The delay inside the height loop is a [3/3] Padé approximant in the stored system.",
        );
    }
    figure(h, &svgs, &caption);
}

/// Figure 3 for height models: the locus over kp for the model's m and kd, and its poles.
fn root_locus_figure(h: &mut Html, m: &StoredModel) {
    let Some(lp) = m.fit.height_loop() else {
        return;
    };
    let identified = m.fit.poles();
    match figures::root_locus("root-locus", lp, &identified) {
        Some(svg) => figure(h, &[svg], "Report figure 3: the closed-loop poles of s² + (kd/m)s + kp/m as kp grows, for the model's m and kd, with the poles it identified (◆); the branches meet at −kd/(2m)."),
        None => note(h, "No root locus: the model's mass and kd are not both positive."),
    }
}
