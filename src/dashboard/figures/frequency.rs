//! Bode magnitude and phase over a frequency grid that shows the model's corners, with the
//! measured points of a frequency experiment (figures 10 and 13).

use super::{dashed, solid, MODEL, THEORY};
use crate::identify::bands::BodeBand;
use crate::model::{FrequencyResponse, TransferFunction};
use crate::plot::{Axis, Marker, Plot, Series, Svg, MEASURED};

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
        .map(|z| z.norm());
    let measured: Vec<f64> = points.iter().map(|p| p.w).filter(|w| *w > 0.0).collect();
    let all: Vec<f64> = roots
        .filter(|w| *w > 1e-6 && w.is_finite())
        .chain(measured.iter().copied())
        .collect();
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

fn degrees(r: &FrequencyResponse) -> Vec<f64> {
    r.phase.iter().map(|p| p.to_degrees()).collect()
}

/// Figures 10 and 13: magnitude (dB) and phase (degrees) over ω, with measured points (○).
pub fn bode(
    id: &str,
    tf: &TransferFunction,
    omega: &[f64],
    points: &[FreqPoint],
    theory: Option<(&str, &TransferFunction)>,
    band: Option<&BodeBand>,
) -> [Svg; 2] {
    let axis = || Axis::log("frequency ω (rad/s)");
    let mut mag = Plot::new(
        &format!("{id}-magnitude"),
        "Bode magnitude",
        axis(),
        Axis::linear("magnitude |G(jω)| (dB)"),
    );
    let mut phase = Plot::new(
        &format!("{id}-phase"),
        "Bode phase",
        axis(),
        Axis::linear("phase ∠G(jω) (deg)"),
    );
    let model = tf.frequency_response(omega);
    let model_phase = degrees(&model);
    if let Some(b) = band {
        let db = |v: &[f64]| -> Vec<f64> { v.iter().map(|m| 20.0 * m.log10()).collect() };
        let deg = |v: &[f64]| -> Vec<f64> { v.iter().map(|p| p.to_degrees()).collect() };
        mag = mag.area(
            "95 % band",
            omega,
            &db(&b.magnitude.lower),
            &db(&b.magnitude.upper),
            MODEL,
        );
        phase = phase.area(
            "95 % band",
            omega,
            &deg(&b.phase.lower),
            &deg(&b.phase.upper),
            MODEL,
        );
    }
    mag = mag.with(solid("identified model", omega, &model.magnitude_db, MODEL));
    phase = phase.with(solid("identified model", omega, &model_phase, MODEL));
    if let Some((name, theory)) = theory {
        let r = theory.frequency_response(omega);
        mag = mag.with(dashed(name, omega, &r.magnitude_db, THEORY));
        phase = phase.with(dashed(name, omega, &degrees(&r), THEORY));
    }
    let (w, db): (Vec<f64>, Vec<f64>) = points.iter().map(|p| (p.w, p.magnitude_db)).unzip();
    if !w.is_empty() {
        mag = mag.with(Series::markers("measured", w, db, Marker::Circle).color(MEASURED));
    }
    let (w, deg) = measured_phase(points, omega, &model_phase);
    if !w.is_empty() {
        phase = phase.with(Series::markers("measured", w, deg, Marker::Circle).color(MEASURED));
    }
    [mag.to_svg(), phase.to_svg()]
}

/// The measured phases in degrees, each moved by whole turns to lie nearest the model's
/// unwrapped phase at its frequency (a measured −200° and +160° are the same phase).
fn measured_phase(
    points: &[FreqPoint],
    omega: &[f64],
    model_phase: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let nearest = |w: f64| {
        let distance = |x: &f64| (x / w).ln().abs();
        let k = omega
            .iter()
            .enumerate()
            .min_by(|a, b| distance(a.1).total_cmp(&distance(b.1)));
        k.and_then(|(k, _)| model_phase.get(k).copied())
            .unwrap_or(0.0)
    };
    points
        .iter()
        .filter_map(|p| {
            let measured = p.phase?.to_degrees();
            Some((
                p.w,
                measured + 360.0 * ((nearest(p.w) - measured) / 360.0).round(),
            ))
        })
        .unzip()
}
