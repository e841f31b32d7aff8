//! Fixed-step RK4 integration of the state models for sampled or functional inputs.

#[allow(unused_imports)]
use super::*;

// ---------------------------------------------------------------------------------------------
// Integration
// ---------------------------------------------------------------------------------------------

/// A simulated trajectory: `states[k]` is the state at `times[k]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Sample times (s), from 0.
    pub times: Vec<f64>,
    /// States at `times`, in the ordering of the model simulated.
    pub states: Vec<[f64; 12]>,
}

pub(super) fn rk4_step(f: &impl Fn(&[f64; 12]) -> [f64; 12], x: &[f64; 12], h: f64) -> [f64; 12] {
    let shifted = |k: &[f64; 12], a: f64| -> [f64; 12] {
        let mut y = *x;
        y.iter_mut().zip(k).for_each(|(yi, ki)| *yi += a * ki);
        y
    };
    let k1 = f(x);
    let k2 = f(&shifted(&k1, h / 2.0));
    let k3 = f(&shifted(&k2, h / 2.0));
    let k4 = f(&shifted(&k3, h));
    let mut y = *x;
    for i in 0..12 {
        y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    y
}

/// The state is usable for Euler angles: finite, with the pitch inside `]-π/2, π/2[`.
pub(super) fn state_is_regular(x: &[f64; 12]) -> bool {
    all_finite(x) && x[ATTITUDE + 1].abs() < FRAC_PI_2
}

/// Classic fixed-step RK4 over the given step end times, the input held over each step.
pub(super) fn integrate(
    model: impl Fn(&[f64; 12], &[f64; 4]) -> [f64; 12],
    x0: &[f64; 12],
    step_ends: &[f64],
    input_at: impl Fn(usize, f64) -> [f64; 4],
) -> Result<Trajectory, QuadrotorError> {
    if !all_finite(x0) {
        return Err(QuadrotorError::NonFinite {
            what: "initial state",
        });
    }
    if !state_is_regular(x0) {
        return Err(QuadrotorError::Singular { time: 0.0 });
    }
    let mut times = Vec::with_capacity(step_ends.len() + 1);
    let mut states = Vec::with_capacity(step_ends.len() + 1);
    let (mut t, mut x) = (0.0, *x0);
    times.push(t);
    states.push(x);
    for (k, &t_next) in step_ends.iter().enumerate() {
        let u = input_at(k, t);
        if !all_finite(&u) {
            return Err(QuadrotorError::NonFinite { what: "input" });
        }
        x = rk4_step(&|y: &[f64; 12]| model(y, &u), &x, t_next - t);
        if !state_is_regular(&x) {
            return Err(QuadrotorError::Singular { time: t_next });
        }
        t = t_next;
        times.push(t);
        states.push(x);
    }
    Ok(Trajectory { times, states })
}

pub(super) fn check_step(what: &'static str, value: f64) -> Result<(), QuadrotorError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(QuadrotorError::InvalidStep { what, value })
    }
}

/// Step end times `dt, 2 dt, ...` up to `t_end`, the last step shortened to land on `t_end`.
pub(super) fn step_ends(t_end: f64, dt: f64) -> Result<Vec<f64>, QuadrotorError> {
    check_step("dt", dt)?;
    if !(t_end.is_finite() && t_end >= 0.0) {
        return Err(QuadrotorError::InvalidStep {
            what: "t_end",
            value: t_end,
        });
    }
    let ratio = t_end / dt;
    // A t_end that is a whole number of steps up to rounding must not get a sliver of a step.
    let steps = if (ratio - ratio.round()).abs() <= 1e-9 * ratio.max(1.0) {
        ratio.round()
    } else {
        ratio.ceil()
    };
    if steps > MAX_STEPS as f64 {
        return Err(QuadrotorError::TooManySteps { steps });
    }
    let n = steps as usize;
    Ok((1..=n)
        .map(|k| if k == n { t_end } else { k as f64 * dt })
        .collect())
}

pub(super) fn sample_ends(n: usize, dt: f64) -> Result<Vec<f64>, QuadrotorError> {
    check_step("dt", dt)?;
    if n > MAX_STEPS {
        return Err(QuadrotorError::TooManySteps { steps: n as f64 });
    }
    Ok((1..=n).map(|k| k as f64 * dt).collect())
}

/// Simulates `ẋ = g(x, u)` ([`dynamics`]) from `x0` over `[0, t_end]` with classic RK4 and a
/// fixed step `dt` (the last step shortened to end on `t_end`). The input `inputs(t_k)` is
/// sampled at the start of each step and held over it (zero-order hold).
pub fn simulate(
    params: &QuadrotorParams,
    x0: &[f64; 12],
    inputs: impl Fn(f64) -> [f64; 4],
    t_end: f64,
    dt: f64,
) -> Result<Trajectory, QuadrotorError> {
    params.validate()?;
    let ends = step_ends(t_end, dt)?;
    integrate(|x, u| dynamics(params, x, u), x0, &ends, |_, t| inputs(t))
}

/// Simulates `ẋ = g(x, u)` with input samples `inputs[k]` held over `[k dt, (k+1) dt)`; the
/// trajectory has `inputs.len() + 1` states.
pub fn simulate_samples(
    params: &QuadrotorParams,
    x0: &[f64; 12],
    inputs: &[[f64; 4]],
    dt: f64,
) -> Result<Trajectory, QuadrotorError> {
    params.validate()?;
    let ends = sample_ends(inputs.len(), dt)?;
    integrate(|x, u| dynamics(params, x, u), x0, &ends, |k, _| inputs[k])
}

/// As [`simulate`], for the inertial-frame model `ẋ1 = g1(x1, u)` ([`dynamics_inertial`]).
pub fn simulate_inertial(
    params: &QuadrotorParams,
    x1_0: &[f64; 12],
    inputs: impl Fn(f64) -> [f64; 4],
    t_end: f64,
    dt: f64,
) -> Result<Trajectory, QuadrotorError> {
    params.validate()?;
    let ends = step_ends(t_end, dt)?;
    integrate(
        |x, u| dynamics_inertial(params, x, u),
        x1_0,
        &ends,
        |_, t| inputs(t),
    )
}

/// As [`simulate_samples`], for the inertial-frame model `ẋ1 = g1(x1, u)`.
pub fn simulate_inertial_samples(
    params: &QuadrotorParams,
    x1_0: &[f64; 12],
    inputs: &[[f64; 4]],
    dt: f64,
) -> Result<Trajectory, QuadrotorError> {
    params.validate()?;
    let ends = sample_ends(inputs.len(), dt)?;
    integrate(
        |x, u| dynamics_inertial(params, x, u),
        x1_0,
        &ends,
        |k, _| inputs[k],
    )
}
