//! The next experiment: which height step, at which kp, would shrink a loop model's intervals
//! most, within the drone's limits.
//!
//! For a candidate experiment (a step of Δh at gain kp, the lab's flight: take-off to the
//! level, the step at 20 s, 20 s of response), the information it adds about the loop's
//! parameters θ = (m, kd, T, and τ for the lagged loop) is that of the prediction-error fit the experiment would get,
//! I = J̃ᵀJ̃/s², with J the sensitivities ∂ĥ/∂θ of the sampled loop's response (central
//! differences of [`loop_sim::LoopPhysics::simulate`] on the log's sample grid), whitened by the fit's
//! own noise model and with each column's mean taken out (the experiment's rest level is a
//! parameter of its own). The noise scale s² is the fit's: the value for which the fit's own
//! experiment, so computed, gives back the fit's own mass variance. The model's present
//! covariance Σ (its intervals with their correlations) is the prior, and after the experiment
//! Σ' = (Σ⁻¹ + I)⁻¹: the predicted 95 % half-widths are 1.96·√diag(Σ'), at the present estimates
//! (a linearised, local prediction). Each candidate step is the largest the limits allow,
//! |Δh| ≤ min(max step, 0.95·vz_max/kp), since the information grows with Δh² while the speed
//! reference stays under its saturation; candidates are ranked by the predicted mass
//! half-width. The noise inside the loop changes with kp, which this leaves out.

use super::fit::Fit;
use super::height::{loop_sim, HeightFit};
use super::noise::NoiseModel;
use super::{DelayPlacement, IdentifyError, Param};
use faer::linalg::solvers::Solve;
use faer::Mat;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The limits and candidates of a height plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlanOptions {
    /// The gains to consider.
    pub kps: Vec<f64>,
    /// The largest step the room allows, m.
    pub max_step_m: f64,
    /// The vertical-speed reference limit, m/s.
    pub vz_max: f64,
    /// The level the step starts from, m.
    pub level_m: f64,
    /// Response recorded after the step, s.
    pub duration_s: f64,
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            kps: vec![0.5, 1.0, 1.5, 2.0, 2.5, 3.0],
            max_step_m: 1.0,
            vz_max: 1.0,
            level_m: 1.0,
            duration_s: 20.0,
        }
    }
}

/// One proposed flight and what it is predicted to give.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Proposal {
    pub kp: f64,
    pub step_m: f64,
    /// The reference to fly, `value@time,...`.
    pub schedule: String,
    /// The predicted 95 % intervals of the parameters after this flight with the data so far.
    pub predicted_ci95: BTreeMap<String, [f64; 2]>,
    /// The predicted mass half-width over the present one.
    pub mass_shrink: f64,
}

/// The experiments that would shrink the intervals most, best first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The present 95 % intervals, as the model has them.
    pub present_ci95: BTreeMap<String, [f64; 2]>,
    pub experiments: Vec<Proposal>,
    pub method: String,
}

const Z95: f64 = 1.959_963_984_540_054;
/// The step time of the lab's flight, s.
const STEP_AT: f64 = 20.0;
const REST_BEFORE: f64 = 1.0;

/// Plans the next height flight for a loop model (see the module's docs).
pub fn plan(fit: &Fit, opts: &PlanOptions) -> Result<Plan, IdentifyError> {
    let bad = |m: String| IdentifyError::InvalidOption {
        name: "plan",
        message: m,
    };
    let Fit::Height(f) = fit else {
        return Err(bad(format!(
            "planning is for height loop models and pitch-sine models; this is a {} model",
            fit.kind()
        )));
    };
    if f.delay_placement != DelayPlacement::InLoop {
        return Err(bad(
            "planning needs the physical loop structure (m, kd, T), not a rational height model"
                .into(),
        ));
    }
    check(opts).map_err(bad)?;
    // A physical parameter named per flight (`kd[0]`, `delay_s[0]`); the rest levels and
    // initial states of the windows (`h0[0]`, `v0[0]`) are nuisance parameters of every fit.
    if f.params
        .iter()
        .any(|p| p.name.ends_with("[0]") && !p.is_nuisance())
    {
        return Err(bad(
            "this joint model fits kd or the delay per flight, so a new flight would bring its own: planning needs them shared (--share m,kd,delay) or a model of one flight".into(),
        ));
    }
    let names: Vec<&str> = ["mass_kg", "kd", "delay_s", "lag_s"]
        .into_iter()
        .filter(|n| f.params.iter().any(|p| p.name == *n))
        .collect();
    let sigma = f.covariance_of(&names).ok_or_else(|| {
        bad(
            "the model keeps no parameter correlations (fitted before they were kept): refit it"
                .into(),
        )
    })?;
    let theta: Vec<f64> = names
        .iter()
        .map(|n| f.value_of(n).unwrap_or(f64::NAN))
        .collect();
    let dt = f.sample_time_s;
    let ar = f.noise_ar.first().cloned().unwrap_or_default();
    // The fit's own experiment: its kp, its step (the span of its simulated response), its
    // window's length; the noise scale is what makes its information give back the mass
    // variance the fit reports.
    let own_kp = f.kp.first().copied().unwrap_or(1.0);
    let own_step = f
        .simulation
        .first()
        .map(|s| {
            let (lo, hi) = s
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(*v), b.max(*v))
                });
            hi - lo
        })
        .filter(|d| d.is_finite() && *d > 0.0)
        .ok_or_else(|| bad("the model keeps no simulated response to read its step from".into()))?;
    let own_len = f.window.first().map_or(20.0, |w| w[1] - w[0]);
    let own_info = information(f, &names, &theta, own_kp, own_step, own_len, dt, &ar);
    let own_inv = invert(&own_info)
        .ok_or_else(|| bad("the fit's own experiment does not determine its parameters".into()))?;
    let s2 = sigma[(0, 0)] / own_inv[(0, 0)];
    if !(s2.is_finite() && s2 > 0.0) {
        return Err(bad("the noise scale could not be found from the fit".into()));
    }
    let prior = invert(&sigma).ok_or_else(|| bad("the model's covariance is singular".into()))?;
    let present = half_widths(&sigma);
    let mut experiments = Vec::new();
    for &kp in &opts.kps {
        let step = opts.max_step_m.min(0.95 * opts.vz_max / kp);
        let info = information(f, &names, &theta, kp, step, opts.duration_s, dt, &ar);
        let post = Mat::from_fn(names.len(), names.len(), |r, c| {
            prior[(r, c)] + info[(r, c)] / s2
        });
        let Some(after) = invert(&post) else { continue };
        let hw = half_widths(&after);
        let predicted_ci95 = intervals(&names, &theta, &hw);
        experiments.push(Proposal {
            kp,
            step_m: step,
            schedule: format!(
                "0@0,{l}@2,{}@{STEP_AT},0@{}",
                round(opts.level_m + step),
                STEP_AT + opts.duration_s,
                l = round(opts.level_m)
            ),
            predicted_ci95,
            mass_shrink: hw[0] / present[0],
        });
    }
    experiments.sort_by(|a, b| a.mass_shrink.total_cmp(&b.mass_shrink));
    Ok(Plan {
        present_ci95: intervals(&names, &theta, &present),
        experiments,
        method: "Fisher information of the sampled loop's step response (central-difference sensitivities, whitened by the fit's noise model, rest level profiled out), the noise scale calibrated on the fit's own experiment, combined with the model's present covariance; ranked by the predicted mass half-width".into(),
    })
}

/// To 4 decimals, as schedules write their values (and never −0).
pub(crate) fn round(v: f64) -> f64 {
    (v * 1e4).round() / 1e4 + 0.0
}

/// The limits a plan is asked within, checked before anything is computed: the message
/// names the option.
pub fn check(o: &PlanOptions) -> Result<(), String> {
    if o.kps.is_empty() || o.kps.len() > 50 {
        return Err(format!("kps: give 1 to 50 gains, got {}", o.kps.len()));
    }
    if let Some(k) = o
        .kps
        .iter()
        .find(|k| !(k.is_finite() && **k > 0.0 && **k <= 100.0))
    {
        return Err(format!("kps: each must be in (0, 100], got {k}"));
    }
    for (name, v, hi) in [
        ("max_step_m", o.max_step_m, 10.0),
        ("vz_max", o.vz_max, 10.0),
        ("duration_s", o.duration_s, 120.0),
    ] {
        if !(v.is_finite() && v > 0.0 && v <= hi) {
            return Err(format!("{name}: must be in (0, {hi}], got {v}"));
        }
    }
    if !(o.level_m.is_finite() && (0.0..=10.0).contains(&o.level_m)) {
        return Err(format!("level_m: must be in [0, 10] m, got {}", o.level_m));
    }
    Ok(())
}

/// J̃ᵀJ̃ of one step experiment (see the module's docs).
#[allow(clippy::too_many_arguments)]
fn information(
    f: &HeightFit,
    names: &[&str],
    theta: &[f64],
    kp: f64,
    step: f64,
    after_s: f64,
    dt: f64,
    ar: &[f64],
) -> Mat<f64> {
    let n = ((REST_BEFORE + after_s) / dt).round() as usize + 1;
    let time: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
    let r: Vec<f64> = time
        .iter()
        .map(|&t| if t >= REST_BEFORE - 1e-9 { step } else { 0.0 })
        .collect();
    let physical = |th: &[f64]| {
        let get = |name: &str, default: f64| {
            names
                .iter()
                .position(|n| *n == name)
                .map_or(default, |i| th[i])
        };
        loop_sim::LoopPhysics {
            mass: get("mass_kg", f.mass_kg),
            kd: get("kd", f.kd),
            delay: get("delay_s", f.delay_s).max(0.0),
            lag: get("lag_s", f.lag_s).max(0.0),
        }
    };
    let columns: Vec<Vec<f64>> = (0..names.len())
        .map(|j| {
            let h = 1e-6 * theta[j].abs().max(1e-3);
            let (mut up, mut down) = (theta.to_vec(), theta.to_vec());
            up[j] += h;
            down[j] -= h;
            let a = physical(&up).simulate(&time, &r, kp).0;
            let b = physical(&down).simulate(&time, &r, kp).0;
            let mut col: Vec<f64> = a.iter().zip(&b).map(|(x, y)| (x - y) / (2.0 * h)).collect();
            NoiseModel {
                blocks: vec![n],
                ar: vec![ar.to_vec()],
            }
            .whiten(&mut col);
            let col = col[ar.len().min(n)..].to_vec();
            let mean = col.iter().sum::<f64>() / col.len().max(1) as f64;
            col.iter().map(|v| v - mean).collect()
        })
        .collect();
    let p = names.len();
    Mat::from_fn(p, p, |r, c| {
        columns[r].iter().zip(&columns[c]).map(|(a, b)| a * b).sum()
    })
}

/// The inverse of a symmetric positive definite matrix by its Cholesky factor; None when it is
/// not one or a variance comes out non-finite or non-positive.
pub(crate) fn invert(a: &Mat<f64>) -> Option<Mat<f64>> {
    let n = a.nrows();
    let llt = a.llt(faer::Side::Lower).ok()?;
    let inv = llt.solve(Mat::<f64>::identity(n, n));
    (0..n)
        .all(|i| inv[(i, i)].is_finite() && inv[(i, i)] > 0.0)
        .then_some(inv)
}

/// Each parameter's interval of half-width `hw` (on the linear scale) about its value, on the
/// scale the fit draws it ([`Param::of`]: the mass's on the log).
fn intervals(names: &[&str], theta: &[f64], hw: &[f64]) -> BTreeMap<String, [f64; 2]> {
    names
        .iter()
        .zip(theta.iter().zip(hw))
        .map(|(n, (v, h))| (n.to_string(), Param::of(n, *v, *h, 1.0).ci95))
        .collect()
}

fn half_widths(cov: &Mat<f64>) -> Vec<f64> {
    (0..cov.nrows()).map(|i| Z95 * cov[(i, i)].sqrt()).collect()
}
