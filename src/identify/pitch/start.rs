//! First estimates of the pitch model by bounded linear least squares (module docs of `pitch`).

use super::*;

/// The magnitude-only linear start of the module docs: [k, a, ωn, ζ, T = 0].
pub(super) fn magnitude_start(points: &[FreqPoint]) -> Vec<f64> {
    let a = Mat::from_fn(points.len(), 4, |i, j| {
        let (w2, m2) = (points[i].w.powi(2), points[i].ratio().powi(2));
        [-m2 * w2, -m2, w2, 1.0][j]
    });
    let b: Vec<f64> = points
        .iter()
        .map(|p| p.ratio().powi(2) * p.w.powi(4))
        .collect();
    let inf = f64::INFINITY;
    let x = qp::bounded_least_squares(&a, &b, &[-inf, 1e-9, 1e-9, 0.0], &[inf; 4], &[])
        .unwrap_or_else(|_| vec![0.0, 1.0, 1.0, 1.0]);
    let wn = x[1].max(1e-9).powf(0.25);
    let zeta = ((x[0] + 2.0 * wn * wn) / (4.0 * wn * wn))
        .max(1e-4)
        .sqrt()
        .min(5.0);
    let k = x[2].max(1e-12).sqrt();
    vec![k, (x[3] / (k * k)).sqrt(), wn, zeta, 0.0]
}

/// Levy's linear start on H·e^(jωT), the best over a grid of delays: [k, a, ωn, ζ, T].
pub(super) fn levy_start(points: &[FreqPoint], weights: &[f64], delay: DelayOption) -> Vec<f64> {
    let grid: Vec<f64> = match delay {
        DelayOption::Estimate => (0..=40).map(|i| i as f64 * 0.005).collect(),
        DelayOption::None => vec![0.0],
        DelayOption::Fixed(t) => vec![t],
    };
    let problem = FreqProblem {
        points,
        weights: weights.to_vec(),
        complex: true,
        delay: DelayOption::Estimate,
    };
    let mut best = (f64::INFINITY, vec![1.0, 1.0, 1.0, 0.5, 0.0]);
    for t in grid {
        let Some(th) = levy_at_delay(points, weights, t) else {
            continue;
        };
        let mut r = vec![0.0; problem.len()];
        if problem.eval(&th, &mut r) {
            let sse: f64 = r.iter().map(|v| v * v).sum();
            if sse < best.0 {
                best = (sse, th);
            }
        }
    }
    best.1
}

/// Levy's linear fit with the delay `t` taken out of the phase: θ = [k, a, ωn, ζ, t], or none
/// when the bounded least squares has no solution.
fn levy_at_delay(points: &[FreqPoint], weights: &[f64], t: f64) -> Option<Vec<f64>> {
    let h: Vec<c64> = points
        .iter()
        .map(|p| c64::from_polar(p.ratio(), p.phase.unwrap_or(0.0) + p.w * t))
        .collect();
    // k·jω + k·a − H·jω·d1 − H·d0 = −H ω²   (unknowns k, ka, d1, d0), real and imaginary
    // parts as two rows.
    let part = |v: c64, r: usize| if r % 2 == 1 { v.im } else { v.re };
    let rows = 2 * points.len();
    let a = Mat::from_fn(rows, 4, |r, j| {
        let (w, hi) = (points[r / 2].w, h[r / 2]);
        let column = [
            c64::new(0.0, w),
            c64::new(1.0, 0.0),
            -hi * c64::new(0.0, w),
            -hi,
        ];
        part(weights[r / 2] * column[j], r)
    });
    let b: Vec<f64> = (0..rows)
        .map(|r| part(-h[r / 2] * points[r / 2].w.powi(2) * weights[r / 2], r))
        .collect();
    let inf = f64::INFINITY;
    let x = qp::bounded_least_squares(&a, &b, &[-inf, -inf, 1e-9, 1e-9], &[inf; 4], &[]).ok()?;
    let wn = x[3].sqrt();
    Some(vec![
        x[0],
        if x[0] != 0.0 { x[1] / x[0] } else { 0.0 },
        wn,
        (x[2] / (2.0 * wn)).clamp(1e-4, 10.0),
        t,
    ])
}
