//! Time responses of linear systems to sampled inputs (exact zero-order hold, exact delays),
//! and from rest at a record's first levels.
//!
//! Conventions follow python-control: a response is computed on `timepts` for an input
//! `inputs` sampled at those times and held constant between them, from an initial state `x0`
//! (zero unless given). The input is zero before the first time point, so a delay τ shifts the
//! response right by τ with zeros in front, as MATLAB's `lsim` does with an input delay.

pub mod expm;
pub mod metrics;

pub use metrics::{settling_horizon, step_info, StepInfo};

#[cfg(test)]
use crate::model::pade;
use crate::model::{ModelError, StateSpace, TransferFunction};
use faer::Mat;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// What keeps a simulation from running.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("time and input have different lengths ({time} and {input})")]
    LengthMismatch { time: usize, input: usize },
    #[error("time must be finite and strictly increasing (sample {index}: {value})")]
    BadTime { index: usize, value: f64 },
    #[error("the input is not finite at sample {index}: {value}")]
    BadInput { index: usize, value: f64 },
    #[error("the initial state has {found} entries, the system {expected} states")]
    BadInitialState { expected: usize, found: usize },
    #[error("at least 1 time point is needed")]
    Empty,
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// The output of a SISO simulation on its time grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimeResponse {
    pub time: Vec<f64>,
    pub input: Vec<f64>,
    pub output: Vec<f64>,
}

/// The response of `sys` (its delay included) to `inputs` held between `timepts`, from the
/// state `x0` of its controllable canonical realisation (zeros if `None`).
pub fn forced_response(
    sys: &TransferFunction,
    timepts: &[f64],
    inputs: &[f64],
    x0: Option<&[f64]>,
) -> Result<TimeResponse, SimError> {
    check_signal(timepts, inputs)?;
    let ss = StateSpace::from_tf(sys);
    let output = simulate_ss(&ss, timepts, inputs, sys.delay(), x0)?;
    Ok(TimeResponse {
        time: timepts.to_vec(),
        input: inputs.to_vec(),
        output,
    })
}

/// Unit step applied at `timepts[0]`.
pub fn step_response(sys: &TransferFunction, timepts: &[f64]) -> Result<TimeResponse, SimError> {
    forced_response(sys, timepts, &vec![1.0; timepts.len()], None)
}

/// The impulse response sampled at `timepts` (relative to `timepts[0]`): the free response
/// from x0 = B of the realisation, plus the delay. A biproper system's Dirac part is not a
/// sampled value and is left out, as MATLAB's `impulse` does.
pub fn impulse_response(sys: &TransferFunction, timepts: &[f64]) -> Result<TimeResponse, SimError> {
    let zeros = vec![0.0; timepts.len()];
    check_signal(timepts, &zeros)?;
    let ss = StateSpace::from_tf(&sys.rational());
    let n = ss.states();
    let x0: Vec<f64> = (0..n).map(|i| ss.b[(i, 0)]).collect();
    let t0 = timepts[0];
    let shifted: Vec<f64> = timepts.iter().map(|t| t - t0 - sys.delay()).collect();
    let mut output = vec![0.0; timepts.len()];
    let start = shifted.iter().position(|&t| t >= 0.0);
    if let Some(k0) = start {
        // The free response of the delay-free system, on the shifted grid from its own zero.
        let mut grid = vec![0.0];
        grid.extend(shifted[k0..].iter().copied().filter(|&t| t > 0.0));
        let free = simulate_ss(&ss, &grid, &vec![0.0; grid.len()], 0.0, Some(&x0))?;
        let offset = grid.len() - (timepts.len() - k0);
        output[k0..].copy_from_slice(&free[offset..]);
    }
    Ok(TimeResponse {
        time: timepts.to_vec(),
        input: zeros,
        output,
    })
}

/// A rectangular pulse of height `amplitude` from `start` for `width` seconds.
pub fn pulse_input(timepts: &[f64], start: f64, width: f64, amplitude: f64) -> Vec<f64> {
    timepts
        .iter()
        .map(|&t| {
            if t >= start && t < start + width {
                amplitude
            } else {
                0.0
            }
        })
        .collect()
}

/// A sinusoid `amplitude·sin(omega·t + phase)`.
pub fn sine_input(timepts: &[f64], amplitude: f64, omega: f64, phase: f64) -> Vec<f64> {
    timepts
        .iter()
        .map(|&t| amplitude * (omega * t + phase).sin())
        .collect()
}

/// `n` + 1 evenly spaced time points from 0 to `t_end`. A step with a short decimal form
/// (0.01, 0.065: at most 9 decimals) gives each point as the double nearest its decimal value,
/// k·m / 10ᵖ, so it prints as a user would write it (0.35, not k·dt's 0.35000000000000003).
pub fn time_grid(t_end: f64, dt: f64) -> Vec<f64> {
    let n = (t_end / dt).round() as usize;
    match decimal(dt) {
        Some((m, scale)) => (0..=n).map(|k| (k as f64 * m) / scale).collect(),
        None => (0..=n).map(|k| k as f64 * dt).collect(),
    }
}

/// `dt` as m / 10ᵖ with m a whole number below 2⁵³ / 10⁷ (so k·m is exact for every k of a
/// grid of up to ten million points) and p ≤ 9, when it has such a form.
fn decimal(dt: f64) -> Option<(f64, f64)> {
    let mut scale = 1.0;
    for _ in 0..=9 {
        let m = (dt * scale).round();
        if m > 0.0 && m < 9.0e8 && (m / scale - dt).abs() <= 1e-12 * dt {
            return Some((m, scale));
        }
        scale *= 10.0;
    }
    None
}

fn check_signal(timepts: &[f64], inputs: &[f64]) -> Result<(), SimError> {
    if timepts.is_empty() {
        return Err(SimError::Empty);
    }
    if timepts.len() != inputs.len() {
        return Err(SimError::LengthMismatch {
            time: timepts.len(),
            input: inputs.len(),
        });
    }
    for (k, &t) in timepts.iter().enumerate() {
        if !t.is_finite() || (k > 0 && t <= timepts[k - 1]) {
            return Err(SimError::BadTime { index: k, value: t });
        }
    }
    if let Some(k) = inputs.iter().position(|u| !u.is_finite()) {
        return Err(SimError::BadInput {
            index: k,
            value: inputs[k],
        });
    }
    Ok(())
}

/// Exact ZOH simulation of a single-input system with an input delay, on any increasing grid.
///
/// Over each interval the delayed input switches where `t_j + delay` falls inside it; the
/// interval is split there and each piece is propagated with its own exact discretisation.
/// Discretisations are cached by step length, so a uniform grid costs one or two `expm`s
/// whatever its length, and a fractional-sample delay is as exact as a whole-sample one. A grid
/// whose points are all within 10⁻⁴ of a step of a uniform one (a printed log's rounding) is
/// simulated on that uniform grid.
pub fn simulate_ss(
    ss: &StateSpace,
    timepts: &[f64],
    inputs: &[f64],
    delay: f64,
    x0: Option<&[f64]>,
) -> Result<Vec<f64>, SimError> {
    let n = ss.states();
    let mut x = match x0 {
        Some(v) if v.len() != n => {
            return Err(SimError::BadInitialState {
                expected: n,
                found: v.len(),
            })
        }
        Some(v) => v.to_vec(),
        None => vec![0.0; n],
    };
    let c: Vec<f64> = (0..n).map(|j| ss.c[(0, j)]).collect();
    let d = ss.d[(0, 0)];
    if let Some(dt) = uniform_step(timepts) {
        return Ok(simulate_uniform(ss, &c, d, dt, inputs, delay, x));
    }
    let u_at = |t: f64| held_value(timepts, inputs, t - delay);
    let mut cache = DiscreteCache::new(&ss.a, &ss.b);
    let mut y = Vec::with_capacity(timepts.len());
    y.push(dot(&c, &x) + d * u_at(timepts[0]));
    for k in 1..timepts.len() {
        let (t0, t1) = (timepts[k - 1], timepts[k]);
        let mut t = t0;
        for tb in switch_points(timepts, delay, t0, t1).chain(std::iter::once(t1)) {
            let h = tb - t;
            if h > 0.0 {
                // The delayed input is constant on (t, tb); sample it at the middle.
                cache.step(&mut x, h, u_at(0.5 * (t + tb)));
            }
            t = tb;
        }
        y.push(dot(&c, &x) + d * u_at(t1));
    }
    Ok(y)
}

/// The step dt of a grid whose every point lies within 10⁻⁴·dt of t₀ + k·dt, else None.
/// That takes in the rounding of a printed log (six decimals of a 28.9 ms step are off by up to
/// 1.7·10⁻⁵ of it), whose timing error is far below anything a fit resolves, and leaves real
/// jitter to the general simulation.
pub(crate) fn uniform_step(timepts: &[f64]) -> Option<f64> {
    if timepts.len() < 2 {
        return None;
    }
    let (t0, n) = (timepts[0], timepts.len());
    let dt = (timepts[n - 1] - t0) / (n - 1) as f64;
    let ok = dt > 0.0
        && timepts
            .iter()
            .enumerate()
            .all(|(k, t)| (t - (t0 + k as f64 * dt)).abs() <= 1e-4 * dt);
    ok.then_some(dt)
}

/// The uniform-grid case of [`simulate_ss`]: one [`HeldStep`], then a loop without
/// allocation or search.
fn simulate_uniform(
    ss: &StateSpace,
    c: &[f64],
    d: f64,
    dt: f64,
    u: &[f64],
    delay: f64,
    x: Vec<f64>,
) -> Vec<f64> {
    let n = x.len();
    let a_rows: Vec<f64> = (0..n * n).map(|k| ss.a[(k / n, k % n)]).collect();
    let b_rows: Vec<f64> = (0..n).map(|i| ss.b[(i, 0)]).collect();
    let held = HeldStep::new(n, &a_rows, &b_rows, dt, delay, u.len());
    let v = held.delayed(u.iter().copied());
    let steps = Steps {
        a: &held.phi,
        g1: &held.g1,
        g2: &held.g2,
        c,
        d,
        frac: held.frac,
    };
    match n {
        1 => steps.run::<1>(&v, u.len(), &x),
        2 => steps.run::<2>(&v, u.len(), &x),
        3 => steps.run::<3>(&v, u.len(), &x),
        4 => steps.run::<4>(&v, u.len(), &x),
        _ => steps.run_dyn(&v, u.len(), x),
    }
}

/// The exact ZOH discretisation of ẋ = A·x + b·u(t − τ) on a uniform grid of step dt, with the
/// delay τ = (whole + frac)·dt split into whole samples and a fraction: over [t_k, t_k+1) the
/// input v[k] = u[k − whole − 1] acts for frac·dt, then v[k + 1], so
/// x[k+1] = Φ·x[k] + γ₁·v[k] + γ₂·v[k+1], with γ₂ = Γ((1 − frac)·dt) and
/// γ₁ = e^(A(1−frac)dt)·Γ(frac·dt) = Γ(dt) − γ₂. Two exponentials whatever the record's length,
/// and a fractional-sample delay as exact as a whole-sample one. Matrices by rows.
pub(crate) struct HeldStep {
    pub phi: Vec<f64>,
    pub g1: Vec<f64>,
    pub g2: Vec<f64>,
    pub whole: usize,
    pub frac: f64,
}

impl HeldStep {
    /// For n states (A n×n by rows, b of n), a record of `samples` samples.
    pub fn new(n: usize, a: &[f64], b: &[f64], dt: f64, delay: f64, samples: usize) -> Self {
        let shift = delay / dt;
        // A delay within 1e-9 of a whole number of samples is that number (rounding of τ/dt).
        let whole = (shift + 1e-9).floor();
        let frac = (shift - whole).max(0.0);
        // A delay longer than the record leaves the output at rest: no need for a longer buffer.
        let whole = whole.min(samples as f64) as usize;
        let (phi, g_full) = expm::zoh_rows(n, 1, a, b, dt);
        // Without a fractional part the whole step has one input: Γ((1−0)·dt) is Γ(dt).
        let g2 = if frac > 0.0 {
            expm::zoh_rows(n, 1, a, b, (1.0 - frac) * dt).1
        } else {
            g_full.clone()
        };
        let g1 = g_full.iter().zip(&g2).map(|(f, s)| f - s).collect();
        Self {
            phi,
            g1,
            g2,
            whole,
            frac,
        }
    }

    /// The delayed input sequence v, zero before the record: the inputs acting over step k
    /// are v[k] (first part) and v[k + 1] (rest).
    pub fn delayed(&self, u: impl Iterator<Item = f64>) -> Vec<f64> {
        let mut v = vec![0.0; self.whole + 1];
        v.extend(u);
        v
    }

    /// The input acting at t_k itself (the one released last), from v.
    pub fn now(&self, v: &[f64], k: usize) -> f64 {
        if self.frac > 0.0 {
            v[k]
        } else {
            v[k + 1]
        }
    }
}

/// The discretised update of [`simulate_uniform`], run with the state size known at compile
/// time for the small systems the fits simulate thousands of times.
struct Steps<'a> {
    a: &'a [f64],
    g1: &'a [f64],
    g2: &'a [f64],
    c: &'a [f64],
    d: f64,
    frac: f64,
}

impl Steps<'_> {
    fn run<const N: usize>(&self, v: &[f64], len: usize, x0: &[f64]) -> Vec<f64> {
        let mut x = [0.0; N];
        x.copy_from_slice(x0);
        let (a, g1, g2, c) = (&self.a[..N * N], &self.g1[..N], &self.g2[..N], &self.c[..N]);
        let mut y = Vec::with_capacity(len);
        for k in 0..len {
            let (u1, u2) = (v[k], v[k + 1]);
            // The input acting at t_k itself is the one released last.
            let now = if self.frac > 0.0 { u1 } else { u2 };
            y.push((0..N).map(|j| c[j] * x[j]).sum::<f64>() + self.d * now);
            let mut next = [0.0; N];
            for i in 0..N {
                next[i] =
                    (0..N).map(|j| a[i * N + j] * x[j]).sum::<f64>() + g1[i] * u1 + g2[i] * u2;
            }
            x = next;
        }
        y
    }

    fn run_dyn(&self, v: &[f64], len: usize, mut x: Vec<f64>) -> Vec<f64> {
        let n = x.len();
        let mut next = vec![0.0; n];
        let mut y = Vec::with_capacity(len);
        for k in 0..len {
            let (u1, u2) = (v[k], v[k + 1]);
            let now = if self.frac > 0.0 { u1 } else { u2 };
            y.push(dot(self.c, &x) + self.d * now);
            for i in 0..n {
                next[i] = dot(&self.a[i * n..(i + 1) * n], &x) + self.g1[i] * u1 + self.g2[i] * u2;
            }
            std::mem::swap(&mut x, &mut next);
        }
        y
    }
}

/// Times strictly inside (t0, t1) where the delayed, held input changes value.
fn switch_points<'a>(
    timepts: &'a [f64],
    delay: f64,
    t0: f64,
    t1: f64,
) -> impl Iterator<Item = f64> + 'a {
    let lo = timepts.partition_point(|&tj| tj + delay <= t0);
    timepts[lo..]
        .iter()
        .map(move |&tj| tj + delay)
        .take_while(move |&s| s < t1)
}

/// The zero-order-hold value of a sampled signal at time t (zero before the first sample).
pub fn held_value(timepts: &[f64], values: &[f64], t: f64) -> f64 {
    let k = timepts.partition_point(|&tj| tj <= t);
    if k == 0 {
        0.0
    } else {
        values[k - 1]
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Exact discretisations (Ad, Bd) of one continuous system, by step length.
struct DiscreteCache<'a> {
    a: &'a Mat<f64>,
    b: &'a Mat<f64>,
    steps: HashMap<i64, (Vec<f64>, Vec<f64>)>,
    scratch: Vec<f64>,
}

impl<'a> DiscreteCache<'a> {
    fn new(a: &'a Mat<f64>, b: &'a Mat<f64>) -> Self {
        Self {
            a,
            b,
            steps: HashMap::new(),
            scratch: vec![0.0; a.nrows()],
        }
    }

    /// x ← Ad(h) x + Bd(h) u.
    fn step(&mut self, x: &mut [f64], h: f64, u: f64) {
        let n = x.len();
        // Steps equal to ~1e-12 relative share one discretisation (jitter below that is
        // rounding): the key drops the 12 lowest of the 52 mantissa bits.
        let key = (h.to_bits() >> 12) as i64;
        let (a, b) = (self.a, self.b);
        let (ad, bd) = self.steps.entry(key).or_insert_with(|| {
            let (ad, bd) = expm::zoh(a, b, h);
            let ad = (0..n * n).map(|k| ad[(k / n, k % n)]).collect();
            let bd = (0..n).map(|i| bd[(i, 0)]).collect();
            (ad, bd)
        });
        for i in 0..n {
            self.scratch[i] = dot(&ad[i * n..(i + 1) * n], x) + bd[i] * u;
        }
        x.copy_from_slice(&self.scratch);
    }
}

/// ŷ = y₀ + G·(u − u₀): the system at rest at the first sample's input u₀ and at output level
/// y₀ (the measured first sample, or a fit's own rest level), as the fits model an experiment
/// and as the simulations on a log, the comparisons and the dashboard's plots replay it.
pub fn from_rest(
    sys: &TransferFunction,
    timepts: &[f64],
    inputs: &[f64],
    y0: f64,
) -> Result<Vec<f64>, SimError> {
    let u0 = *inputs.first().ok_or(SimError::Empty)?;
    let du: Vec<f64> = inputs.iter().map(|v| v - u0).collect();
    let response = forced_response(sys, timepts, &du, None)?;
    Ok(response.output.into_iter().map(|v| v + y0).collect())
}

#[cfg(test)]
mod tests;
