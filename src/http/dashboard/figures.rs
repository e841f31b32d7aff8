//! The lab's figures for one model, drawn as SVG: the measured response with the simulation
//! over it (figure 8), Bode magnitude and phase with measured points (figures 10 and 13), the
//! pole-zero map (figure 9), the root locus over kp (figure 3) and a step response.

use super::signals::Trace;
use crate::model::height::kp_root_locus;
use crate::model::TransferFunction;
use crate::plot::{Axis, Marker, Plot, Series, Style, Svg, MEASURED, PALETTE};
use crate::simulate::{step_response, time_grid};

const MODEL: &str = PALETTE[0];
const THEORY: &str = PALETTE[1];
const INPUT: &str = PALETTE[6];

/// The unit of a signal the lab logs, by its usual column names.
pub fn unit_of(column: &str) -> Option<&'static str> {
    match column.to_ascii_lowercase().as_str() {
        "h" | "h_ref" | "href" | "height" | "z" => Some("m"),
        "theta" | "theta_ref" | "pitch" | "pitch_ref" | "phi" | "phi_ref" => Some("rad"),
        "vz" | "vz_ref" => Some("m/s"),
        _ => None,
    }
}

fn labelled(column: &str) -> String {
    match unit_of(column) {
        Some(unit) => format!("{column} ({unit})"),
        None => column.to_string(),
    }
}

/// Figure 8: the input, the measured output, the model's simulation and the theory's.
pub fn time_response(id: &str, trace: &Trace, theory_name: Option<&str>) -> Svg {
    let how = if trace.from_fit { "fit" } else { "fit here" };
    let title = format!(
        "{}: measured and simulated ({how} {:.2} %)",
        trace.log_name, trace.fit_percent
    );
    let mut plot = Plot::new(
        id,
        &title,
        Axis::linear("time (s)"),
        Axis::linear(&labelled(&trace.output_name)),
    )
    .size(1100.0, 400.0);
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
    let t = trace.time.clone();
    plot = plot
        .with(
            Series::line(
                &format!("input {}", trace.input_name),
                t.clone(),
                trace.input.clone(),
            )
            .color(INPUT)
            .style(Style::Dashed),
        )
        .with(
            Series::line(
                &format!("measured {}", trace.output_name),
                t.clone(),
                trace.measured.clone(),
            )
            .color(MEASURED),
        )
        .with(Series::line("identified model", t.clone(), trace.simulated.clone()).color(MODEL));
    if let (Some(y), Some(name)) = (&trace.theory, theory_name) {
        plot = plot.with(
            Series::line(name, t, y.clone())
                .color(THEORY)
                .style(Style::Dashed),
        );
    }
    plot.to_svg()
}

/// A measured frequency point: ω (rad/s), |G| in dB, and the phase in radians when known.
#[derive(Debug, Clone, Copy)]
pub struct FreqPoint {
    pub w: f64,
    pub magnitude_db: f64,
    pub phase: Option<f64>,
}

/// Frequencies that show a system's corners: a decade below its slowest pole, zero or
/// measured point to a decade above its fastest, but with a delay `delay` (s) not much past
/// 2π/delay, where its phase alone is a full turn and would swamp the phase plot.
pub fn frequency_grid(rational: &TransferFunction, points: &[FreqPoint], delay: f64) -> Vec<f64> {
    let roots = rational
        .poles()
        .into_iter()
        .chain(rational.zeros())
        .map(|z| z.norm())
        .filter(|w| *w > 1e-6 && w.is_finite());
    let measured: Vec<f64> = points.iter().map(|p| p.w).filter(|w| *w > 0.0).collect();
    let all: Vec<f64> = roots.chain(measured.iter().copied()).collect();
    let lo = all.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, mut hi) = if lo <= hi {
        ((lo / 10.0).max(1e-4), (hi * 10.0).min(1e5))
    } else {
        (0.01, 100.0)
    };
    if delay > 0.0 {
        let last_point = measured.iter().copied().fold(0.0, f64::max) * 2.0;
        hi = hi
            .min((2.0 * std::f64::consts::PI / delay).max(last_point))
            .max(lo * 100.0);
    }
    let (a, b) = (lo.log10(), hi.log10());
    (0..=300)
        .map(|k| 10f64.powf(a + (b - a) * k as f64 / 300.0))
        .collect()
}

/// Figures 10 and 13: magnitude (dB) and phase (degrees) over ω, with measured points.
pub fn bode(
    id: &str,
    tf: &TransferFunction,
    omega: &[f64],
    points: &[FreqPoint],
    theory: Option<(&str, &TransferFunction)>,
) -> [Svg; 2] {
    let w_axis = || Axis::log("frequency ω (rad/s)");
    let mut magnitude = Plot::new(
        &format!("{id}-magnitude"),
        "Bode magnitude",
        w_axis(),
        Axis::linear("magnitude |G(jω)| (dB)"),
    );
    let mut phase = Plot::new(
        &format!("{id}-phase"),
        "Bode phase",
        w_axis(),
        Axis::linear("phase ∠G(jω) (deg)"),
    );
    let model = tf.frequency_response(omega);
    let model_phase: Vec<f64> = model.phase.iter().map(|p| p.to_degrees()).collect();
    magnitude = magnitude.with(
        Series::line(
            "identified model",
            omega.to_vec(),
            model.magnitude_db.clone(),
        )
        .color(MODEL),
    );
    phase = phase
        .with(Series::line("identified model", omega.to_vec(), model_phase.clone()).color(MODEL));
    if let Some((name, theory)) = theory {
        let r = theory.frequency_response(omega);
        magnitude = magnitude.with(
            Series::line(name, omega.to_vec(), r.magnitude_db)
                .color(THEORY)
                .style(Style::Dashed),
        );
        phase = phase.with(
            Series::line(
                name,
                omega.to_vec(),
                r.phase.iter().map(|p| p.to_degrees()).collect(),
            )
            .color(THEORY)
            .style(Style::Dashed),
        );
    }
    if !points.is_empty() {
        let (w, db): (Vec<f64>, Vec<f64>) = points.iter().map(|p| (p.w, p.magnitude_db)).unzip();
        magnitude =
            magnitude.with(Series::markers("measured", w, db, Marker::Circle).color(MEASURED));
        let near = |p: &FreqPoint| -> Option<(f64, f64)> {
            Some((
                p.w,
                nearest_turn(p.phase?.to_degrees(), model_at(omega, &model_phase, p.w)),
            ))
        };
        let (w, deg): (Vec<f64>, Vec<f64>) = points.iter().filter_map(near).unzip();
        if !w.is_empty() {
            phase = phase.with(Series::markers("measured", w, deg, Marker::Circle).color(MEASURED));
        }
    }
    [magnitude.to_svg(), phase.to_svg()]
}

/// The model's phase at the grid frequency nearest `w`.
fn model_at(omega: &[f64], phase: &[f64], w: f64) -> f64 {
    let k = omega
        .iter()
        .enumerate()
        .min_by(|a, b| (a.1 / w).ln().abs().total_cmp(&(b.1 / w).ln().abs()))
        .map_or(0, |(k, _)| k);
    phase.get(k).copied().unwrap_or(0.0)
}

/// A measured phase moved by whole turns to lie nearest the model's unwrapped phase.
fn nearest_turn(measured: f64, reference: f64) -> f64 {
    measured + 360.0 * ((reference - measured) / 360.0).round()
}

/// Figure 9: poles (×) and zeros (○) of the identified model's rational part and the theory's.
pub fn pole_zero(
    id: &str,
    rational: &TransferFunction,
    theory: Option<(&str, &TransferFunction)>,
) -> Svg {
    let split =
        |z: Vec<faer::c64>| -> (Vec<f64>, Vec<f64>) { z.iter().map(|z| (z.re, z.im)).unzip() };
    let mut all: Vec<faer::c64> = rational
        .poles()
        .into_iter()
        .chain(rational.zeros())
        .collect();
    let mut plot = Plot::new(
        id,
        "Pole-zero map",
        Axis::linear("real part σ (1/s)"),
        Axis::linear("imaginary part ω (rad/s)"),
    )
    .origin_lines();
    let add = |plot: Plot, name: &str, tf: &TransferFunction, color: &'static str| {
        let (pr, pi) = split(tf.poles());
        let (zr, zi) = split(tf.zeros());
        let (pole, zero) = if color == MODEL {
            (Marker::Cross, Marker::Circle)
        } else {
            (Marker::Square, Marker::Diamond)
        };
        let plot = plot.with(Series::markers(&format!("{name} poles"), pr, pi, pole).color(color));
        if zr.is_empty() {
            plot
        } else {
            plot.with(Series::markers(&format!("{name} zeros"), zr, zi, zero).color(color))
        }
    };
    plot = add(plot, "identified", rational, MODEL);
    // The theory's marks are hollow squares and diamonds, so marks that coincide stay visible.
    if let Some((name, tf)) = theory {
        all.extend(tf.poles().into_iter().chain(tf.zeros()));
        plot = add(plot, name, tf, THEORY);
    }
    let (x, y) = complex_limits(all.iter().map(|z| [z.re, z.im]));
    plot.x = plot.x.limits(x[0], x[1]);
    plot.y = plot.y.limits(y[0], y[1]);
    plot.to_svg()
}

/// Limits that keep the origin in view, pad the points, and keep the imaginary axis symmetric
/// and not flatter than a quarter of the real span (so a near-real pair does not look wide).
fn complex_limits(points: impl Iterator<Item = [f64; 2]>) -> ([f64; 2], [f64; 2]) {
    let (mut lo, mut hi, mut im) = (0.0f64, 0.0f64, 0.0f64);
    for [re, i] in points.filter(|p| p[0].is_finite() && p[1].is_finite()) {
        (lo, hi, im) = (lo.min(re), hi.max(re), im.max(i.abs()));
    }
    let span = (hi - lo).max(im).max(1e-3);
    let pad = 0.12 * span;
    let half = (im * 1.2).max(0.25 * span).max(pad);
    ([lo - pad, hi + pad], [-half, half])
}

/// Figure 3: the closed-loop poles of s² + (kd/m)s + kp/m as kp grows from 0, with the poles
/// the model identified marked on (or off) it.
pub fn root_locus(
    id: &str,
    (mass, kd, kp): (f64, f64, f64),
    identified: &[[f64; 2]],
) -> Option<Svg> {
    let meet = kd * kd / (4.0 * mass);
    let kp_max = (4.0 * kp).max(3.0 * meet);
    let gains: Vec<f64> = (0..=400).map(|k| kp_max * k as f64 / 400.0).collect();
    let locus = kp_root_locus(mass, kd, &gains).ok()?;
    let title = format!(
        "Root locus over kp (m = {} kg, kd = {} N·s/m)",
        super::html::sig(mass),
        super::html::sig(kd)
    );
    let mut plot = Plot::new(
        id,
        &title,
        Axis::linear("real part σ (1/s)"),
        Axis::linear("imaginary part ω (rad/s)"),
    )
    .origin_lines();
    for (i, branch) in locus.branches.iter().enumerate() {
        let (re, im): (Vec<f64>, Vec<f64>) = branch.iter().map(|p| (p[0], p[1])).unzip();
        let name = format!("locus, kp from 0 to {}", super::html::sig(kp_max));
        let series = Series::line(&name, re, im).color(PALETTE[2]);
        plot = plot.with(if i == 0 { series } else { series.unlisted() });
    }
    plot = plot.with(
        Series::markers(
            "open-loop poles (kp = 0)",
            vec![0.0, -kd / mass],
            vec![0.0, 0.0],
            Marker::Cross,
        )
        .color(PALETTE[2]),
    );
    let (re, im): (Vec<f64>, Vec<f64>) = identified.iter().map(|p| (p[0], p[1])).unzip();
    plot = plot.with(
        Series::markers(
            &format!("identified poles (kp = {})", super::html::sig(kp)),
            re,
            im,
            Marker::Diamond,
        )
        .color(THEORY),
    );
    let ends = locus.branches.iter().filter_map(|b| b.last().copied());
    let (x, y) = complex_limits(
        ends.chain(identified.iter().copied())
            .chain([[-kd / mass, 0.0]]),
    );
    plot.x = plot.x.limits(x[0], x[1]);
    plot.y = plot.y.limits(y[0], y[1]);
    Some(plot.to_svg())
}

/// Seven time constants of the slowest pole past the delay, within [1 s, 600 s].
fn horizon(tf: &TransferFunction) -> f64 {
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

/// The unit step response of the model (and the theory), for models without measured data.
pub fn step(
    id: &str,
    tf: &TransferFunction,
    theory: Option<(&str, &TransferFunction)>,
) -> Option<Svg> {
    let t = time_grid(horizon(tf), horizon(tf) / 600.0);
    let y = step_response(tf, &t).ok()?.output;
    let mut plot = Plot::new(
        id,
        "Unit step response",
        Axis::linear("time (s)"),
        Axis::linear("output (per unit of input)"),
    );
    plot = plot.with(
        Series::line("input step", t.clone(), vec![1.0; t.len()])
            .color(INPUT)
            .style(Style::Dashed),
    );
    plot = plot.with(Series::line("model", t.clone(), y).color(MODEL));
    if let Some(y) = theory.and_then(|(name, tf)| Some((name, step_response(tf, &t).ok()?.output)))
    {
        plot = plot.with(Series::line(y.0, t, y.1).color(THEORY).style(Style::Dashed));
    }
    Some(plot.to_svg())
}
