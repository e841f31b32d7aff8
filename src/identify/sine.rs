//! Sinusoid analysis of pitch tests: finding the sinusoid segments of a reference, their
//! frequencies, and the amplitude and phase of a response by least-squares sine fitting.
//!
//! For a known ω, y(t) ≈ A sin(ωt + φ) + c is linear in (A cos φ, A sin φ, c), so the fit is a
//! small least-squares problem and needs no peak reading: it works as well at
//! 10–20 rad/s with a 0.03 s sample time as at 1 rad/s.
//!
//! A sampled sinusoid u[k] = A sin(ω t_k + φ), held between samples, drives the loop; the
//! response read at the samples is, once the transient has died out, exactly the sinusoid
//! H(e^(jω·dt))·u[k] of the zero-order-hold discretisation of the loop, its delay included
//! ([`HeldResponse`]). Comparing the sampled ratio against H(e^(jω·dt)) rather than against
//! G(jω) leaves no bias from the held signal's harmonics (at 2π/dt ± ω) folding back onto ω.

use crate::model::{StateSpace, TransferFunction};
use crate::simulate::HeldStep;
use faer::c64;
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

/// Least-squares sine of known frequency over (time, y): the 3×3 normal equations of
/// [sin ωt, cos ωt, 1], well conditioned over any window of a period or more, and cheap
/// enough for the frequency search to call a hundred times per segment.
pub fn fit_sine(time: &[f64], y: &[f64], omega: f64) -> Option<Sine> {
    let n = time.len();
    if n < 4 {
        return None;
    }
    let mut m = [[0.0; 3]; 3];
    let mut b = [0.0; 3];
    let basis = |t: f64| {
        let (s, c) = (omega * t).sin_cos();
        [s, c, 1.0]
    };
    for (t, v) in time.iter().zip(y) {
        let a = basis(*t);
        for i in 0..3 {
            b[i] += a[i] * v;
            for j in 0..3 {
                m[i][j] += a[i] * a[j];
            }
        }
    }
    let [s, c, off] = solve3(m, b)?;
    // s sin + c cos = A sin(ωt + φ) with A cos φ = s, A sin φ = c.
    let rss: f64 = time
        .iter()
        .zip(y)
        .map(|(t, v)| {
            let a = basis(*t);
            (v - (s * a[0] + c * a[1] + off)).powi(2)
        })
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

/// M x = b for a symmetric positive definite 3×3 M (Gaussian elimination with pivoting).
fn solve3(mut m: [[f64; 3]; 3], mut b: [f64; 3]) -> Option<[f64; 3]> {
    for col in 0..3 {
        let p = (col..3).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        if m[p][col].abs() <= 1e-300 {
            return None;
        }
        m.swap(p, col);
        b.swap(p, col);
        let pivot = m[col];
        for i in col + 1..3 {
            let f = m[i][col] / pivot[col];
            for (v, p) in m[i].iter_mut().zip(pivot).skip(col) {
                *v -= f * p;
            }
            b[i] -= f * b[col];
        }
    }
    let mut x = [0.0; 3];
    for i in (0..3).rev() {
        let s: f64 = (i + 1..3).map(|j| m[i][j] * x[j]).sum();
        x[i] = (b[i] - s) / m[i][i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// The frequency of a sinusoid: a first guess from its zero crossings (the least-squares
/// slope of crossing time against crossing number is half a period), refined by golden-section
/// search on the sine fit's residual within ±π/T of it, T the record's length. The residual's
/// dip around the true ω is about 2π/T wide, so a wider bracket on a record of many periods
/// (20 s at 10 rad/s is 32) would hold side lobes for the search to settle in.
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
    let m = crossings.len() as f64;
    let i_mean = 0.5 * (m - 1.0);
    let c_mean = crossings.iter().sum::<f64>() / m;
    let (num, den) = crossings
        .iter()
        .enumerate()
        .fold((0.0, 0.0), |(n, d), (i, c)| {
            let di = i as f64 - i_mean;
            (n + di * (c - c_mean), d + di * di)
        });
    let guess = std::f64::consts::PI * den / num;
    if !(guess.is_finite() && guess > 0.0) {
        return None;
    }
    let span = time[time.len() - 1] - time[0];
    let half = (std::f64::consts::PI / span).min(0.5 * guess);
    let cost = |w: f64| fit_sine(time, x, w).map_or(f64::INFINITY, |s| s.rms_residual);
    let (mut lo, mut hi) = (guess - half, guess + half);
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

/// The exact discrete-time frequency response of a continuous system with a delay, driven by
/// a held input sampled every `dt` and read at the same samples.
///
/// With the delay τ = (d + f)·dt (d whole samples, 0 ≤ f < 1), over [t_k, t_k+1) the input
/// u[k−d−1] acts for f·dt, then u[k−d] (as `simulate::simulate_ss` propagates it), so
/// x[k+1] = Ad x[k] + Γ1 u[k−d−1] + Γ2 u[k−d] with Γ2 = Γ((1−f)dt), Γ1 = Γ(dt) − Γ2, and
/// H(z) = C (zI − Ad)⁻¹ (Γ1 z^(−d−1) + Γ2 z^(−d)) + D z^(−d−[f>0]): the fractional delay
/// is exact, not a phase e^(−jωτ) laid over the held response.
#[derive(Debug, Clone)]
pub struct HeldResponse {
    n: usize,
    ad: Vec<f64>,
    g1: Vec<f64>,
    g2: Vec<f64>,
    c: Vec<f64>,
    d: f64,
    whole: f64,
    frac: bool,
    dt: f64,
}

impl HeldResponse {
    pub fn new(sys: &TransferFunction, dt: f64) -> Self {
        let ss = StateSpace::from_tf(&sys.rational());
        let n = ss.states();
        let a: Vec<f64> = (0..n * n).map(|k| ss.a[(k / n, k % n)]).collect();
        let b: Vec<f64> = (0..n).map(|i| ss.b[(i, 0)]).collect();
        let held = HeldStep::new(n, &a, &b, dt, sys.delay(), usize::MAX);
        Self {
            n,
            ad: held.phi,
            g1: held.g1,
            g2: held.g2,
            c: (0..n).map(|j| ss.c[(0, j)]).collect(),
            d: ss.d[(0, 0)],
            whole: held.whole as f64,
            frac: held.frac > 0.0,
            dt,
        }
    }

    /// H(e^(jω·dt)): the sampled response over the sampled input, at ω rad/s.
    pub fn eval(&self, omega: f64) -> c64 {
        let n = self.n;
        let z = c64::from_polar(1.0, omega * self.dt);
        let zd = c64::from_polar(1.0, -omega * self.dt * self.whole);
        let zd1 = zd / z;
        let direct = self.d * if self.frac { zd1 } else { zd };
        if n == 0 {
            return direct;
        }
        let mut m: Vec<c64> = (0..n * n)
            .map(|k| {
                let eye = if k / n == k % n {
                    z
                } else {
                    c64::new(0.0, 0.0)
                };
                eye - self.ad[k]
            })
            .collect();
        let mut x: Vec<c64> = (0..n).map(|i| zd1 * self.g1[i] + zd * self.g2[i]).collect();
        if !solve_complex(&mut m, &mut x, n) {
            return c64::new(f64::NAN, f64::NAN);
        }
        (0..n).map(|j| x[j] * self.c[j]).sum::<c64>() + direct
    }
}

/// Solves M x = b in place (Gaussian elimination with partial pivoting); false if singular.
fn solve_complex(m: &mut [c64], b: &mut [c64], n: usize) -> bool {
    for col in 0..n {
        let Some(p) =
            (col..n).max_by(|&i, &j| m[i * n + col].norm().total_cmp(&m[j * n + col].norm()))
        else {
            return false;
        };
        if m[p * n + col].norm() == 0.0 {
            return false;
        }
        if p != col {
            for j in 0..n {
                m.swap(p * n + j, col * n + j);
            }
            b.swap(p, col);
        }
        for i in col + 1..n {
            let f = m[i * n + col] / m[col * n + col];
            for j in col..n {
                let v = m[col * n + j];
                m[i * n + j] -= f * v;
            }
            let v = b[col];
            b[i] -= f * v;
        }
    }
    for i in (0..n).rev() {
        let s: c64 = (i + 1..n).map(|j| m[i * n + j] * b[j]).sum();
        b[i] = (b[i] - s) / m[i * n + i];
    }
    b.iter().all(|v| v.re.is_finite() && v.im.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::pitch::PitchModel;

    #[test]
    fn the_held_response_is_what_a_simulated_sampled_test_gives() {
        // The report's pitch loop with a 0.1 s delay (3⅓ samples of 0.03 s), at 20 rad/s:
        // simulate the held sinusoid exactly, fit the last 20 s, compare with H(e^(jω·dt)).
        // Noise-free, only the residual transient (e^(−1.66·20) after 20 s) and rounding remain.
        let (dt, w) = (0.03, 20.0);
        let g = PitchModel {
            delay: 0.1,
            ..PitchModel::REPORT
        }
        .transfer_function()
        .expect("valid");
        let t: Vec<f64> = (0..1334).map(|k| k as f64 * dt).collect();
        let u: Vec<f64> = t.iter().map(|t| 0.5 * (w * t).sin()).collect();
        let y = crate::simulate::forced_response(&g, &t, &u, None)
            .expect("sim")
            .output;
        let k0 = 667;
        let (fu, fy) = (
            fit_sine(&t[k0..], &u[k0..], w).expect("fits"),
            fit_sine(&t[k0..], &y[k0..], w).expect("fits"),
        );
        let measured = c64::from_polar(fy.amplitude / fu.amplitude, fy.phase - fu.phase);
        let h = HeldResponse::new(&g, dt).eval(w);
        assert!((measured - h).norm() < 1e-9 * h.norm(), "{measured} vs {h}");
        // The continuous response is off by the held signal's aliasing: about 3 % here.
        let gc = g.eval(c64::new(0.0, w)) * c64::from_polar(1.0, -0.5 * w * dt);
        assert!((gc.norm() / h.norm() - 1.0).abs() > 0.01);
    }

    #[test]
    fn the_held_response_tends_to_the_continuous_one_as_dt_shrinks() {
        let g = PitchModel {
            delay: 0.1,
            ..PitchModel::REPORT
        }
        .transfer_function()
        .expect("valid");
        for w in [1.0, 5.0, 20.0] {
            let h = HeldResponse::new(&g, 1e-4).eval(w);
            // The hold's half-sample lag e^(−jω·dt/2), and O((ω·dt)²) beyond it.
            let gc = g.eval(c64::new(0.0, w)) * c64::from_polar(1.0, -0.5 * w * 1e-4);
            assert!((h - gc).norm() < 1e-5 * gc.norm(), "w {w}: {h} vs {gc}");
        }
    }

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
        // Golden section for 60 steps: the bracket shrinks by 0.618^60 ≈ 3e-13.
        assert!((w - 3.0).abs() < 1e-6, "{w}");
    }

    #[test]
    fn a_long_record_of_many_periods_gives_its_frequency() {
        // 20 s at 10 rad/s and 20 rad/s, 0.03 s: 32 and 64 periods, a residual dip 0.3 rad/s
        // wide; values rounded to 6 decimals as a CSV keeps them.
        let t: Vec<f64> = (0..667).map(|k| k as f64 * 0.03).collect();
        for w0 in [1.0, 10.0, 15.0, 20.0] {
            let y: Vec<f64> = t
                .iter()
                .map(|t| (0.5 * (w0 * t).sin() * 1e6).round() / 1e6)
                .collect();
            let w = estimate_frequency(&t, &y).expect("crossings");
            assert!((w - w0).abs() < 1e-5 * w0, "{w0}: {w}");
        }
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
