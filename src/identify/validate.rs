//! Validation on other data: MATLAB's `compare` and `resid` as one report.
//!
//! A model is run on a log it may never have seen, over the segment its fit would have used
//! (a height model: the clean step the segment finder keeps at that log's kp), and judged by
//! - its simulated **fit %** (MATLAB's `compare`: 100·(1 − ‖y − ŷ‖/‖y − mean y‖)), with the
//!   rest level of each window the one quantity fitted on the validation data (a least-squares
//!   offset, as `compare` estimates the initial condition), and beside it the height and speed
//!   the window starts at for a loop model whose fit estimated its start;
//! - the **whiteness** of the residuals: their autocorrelation ρₑ(τ), τ = 1..L (L = 25), with
//!   the 99 % band ±2.576/√N of a white sequence. The residuals are the one-step prediction
//!   errors through the fit's own noise model (its AR polynomial A(q)·(y − ŷ), as `resid`
//!   uses a model's noise model), or the output errors of a fit without one. The verdict is the
//!   Ljung–Box portmanteau test, Q = N(N+2)·Σ ρₑ(τ)²/(N − τ) against χ²(L − p) at 1 %, rather
//!   than "no lag outside the band": with 25 lags each at 99 %, a white sequence has one outside
//!   in about 22 % of records;
//! - the **cross-correlation** of the input with the residuals, ρ(τ), τ = −L..L, the input
//!   prewhitened by an AR model of its own (order by BIC, as the noise models): Haugh's test,
//!   S = N·Σ ρ(τ)² against χ²(2L + 1) at 1 %, with the lag-by-lag 99 % band ±2.576/√N. With a
//!   white input the band holds whatever the residuals' colour; `resid`'s band for a raw input,
//!   √(Σₖ ρᵤ(k)ρₑ(k)) over |k| ≤ L, does not for a step, which is correlated with itself at
//!   every lag (over 100 simulated flights with the true model it was crossed in 19–25 %). A
//!   step prewhitened is a spike, so ρ(τ) reads the residuals just after (τ > 0) and before
//!   (τ < 0) the step against their spread: a model whose transient is wrong fails there.
//!   Over 100 flights per case: the true model failed 1–2 %, a 19 % mass error at kp 2 58 %, a
//!   31 % one 100 %, a model without its delay 97 %.
//!
//! The first p samples of each window are left out of both tests: the AR(p) filters have no
//! past there. Height windows start 1 s before their step (in the rest the segment finder asks
//! of every step it keeps), so the samples left out are rest and the whitening filter has a
//! past before the transient.
//!
//! The whiteness test judges the noise model with the dynamics, the cross-correlation the
//! dynamics alone: on the drone the noise is inside the loop, so a flight at another kp has
//! other coloured noise, and a model with the right physics there passes the second test and
//! may fail the first. The report says which. Over 100 simulated whole flights, the true
//! physics with the noise model of a fit at kp 1 failed the whiteness test in 14–15 % of
//! flights at kp 1 and 2, 26 % at kp 3 and 37 % at kp 0.5: an AR model of order ≤ 10 on the
//! fresh samples is an approximation of the loop's noise, and the test sees it. Both tests
//! read the residuals as prediction errors; for an output-error model of coloured noise the
//! cross-correlation test does not hold its level.
//!
//! A height loop model (m, kd, T) is physics: on a log flown at another kp it is run at that
//! kp. A `theory` structure is rebuilt at that kp from its m and kd; a `free` one has no
//! physics to carry, so its closed-loop polynomial is used as it is, with a note.

use super::experiment::{self, InputSignal};
use super::height::{self, loop_sim, segments, HeightStructure, Segment};
use super::noise::NoiseModel;
use super::stats::{self, chi2_sf};
use super::{DelayPlacement, Experiment, Fit, IdentifyError, InitialCondition};
use crate::log::{FlightLog, ReferenceSchedule};
use crate::model::height::{HeightLoop, HeightScheme};
use crate::model::TransferFunction;
use crate::simulate::forced_response;
use serde::{Deserialize, Serialize};

/// The lags of both correlation tests, as MATLAB's `resid` takes them by default.
pub const DEFAULT_LAGS: usize = 25;
/// The two-sided 99 % point of the standard normal.
const Z99: f64 = 2.575_829_303_548_901;
/// The Ljung–Box test's level.
const WHITENESS_LEVEL: f64 = 0.01;

/// What to validate on, where the model's own settings are not what this log needs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ValidateOptions {
    /// The gain the log was flown with (height models); default the model's own.
    pub kp: Option<f64>,
    /// START,END in seconds; default the segment the fit would use (height), the model's own
    /// window when this log covers it, else the whole log.
    pub window: Option<[f64; 2]>,
    /// The input column; default the model's own.
    pub input: Option<String>,
    /// The output column; default the model's own.
    pub output: Option<String>,
    /// A reference schedule `value@time,...` when the log has no reference column.
    pub reference: Option<ReferenceSchedule>,
    /// Lags of the correlation tests; 0 is [`DEFAULT_LAGS`].
    pub lags: usize,
}

/// The residual autocorrelation and its verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Whiteness {
    /// The prediction errors the test ran on (each window's first p left out).
    pub samples: usize,
    pub lags: Vec<usize>,
    pub autocorr: Vec<f64>,
    /// ±2.576/√N: where a white sequence's autocorrelation lies 99 % of the time, lag by lag.
    pub bound_99: f64,
    /// Lags whose autocorrelation leaves the band.
    pub outside: usize,
    /// The Ljung–Box statistic, its degrees of freedom and p-value.
    pub q_statistic: f64,
    pub dof: usize,
    pub p_value: f64,
    /// p ≥ 0.01.
    pub pass: bool,
}

/// The input–residual cross-correlation and its verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrossCorrelation {
    /// The samples the test ran on (each window's first samples left out by the filters).
    pub samples: usize,
    pub lags: Vec<i64>,
    pub values: Vec<f64>,
    /// ±2.576/√N: where the correlation of two independent series, one of them white, lies
    /// 99 % of the time, lag by lag.
    pub bound_99: f64,
    /// Lags whose correlation leaves the band.
    pub outside: usize,
    /// Haugh's statistic N·Σρ(τ)², its degrees of freedom (2L + 1) and p-value.
    pub s_statistic: f64,
    pub dof: usize,
    pub p_value: f64,
    /// p ≥ 0.01 (and the input moves in the window).
    pub pass: bool,
}

/// One window of the validation log: the measurement and the model's simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidatedWindow {
    pub window: [f64; 2],
    /// The output level fitted on this window (the model's response is added to it).
    pub rest_level: f64,
    pub time: Vec<f64>,
    pub measured: Vec<f64>,
    pub simulated: Vec<f64>,
}

/// A model judged on one log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    /// The log's name.
    pub log: String,
    pub input: InputSignal,
    pub output: String,
    /// The gain the model was run at (height models).
    pub kp: Option<f64>,
    /// The windows used, with every candidate step of a height log kept or rejected and why.
    pub windows: Vec<[f64; 2]>,
    #[serde(default)]
    pub segments: Vec<Segment>,
    /// Measured samples compared (held samples left out).
    pub samples: usize,
    pub fit_percent: f64,
    /// RMS of the output errors.
    pub residual_rms: f64,
    /// What the correlation tests ran on.
    pub residuals: String,
    pub whiteness: Whiteness,
    pub cross_correlation: CrossCorrelation,
    /// Both tests pass and the model explains the log (fit % > 0).
    pub pass: bool,
    /// The verdict in words.
    pub verdict: String,
    /// What was chosen for this log, and what the user should know.
    pub notes: Vec<String>,
    pub experiments: Vec<ValidatedWindow>,
}

/// How the model turns one window's input into its output (deviations from rest).
enum Simulator {
    /// A rational model from rest at the window's first input.
    FromRest(TransferFunction),
    /// A rational model from the zero state (the system at 0 before the log).
    FromZero(TransferFunction),
    /// The physical loop with its delay inside, the controller sampled at the log's times;
    /// with `free_start`, from the height and speed at the window's first sample that fit the
    /// window best (its fit estimated them), else from rest.
    Loop {
        physics: loop_sim::LoopPhysics,
        kp: f64,
        free_start: bool,
    },
}

impl Simulator {
    fn run(&self, exp: &Experiment) -> Result<Vec<f64>, IdentifyError> {
        let u0 = exp.input[0];
        let sim_err = |e: crate::simulate::SimError| IdentifyError::InvalidOption {
            name: "model",
            message: format!("cannot simulate the model on this log: {e}"),
        };
        match self {
            Simulator::FromRest(tf) => {
                let du: Vec<f64> = exp.input.iter().map(|v| v - u0).collect();
                Ok(forced_response(tf, &exp.time, &du, None)
                    .map_err(sim_err)?
                    .output)
            }
            Simulator::FromZero(tf) => Ok(forced_response(tf, &exp.time, &exp.input, None)
                .map_err(sim_err)?
                .output),
            Simulator::Loop { physics, kp, .. } => {
                let r: Vec<f64> = exp.input.iter().map(|v| v - u0).collect();
                Ok(physics.simulate(&exp.time, &r, *kp).0)
            }
        }
    }

    /// The responses fitted on the validation window beside its rest level: for a loop
    /// whose fit estimated its start, the loop's free responses from a unit height and from
    /// a unit speed at the first sample (as `compare` estimates an initial condition); none
    /// otherwise.
    fn free_responses(&self, exp: &Experiment) -> Vec<Vec<f64>> {
        match self {
            Simulator::Loop {
                physics,
                kp,
                free_start: true,
            } => {
                let rest = vec![0.0; exp.time.len()];
                [[1.0, 0.0], [0.0, 1.0]]
                    .into_iter()
                    .map(|start| physics.simulate_from(&exp.time, &rest, *kp, start).0)
                    .collect()
            }
            _ => Vec::new(),
        }
    }
}

/// The rest level and the weights of `free` (the start's responses) that fit the measured
/// samples of `exp` best beside the simulated deviations `dev`: weighted linear least squares,
/// the rest level alone where the start's responses cannot be told from it.
fn rest_and_start(exp: &Experiment, dev: &[f64], free: &[Vec<f64>]) -> (f64, Vec<f64>) {
    let rows: Vec<usize> = (0..exp.time.len())
        .filter(|&k| exp.weight[k] > 0.0)
        .collect();
    let level = || {
        let (mut s, mut n) = (0.0, 0.0);
        for &k in &rows {
            s += exp.weight[k] * (exp.output[k] - dev[k]);
            n += exp.weight[k];
        }
        s / n
    };
    if free.is_empty() {
        return (level(), Vec::new());
    }
    let x = faer::Mat::from_fn(rows.len(), 1 + free.len(), |i, j| {
        let k = rows[i];
        exp.weight[k] * if j == 0 { 1.0 } else { free[j - 1][k] }
    });
    let Some(inv) = stats::jtj_inverse(&x) else {
        return (level(), vec![0.0; free.len()]);
    };
    let y = faer::Mat::from_fn(rows.len(), 1, |i, _| {
        let k = rows[i];
        exp.weight[k] * (exp.output[k] - dev[k])
    });
    let b = &inv * (x.transpose() * &y);
    (b[(0, 0)], (1..=free.len()).map(|j| b[(j, 0)]).collect())
}

/// What one model needs to run on a log: its simulator, the signals and windows to use.
struct Plan {
    sim: Simulator,
    input: InputSignal,
    output: String,
    kp: Option<f64>,
    windows: Vec<[f64; 2]>,
    segments: Vec<Segment>,
    noise_ar: Vec<f64>,
    notes: Vec<String>,
}

/// Runs `fit`'s model on `log` and judges it (see the module's docs).
pub fn validate(
    fit: &Fit,
    log: &FlightLog,
    opts: &ValidateOptions,
) -> Result<Validation, IdentifyError> {
    let lags = if opts.lags == 0 {
        DEFAULT_LAGS
    } else {
        opts.lags
    };
    let plan = plan(fit, log, opts)?;
    let mut experiments = Vec::new();
    let mut errors: Vec<Vec<f64>> = Vec::new();
    let mut inputs: Vec<Vec<f64>> = Vec::new();
    let (mut y_all, mut yhat_all) = (Vec::new(), Vec::new());
    for &w in &plan.windows {
        let (exp, _) = experiment::Selection {
            input: plan.input.clone(),
            output: plan.output.clone(),
            window: Some(w),
        }
        .experiment(log)?;
        let dev = plan.sim.run(&exp)?;
        // The rest level (and the start, where the fit estimated one): least squares over the
        // measured samples.
        let free = plan.sim.free_responses(&exp);
        let (rest, start) = rest_and_start(&exp, &dev, &free);
        let simulated: Vec<f64> = (0..dev.len())
            .map(|k| dev[k] + rest + free.iter().zip(&start).map(|(f, s)| s * f[k]).sum::<f64>())
            .collect();
        let fresh: Vec<usize> = (0..exp.time.len())
            .filter(|&k| exp.weight[k] > 0.0)
            .collect();
        errors.push(
            fresh
                .iter()
                .map(|&k| exp.output[k] - simulated[k])
                .collect(),
        );
        inputs.push(fresh.iter().map(|&k| exp.input[k]).collect());
        y_all.extend(fresh.iter().map(|&k| exp.output[k]));
        yhat_all.extend(fresh.iter().map(|&k| simulated[k]));
        experiments.push(ValidatedWindow {
            window: [exp.time[0], exp.time[exp.time.len() - 1]],
            rest_level: rest,
            time: exp.time,
            measured: exp.output,
            simulated,
        });
    }
    let samples = y_all.len();
    let fit_percent = stats::fit_percent(&y_all, &yhat_all, None);
    let sse: f64 = errors.iter().flatten().map(|e| e * e).sum();
    let residual_rms = (sse / samples.max(1) as f64).sqrt();
    // The prediction errors: each window whitened by the fit's noise model.
    let blocks: Vec<usize> = errors.iter().map(Vec::len).collect();
    let mut pred: Vec<f64> = errors.concat();
    let noise = NoiseModel {
        ar: vec![plan.noise_ar.clone(); blocks.len()],
        blocks: blocks.clone(),
    };
    noise.whiten(&mut pred);
    // The first p samples of a block are not whitened (the filter has no past there): they
    // are output errors, of a larger variance than the innovations, and are left out.
    let p = plan.noise_ar.len();
    let pred_blocks: Vec<Vec<f64>> = split(&pred, &blocks)
        .into_iter()
        .map(|b| b.get(p..).map(<[f64]>::to_vec).unwrap_or_default())
        .collect();
    let inputs: Vec<Vec<f64>> = inputs
        .into_iter()
        .map(|b| b.get(p..).map(<[f64]>::to_vec).unwrap_or_default())
        .collect();
    let residuals = if plan.noise_ar.is_empty() {
        "output errors y - y_hat (the model has no noise model)".to_string()
    } else {
        format!(
            "one-step prediction errors A(q)(y - y_hat) through the fit's AR({}) noise model",
            plan.noise_ar.len()
        )
    };
    let whiteness = whiteness(&pred_blocks, lags, plan.noise_ar.len());
    let cross_correlation = cross_correlation(&inputs, &pred_blocks, lags);
    let mut notes = plan.notes;
    // The correlation tests read ±L lags around the input's changes; a model error that grows
    // later (a loop unstable at this kp) lies beyond them, so a model that explains less than
    // the log's mean fails whatever they say.
    let explains = fit_percent > 0.0;
    if !explains {
        notes.push(format!(
            "fit {fit_percent:.1} %: the simulation is further from the measurement than the measurement's mean"
        ));
    }
    let pass = whiteness.pass && cross_correlation.pass && explains;
    let verdict = if explains {
        verdict(&whiteness, &cross_correlation, plan.kp.is_some())
    } else {
        format!(
            "fail: the model explains nothing of this log (fit {fit_percent:.1} %), whatever the residuals' correlations near the input's changes say"
        )
    };
    Ok(Validation {
        log: log.name().to_string(),
        input: plan.input,
        output: plan.output,
        kp: plan.kp,
        windows: experiments.iter().map(|e| e.window).collect(),
        segments: plan.segments,
        samples,
        fit_percent,
        residual_rms,
        residuals,
        whiteness,
        cross_correlation,
        pass,
        verdict,
        notes,
        experiments,
    })
}

fn split(v: &[f64], blocks: &[usize]) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    let mut start = 0;
    for &len in blocks {
        out.push(v[start..start + len].to_vec());
        start += len;
    }
    out
}

fn verdict(w: &Whiteness, c: &CrossCorrelation, height: bool) -> String {
    let dynamics = if c.pass {
        "the residuals are uncorrelated with the input (the dynamics explain this log)".to_string()
    } else {
        format!(
            "the residuals are correlated with the input (Haugh p = {:.2e}; {} of {} lags outside the band): dynamics the model does not explain",
            c.p_value,
            c.outside,
            c.lags.len()
        )
    };
    let noise = if w.pass {
        format!("the residuals are white (Ljung-Box p = {:.3})", w.p_value)
    } else if c.pass && height {
        format!(
            "the residuals are not white (Ljung-Box p = {:.2e}): the noise model does not describe this log's noise, which on the drone is shaped by the loop and so changes with kp",
            w.p_value
        )
    } else {
        format!(
            "the residuals are not white (Ljung-Box p = {:.2e})",
            w.p_value
        )
    };
    let head = if w.pass && c.pass { "pass" } else { "fail" };
    format!("{head}: {dynamics}; {noise}")
}

/// Σ over blocks of Σₖ a[k]·b[k + lag] (lag may be negative), each block's own samples only.
fn lagged(a: &[Vec<f64>], b: &[Vec<f64>], lag: i64) -> f64 {
    let mut s = 0.0;
    for (a, b) in a.iter().zip(b) {
        let n = a.len().min(b.len()) as i64;
        for k in 0..n {
            let j = k + lag;
            if j >= 0 && j < n {
                s += a[k as usize] * b[j as usize];
            }
        }
    }
    s
}

fn demeaned(blocks: &[Vec<f64>]) -> Vec<Vec<f64>> {
    blocks
        .iter()
        .map(|b| {
            let m = b.iter().sum::<f64>() / b.len().max(1) as f64;
            b.iter().map(|v| v - m).collect()
        })
        .collect()
}

fn whiteness(e: &[Vec<f64>], lags: usize, noise_params: usize) -> Whiteness {
    let n: usize = e.iter().map(Vec::len).sum();
    let r0 = lagged(e, e, 0);
    let lags_v: Vec<usize> = (1..=lags).collect();
    let autocorr: Vec<f64> = lags_v
        .iter()
        .map(|&t| lagged(e, e, t as i64) / r0)
        .collect();
    let bound = Z99 / (n as f64).sqrt();
    let nf = n as f64;
    let q = nf
        * (nf + 2.0)
        * autocorr
            .iter()
            .zip(&lags_v)
            .map(|(r, &t)| r * r / (nf - t as f64).max(1.0))
            .sum::<f64>();
    let dof = lags.saturating_sub(noise_params).max(1);
    let p = chi2_sf(q, dof);
    Whiteness {
        samples: n,
        outside: autocorr.iter().filter(|r| r.abs() > bound).count(),
        lags: lags_v,
        autocorr,
        bound_99: bound,
        q_statistic: q,
        dof,
        p_value: p,
        pass: p >= WHITENESS_LEVEL,
    }
}

fn cross_correlation(u: &[Vec<f64>], e: &[Vec<f64>], lags: usize) -> CrossCorrelation {
    // The input prewhitened by its own AR model, fitted as the noise models are (order by BIC).
    let u = demeaned(u);
    let lens: Vec<usize> = u.iter().map(Vec::len).collect();
    let prewhitener = NoiseModel::fit(&u.concat(), &lens);
    let mut alpha = u.concat();
    prewhitener.whiten(&mut alpha);
    let skip: Vec<usize> = prewhitener.ar.iter().map(Vec::len).collect();
    let cut = |blocks: Vec<Vec<f64>>| -> Vec<Vec<f64>> {
        blocks
            .into_iter()
            .zip(&skip)
            .map(|(b, &p)| b.get(p..).map(<[f64]>::to_vec).unwrap_or_default())
            .collect()
    };
    let alpha = cut(split(&alpha, &lens));
    // The residuals are the prediction errors: white when the model and its noise model are
    // right. (Prewhitening them again by an AR of their own holds the level on any noise but
    // takes the model error with it: a 31 % mass error then failed in 45 % of flights, not
    // all of them.)
    let beta = cut(e.to_vec());
    let beta = demeaned(&beta);
    let n: usize = beta.iter().map(Vec::len).sum();
    let (ra0, rb0) = (lagged(&alpha, &alpha, 0), lagged(&beta, &beta, 0));
    let l = lags as i64;
    let lags_v: Vec<i64> = (-l..=l).collect();
    // ρ(τ) = Σ α(k) β(k + τ) / √(Σα² Σβ²): τ > 0, the input leading.
    let values: Vec<f64> = if ra0 > 0.0 && rb0 > 0.0 {
        lags_v
            .iter()
            .map(|&t| lagged(&alpha, &beta, t) / (ra0 * rb0).sqrt())
            .collect()
    } else {
        vec![0.0; lags_v.len()]
    };
    let nf = n as f64;
    let bound = Z99 / nf.sqrt();
    let s_stat = nf * values.iter().map(|v| v * v).sum::<f64>();
    let dof = lags_v.len();
    let p = chi2_sf(s_stat, dof);
    CrossCorrelation {
        samples: n,
        outside: values.iter().filter(|v| v.abs() > bound).count(),
        lags: lags_v,
        values,
        bound_99: bound,
        s_statistic: s_stat,
        dof,
        p_value: p,
        pass: ra0 > 0.0 && p >= WHITENESS_LEVEL,
    }
}

/// The simulator, signals and windows of a model on a log.
fn plan(fit: &Fit, log: &FlightLog, opts: &ValidateOptions) -> Result<Plan, IdentifyError> {
    let mut notes = Vec::new();
    match fit {
        Fit::Height(f) => {
            let own_kp = f.kp.first().copied().unwrap_or(f64::NAN);
            let kp = opts.kp.unwrap_or(own_kp);
            if !(kp.is_finite() && kp > 0.0) {
                return Err(IdentifyError::InvalidOption {
                    name: "kp",
                    message: format!("must be finite and > 0, got {kp}"),
                });
            }
            let mut ho = f.settings.clone();
            ho.kp = vec![kp];
            ho.window = opts.window;
            if let Some(i) = &opts.input {
                ho.input = i.clone();
            }
            if let Some(o) = &opts.output {
                ho.output = o.clone();
            }
            if opts.reference.is_some() {
                ho.reference = opts.reference.clone();
            }
            let (windows, segments) = windows_with_rest(log, &ho, kp)?;
            let differs = (kp - own_kp).abs() > 1e-12 * own_kp.abs();
            let sim = match (f.delay_placement, f.structure) {
                (DelayPlacement::InLoop, _) => {
                    let lag = if f.lag_s > 0.0 {
                        format!(", lag = {:.4} s", f.lag_s)
                    } else {
                        String::new()
                    };
                    let physics = format!(
                        "m = {:.4} kg, kd = {:.4}, T = {:.4} s{lag}",
                        f.mass_kg, f.kd, f.delay_s
                    );
                    if differs {
                        notes.push(format!(
                            "the loop's physics ({physics}) run at this log's kp = {kp}, the model was fitted at kp = {own_kp}"
                        ));
                    }
                    let dt = log.time().get(1).map_or(0.0, |t1| t1 - log.time()[0]);
                    let continuous = loop_sim::LoopPhysics {
                        delay: f.delay_s + 0.5 * dt,
                        ..f.loop_physics()
                    };
                    if let Ok(cl) = continuous.closed_loop(kp) {
                        if cl.poles().iter().any(|p| p.re > 0.0) {
                            notes.push(format!("with {physics} the loop is unstable at kp = {kp}"));
                        }
                    }
                    // The plant's fit starts its own integrator from a fitted state, not the
                    // loop's: its closed loop runs from rest.
                    let free_start = f.initial == InitialCondition::Estimate
                        && matches!(
                            f.structure,
                            HeightStructure::Loop | HeightStructure::LoopLag
                        );
                    if free_start {
                        notes.push("the fit estimated each window's start (height and speed at its first sample): on this log they are fitted again beside the rest level, as compare estimates an initial condition".into());
                    }
                    Simulator::Loop {
                        physics: loop_sim::LoopPhysics {
                            delay: f.delay_s,
                            ..f.loop_physics()
                        },
                        kp,
                        free_start,
                    }
                }
                (_, HeightStructure::Theory) => {
                    if differs {
                        notes.push(format!(
                            "the theory structure rebuilt at this log's kp = {kp} from its m = {:.4} kg and kd = {:.4} (fitted at kp = {own_kp})",
                            f.mass_kg, f.kd
                        ));
                    }
                    let lp = HeightLoop::new(f.mass_kg, kp, f.kd, HeightScheme::InnerOuter)
                        .map_err(model_error)?;
                    let g = lp.closed_loop().map_err(model_error)?;
                    let tf =
                        TransferFunction::with_delay(g.num().to_vec(), g.den().to_vec(), f.delay_s)
                            .map_err(model_error)?;
                    Simulator::FromRest(tf)
                }
                _ => {
                    if differs {
                        notes.push(format!(
                            "a free 2-pole model has no physics to carry to another gain: its closed loop, fitted at kp = {own_kp}, is run as it is on this log flown at kp = {kp}"
                        ));
                    }
                    Simulator::FromRest(f.model())
                }
            };
            Ok(Plan {
                sim,
                input: InputSignal::new(&ho.input, ho.reference.as_ref()),
                output: ho.output,
                kp: Some(kp),
                windows,
                segments,
                noise_ar: f.noise_ar.first().cloned().unwrap_or_default(),
                notes,
            })
        }
        Fit::TheoryHeight(t) => {
            let lp = t.height_loop;
            let kp = opts.kp.unwrap_or(lp.kp);
            let lp = HeightLoop::new(lp.mass, kp, lp.kd, lp.scheme).map_err(model_error)?;
            let ho = height::HeightOptions {
                kp: vec![kp],
                window: opts.window,
                input: opts.input.clone().unwrap_or_else(|| "h_ref".into()),
                output: opts.output.clone().unwrap_or_else(|| "h".into()),
                reference: opts.reference.clone(),
                ..Default::default()
            };
            let (windows, segments) = windows_with_rest(log, &ho, kp)?;
            Ok(Plan {
                sim: Simulator::FromRest(lp.closed_loop().map_err(model_error)?),
                input: InputSignal::new(&ho.input, ho.reference.as_ref()),
                output: ho.output,
                kp: Some(kp),
                windows,
                segments,
                noise_ar: Vec::new(),
                notes,
            })
        }
        Fit::Tf(f) | Fit::PitchTime(f) => {
            let s = &f.settings;
            let input = opts.input.clone().unwrap_or_else(|| s.input.clone());
            let output = opts.output.clone().unwrap_or_else(|| s.output.clone());
            let reference = opts.reference.clone().or_else(|| s.reference.clone());
            let window = whole_or(log, opts.window, s.window, &mut notes);
            let sim = match f.initial {
                InitialCondition::Zero => Simulator::FromZero(f.model()),
                InitialCondition::Estimate => {
                    notes.push("the fit estimated its initial state; on this log the model starts from rest at the first input".into());
                    Simulator::FromRest(f.model())
                }
                _ => Simulator::FromRest(f.model()),
            };
            Ok(Plan {
                sim,
                input: InputSignal::new(&input, reference.as_ref()),
                output,
                kp: None,
                windows: vec![window],
                segments: Vec::new(),
                noise_ar: f.noise_ar.first().cloned().unwrap_or_default(),
                notes,
            })
        }
        Fit::PitchSine(_) | Fit::PitchTable(_) | Fit::TheoryPitch(_) => {
            // A sine fit's own columns; a table or theory has none, so the lab's names.
            let own = match fit {
                Fit::PitchSine(_) => fit.data().first(),
                _ => None,
            };
            let input = match (&opts.input, own) {
                (Some(c), _) => InputSignal::new(c, opts.reference.as_ref()),
                (None, Some(d)) => d.input.clone(),
                (None, None) => InputSignal::new("theta_ref", opts.reference.as_ref()),
            };
            let output = opts
                .output
                .clone()
                .or_else(|| own.map(|d| d.output.clone()))
                .unwrap_or_else(|| "theta".into());
            let window = whole_or(log, opts.window, None, &mut notes);
            Ok(Plan {
                sim: Simulator::FromRest(fit.model()),
                input,
                output,
                kp: None,
                windows: vec![window],
                segments: Vec::new(),
                noise_ar: Vec::new(),
                notes,
            })
        }
    }
}

/// The windows a height fit would use, each found one started [`segments::REST_S`] before its
/// step, in the rest the segment finder asks of every step it keeps: the whitening filter then
/// has a past before the transient, and the first p samples left out of the tests are rest.
fn windows_with_rest(
    log: &FlightLog,
    opts: &height::HeightOptions,
    kp: f64,
) -> Result<(Vec<[f64; 2]>, Vec<Segment>), IdentifyError> {
    let (windows, segments) = height::windows_of(log, opts, kp)?;
    if segments.is_empty() {
        return Ok((windows, segments));
    }
    let t0 = log.time()[0];
    let windows = segments
        .iter()
        .filter(|s| s.used)
        .map(|s| [(s.step_time_s - segments::REST_S).max(t0), s.window[1]])
        .collect();
    Ok((windows, segments))
}

fn model_error(e: crate::model::ModelError) -> IdentifyError {
    IdentifyError::InvalidOption {
        name: "model",
        message: e.to_string(),
    }
}

/// The window asked for; else the model's own when this log covers it; else the whole log.
fn whole_or(
    log: &FlightLog,
    asked: Option<[f64; 2]>,
    own: Option<[f64; 2]>,
    notes: &mut Vec<String>,
) -> [f64; 2] {
    let t = log.time();
    let whole = [t[0], t[t.len() - 1]];
    if let Some(w) = asked {
        return w;
    }
    match own {
        Some(w) if w[0] >= whole[0] && w[1] <= whole[1] => {
            notes.push(format!("the model's own window {:.3}-{:.3} s", w[0], w[1]));
            w
        }
        Some(w) => {
            notes.push(format!(
                "the model's own window {:.3}-{:.3} s is not inside this log: the whole log is used",
                w[0], w[1]
            ));
            whole
        }
        None => whole,
    }
}
