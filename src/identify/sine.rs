//! Sinusoid analysis of pitch tests: finding the sinusoid segments of a reference, their
//! frequencies, and the amplitude and phase of a response by least-squares sine fitting.
//!
//! For a known ω, y(t) ≈ A sin(ωt + φ) + c is linear in (A cos φ, A sin φ, c), so the fit is a
//! small least-squares problem (faer QR) and needs no peak reading: it works as well at
//! 10–20 rad/s with a 0.03 s sample time as at 1 rad/s.

use faer::linalg::solvers::SolveLstsq;
use faer::Mat;
use serde::{Deserialize, Serialize};

/// A fitted A·sin(ωt + φ) + c.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sine {
    pub omega: f64,
    pub amplitude: f64,
    pub phase: f64,
    pub offset: f64,
    pub rms_residual: f64,
}

/// Least-squares sine of known frequency over (time, y).
pub fn fit_sine(time: &[f64], y: &[f64], omega: f64) -> Option<Sine> {
    let n = time.len();
    if n < 4 {
        return None;
    }
    let a = Mat::from_fn(n, 3, |i, j| match j {
        0 => (omega * time[i]).sin(),
        1 => (omega * time[i]).cos(),
        _ => 1.0,
    });
    let b = Mat::from_fn(n, 1, |i, _| y[i]);
    let x = a.qr().solve_lstsq(&b);
    let (s, c, off) = (x[(0, 0)], x[(1, 0)], x[(2, 0)]);
    // s sin + c cos = A sin(ωt + φ) with A cos φ = s, A sin φ = c.
    let rss: f64 = (0..n)
        .map(|i| (y[i] - (s * a[(i, 0)] + c * a[(i, 1)] + off)).powi(2))
        .sum();
    let sine = Sine {
        omega,
        amplitude: s.hypot(c),
        phase: c.atan2(s),
        offset: off,
        rms_residual: (rss / n as f64).sqrt(),
    };
    sine.amplitude.is_finite().then_some(sine)
}

/// The frequency of a sinusoid: a first guess from the mean spacing of its zero crossings,
/// refined by golden-section search on the sine fit's residual within ±15 %.
pub fn estimate_frequency(time: &[f64], x: &[f64]) -> Option<f64> {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let crossings: Vec<f64> = (1..x.len())
        .filter(|&k| (x[k - 1] - mean) * (x[k] - mean) < 0.0)
        .map(|k| {
            let (a, b) = (x[k - 1] - mean, x[k] - mean);
            time[k - 1] + (time[k] - time[k - 1]) * a / (a - b)
        })
        .collect();
    if crossings.len() < 3 {
        return None;
    }
    let span = crossings[crossings.len() - 1] - crossings[0];
    let guess = std::f64::consts::PI * (crossings.len() - 1) as f64 / span;
    let cost = |w: f64| fit_sine(time, x, w).map_or(f64::INFINITY, |s| s.rms_residual);
    let (mut lo, mut hi) = (0.85 * guess, 1.15 * guess);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..60 {
        let (a, b) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if cost(a) < cost(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Index ranges [start, end) where the reference moves: runs of changing samples separated by
/// at least `min_gap` seconds of a constant reference.
pub fn moving_segments(time: &[f64], reference: &[f64], min_gap: f64) -> Vec<(usize, usize)> {
    let moving: Vec<bool> = (0..reference.len())
        .map(|k| k > 0 && reference[k] != reference[k - 1])
        .collect();
    let mut segs = Vec::new();
    let mut start: Option<usize> = None;
    let mut last_move = 0;
    for k in 0..reference.len() {
        if moving[k] {
            if start.is_none() {
                start = Some(k - 1);
            }
            last_move = k;
        } else if let Some(s) = start {
            if time[k] - time[last_move] >= min_gap {
                segs.push((s, last_move + 1));
                start = None;
            }
        }
    }
    if let Some(s) = start {
        segs.push((s, last_move + 1));
    }
    segs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fast_sine_sampled_coarsely_is_fitted_exactly() {
        // 20 rad/s at 0.03 s: fewer than 11 samples a period, peaks never sampled.
        let t: Vec<f64> = (0..400).map(|k| k as f64 * 0.03).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|t| 0.028 * (20.0 * t - 1.1).sin() + 0.01)
            .collect();
        let s = fit_sine(&t, &y, 20.0).expect("fits");
        // Noise-free: only QR rounding remains (1e-12 of the amplitude).
        assert!(
            (s.amplitude - 0.028).abs() < 1e-12
                && (s.phase + 1.1).abs() < 1e-9
                && (s.offset - 0.01).abs() < 1e-12
        );
    }

    #[test]
    fn the_frequency_is_recovered_from_the_signal() {
        let t: Vec<f64> = (0..1000).map(|k| k as f64 * 0.03).collect();
        let y: Vec<f64> = t.iter().map(|t| 0.5 * (3.0 * t + 0.3).sin()).collect();
        let w = estimate_frequency(&t, &y).expect("crossings");
        // Golden section over ±15 % for 60 steps: bracket 0.9·0.618^60 ≈ 1e-12 relative.
        assert!((w - 3.0).abs() < 1e-6, "{w}");
    }

    #[test]
    fn segments_are_split_by_quiet_gaps() {
        let t: Vec<f64> = (0..300).map(|k| k as f64 * 0.1).collect();
        let r: Vec<f64> = t
            .iter()
            .map(|&t| {
                if (2.0..8.0).contains(&t) || (15.0..20.0).contains(&t) {
                    (t * 2.0).sin()
                } else {
                    0.0
                }
            })
            .collect();
        let segs = moving_segments(&t, &r, 1.0);
        assert_eq!(segs.len(), 2, "{segs:?}");
        assert!((t[segs[0].0] - 2.0).abs() < 0.25 && (t[segs[1].0] - 15.0).abs() < 0.25);
    }
}
