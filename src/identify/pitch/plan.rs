//! The next pitch test: which sinusoid, at which frequency and amplitude, would shrink a
//! frequency-fitted pitch model's intervals most, inside the attitude limit and below Nyquist.
//!
//! A sinusoid test at ω with reference amplitude A, read over N samples after the loop's
//! transient, gives one more frequency point whose ratio has standard deviation
//! σ_r = σ_y·√(2/N)/A (the least-squares sine fit's in-phase and quadrature errors for white
//! output noise σ_y), σ_y the median sine-fit residual of the model's own readings. The point
//! enters the fit as the model's own points do (the same residuals: complex or magnitude, the
//! held input's exact response at the tests' sample time, each weighted by 1/σ of its ratio), so
//! the information of the combined data is I = Jᵀ J over the own points and the new one
//! (central-difference sensitivities at the present estimates). The fit's standard errors are
//! s·√diag(I_own⁻¹) with s² its residual variance (the median ratio over the parameters gives s²
//! back), and after the test the predicted 95 % half-widths are t(ν + 2)·s·√diag((I_own +
//! I_new)⁻¹), ν the fit's degrees of freedom (2 residuals a point; 1 for magnitude fits). The
//! amplitude is the largest that keeps both the reference and the predicted response inside the
//! attitude limit, since the information grows with A². Candidates are ranked by the geometric
//! mean of their predicted half-widths over the present ones: every parameter counts alike,
//! whatever its units. A linearised, local prediction; s² rests on ν degrees of freedom, so a fit
//! of few points predicts loosely (README).

use super::{FreqPoint, FreqProblem, ModelResponse, PitchFit};
use crate::identify::lm::{self, Residuals};
use crate::identify::plan::{invert, round};
use crate::identify::stats::t_quantile_975;
use crate::identify::{DelayOption, IdentifyError};
use crate::model::pitch::PitchModel;
use faer::Mat;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The limits and candidates of a pitch plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PitchPlanOptions {
    /// Candidate frequencies, rad/s (default: 12 from 0.5 to 20 rad/s, log-spaced); those at or
    /// above 0.8 of the Nyquist limit π/dt are left out.
    pub frequencies: Vec<f64>,
    /// The attitude limit, rad: neither the reference nor the predicted response may pass it.
    pub max_angle_rad: f64,
    /// The length of the test, s.
    pub duration_s: f64,
}

impl Default for PitchPlanOptions {
    fn default() -> Self {
        Self {
            frequencies: (0..12)
                .map(|i| 0.5 * 40f64.powf(i as f64 / 11.0))
                .map(|w| (w * 1e3).round() / 1e3)
                .collect(),
            max_angle_rad: 0.3,
            duration_s: 20.0,
        }
    }
}

/// One proposed test and what it is predicted to give.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PitchProposal {
    /// rad/s (one sinusoid per test, as the lab flies them).
    pub frequencies: Vec<f64>,
    /// Reference amplitudes, rad.
    pub amplitudes: Vec<f64>,
    /// The reference to fly at the tests' sample time, `value@time,...` (held between samples,
    /// as the drone holds it), ending at 0.
    pub schedule: String,
    /// The predicted 95 % intervals after this test with the data so far.
    pub predicted_ci95: BTreeMap<String, [f64; 2]>,
    /// The geometric mean over the parameters of the predicted half-width over the present.
    pub shrink: f64,
}

/// The tests that would shrink the intervals most, best first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PitchPlan {
    pub present_ci95: BTreeMap<String, [f64; 2]>,
    pub experiments: Vec<PitchProposal>,
    pub method: String,
}

/// Plans the next sinusoid test of a pitch-sine model (see the module's docs).
pub fn plan_pitch(f: &PitchFit, opts: &PitchPlanOptions) -> Result<PitchPlan, IdentifyError> {
    let bad = |m: String| IdentifyError::InvalidOption {
        name: "plan",
        message: m,
    };
    check(opts).map_err(bad)?;
    if f.readings.is_empty() {
        return Err(bad(
            "planning a pitch test needs the noise of the model's own sine readings: fit the sinusoid logs with pitch-sine (a table carries no noise)".into(),
        ));
    }
    let names: Vec<&str> = f.params.iter().map(|p| p.name.as_str()).collect();
    let theta: Vec<f64> = f.params.iter().map(|p| p.value).collect();
    let delay = if names.contains(&"delay_s") {
        DelayOption::Estimate
    } else {
        DelayOption::Fixed(f.delay_s)
    };
    let complex = f.readings.len() == f.points.len()
        && f.points.iter().all(|p| p.phase.is_some())
        && f.fit != super::FreqFitKind::Magnitude;
    let dt = median(
        f.readings
            .iter()
            .filter(|r| r.samples > 1)
            .map(|r| (r.window[1] - r.window[0]) / (r.samples - 1) as f64),
    )
    .ok_or_else(|| bad("the readings give no sample time".into()))?;
    // The model's own points, as its fit read them.
    let own: Vec<FreqPoint> = f
        .readings
        .iter()
        .map(|r| FreqPoint {
            w: r.w,
            ref_amp: r.ref_amp,
            meas_amp: r.meas_amp,
            phase: Some(r.phase),
            sample_time: Some(dt),
        })
        .collect();
    let own_weights: Vec<f64> = f.readings.iter().map(|r| 1.0 / r.ratio_std).collect();
    if own_weights.iter().any(|w| !(w.is_finite() && *w > 0.0)) {
        return Err(bad("a reading has no finite ratio noise".into()));
    }
    let info_of = |points: &[FreqPoint], weights: Vec<f64>| {
        let problem = FreqProblem {
            points,
            weights,
            complex,
            delay,
        };
        information(&problem, &theta)
    };
    let own_info = info_of(&own, own_weights)
        .ok_or_else(|| bad("the model's response cannot be evaluated at its own points".into()))?;
    let own_inv = invert(&own_info)
        .ok_or_else(|| bad("the model's own points do not determine its parameters".into()))?;
    let p = names.len();
    // The t quantiles of the fit now and after the test: one point more is two residuals
    // (complex) or one (magnitude).
    let per_point = if complex { 2 } else { 1 };
    let dof = (own.len() * per_point).saturating_sub(p);
    let t_after = t_quantile_975(dof + per_point);
    // The noise scale: the fit's standard errors are s·√diag(I⁻¹) of these same weighted
    // residuals, s² the fit's residual variance; the plan keeps it, so the present intervals
    // are the model's own and the predicted ones are on the same footing.
    let s2 = median(
        f.params
            .iter()
            .enumerate()
            .map(|(i, q)| q.std_error.powi(2) / own_inv[(i, i)]),
    )
    .filter(|s| s.is_finite() && *s > 0.0)
    .ok_or_else(|| bad("the noise scale could not be found from the fit's errors".into()))?;
    let present: Vec<f64> = f
        .params
        .iter()
        .map(|q| (q.ci95[1] - q.ci95[0]) / 2.0)
        .collect();
    // The noise of a reading, and the transient its fit skipped.
    let sigma_y = median(f.readings.iter().map(|r| r.rms_residual))
        .ok_or_else(|| bad("no reading residuals".into()))?;
    let settle = median(f.readings.iter().map(|r| r.settle_s)).unwrap_or(0.0);
    let samples = ((opts.duration_s - settle) / dt).floor();
    if samples < 10.0 {
        return Err(bad(format!(
            "duration_s: {} s leaves fewer than 10 samples after the {settle:.2} s the readings skip as transient",
            opts.duration_s
        )));
    }
    let model = PitchModel {
        k: f.k,
        a: f.a,
        wn: f.wn,
        zeta: f.zeta,
        delay: f.delay_s,
    };
    let nyquist = std::f64::consts::PI / dt;
    let mut experiments = Vec::new();
    for &w in opts.frequencies.iter().filter(|w| **w < 0.8 * nyquist) {
        let probe = FreqPoint {
            w,
            ref_amp: 1.0,
            meas_amp: 1.0,
            phase: Some(0.0),
            sample_time: Some(dt),
        };
        let Some(response) = ModelResponse::new(&model, std::slice::from_ref(&probe)) else {
            continue;
        };
        let h = response.at(&probe);
        let gain = h.norm();
        let amp = opts.max_angle_rad / gain.max(1.0);
        let point = FreqPoint {
            w,
            ref_amp: amp,
            meas_amp: gain * amp,
            phase: Some(h.arg()),
            sample_time: Some(dt),
        };
        let ratio_std = sigma_y * (2.0 / samples).sqrt() / amp;
        let Some(info) = info_of(std::slice::from_ref(&point), vec![1.0 / ratio_std]) else {
            continue;
        };
        let post = Mat::from_fn(p, p, |r, c| own_info[(r, c)] + info[(r, c)]);
        let Some(after) = invert(&post) else { continue };
        let hw: Vec<f64> = (0..p)
            .map(|i| t_after * (s2 * after[(i, i)]).max(0.0).sqrt())
            .collect();
        let shrink = (hw
            .iter()
            .zip(&present)
            .map(|(a, b)| (a / b).ln())
            .sum::<f64>()
            / p as f64)
            .exp();
        experiments.push(PitchProposal {
            frequencies: vec![w],
            amplitudes: vec![round(amp)],
            schedule: schedule(w, round(amp), dt, opts.duration_s),
            predicted_ci95: interval_map(&names, &theta, &hw),
            shrink,
        });
    }
    if experiments.is_empty() {
        return Err(bad(format!(
            "no candidate frequency lies below 0.8 of the Nyquist limit ({:.2} rad/s at dt = {dt} s)",
            0.8 * nyquist
        )));
    }
    experiments.sort_by(|a, b| a.shrink.total_cmp(&b.shrink));
    Ok(PitchPlan {
        present_ci95: f
            .params
            .iter()
            .map(|q| (q.name.clone(), q.ci95))
            .collect(),
        experiments,
        method: format!(
            "Fisher information of the model's own points and one more (the fit's own residuals: {}, the held input's exact response at dt = {dt} s, each weighted by its ratio noise: the readings' own, and sigma_y sqrt(2/N)/A with sigma_y = {sigma_y:.3e} rad for the new one); half-widths t(dof after)*s*sqrt(diag I^-1) with s^2 the fit's own residual variance; amplitude the largest inside the attitude limit {} rad; ranked by the geometric mean of the predicted half-widths over the present ones",
            if complex { "complex" } else { "magnitude" },
            opts.max_angle_rad
        ),
    })
}

/// The limits a plan is asked within, checked before anything is computed: the message
/// names the option.
pub fn check(o: &PitchPlanOptions) -> Result<(), String> {
    if o.frequencies.is_empty() || o.frequencies.len() > 50 {
        return Err(format!(
            "frequencies: give 1 to 50, got {}",
            o.frequencies.len()
        ));
    }
    if let Some(w) = o
        .frequencies
        .iter()
        .find(|w| !(w.is_finite() && **w > 0.0 && **w <= 1000.0))
    {
        return Err(format!(
            "frequencies: each must be in (0, 1000] rad/s, got {w}"
        ));
    }
    if !(o.max_angle_rad.is_finite() && o.max_angle_rad > 0.0 && o.max_angle_rad <= 1.0) {
        return Err(format!(
            "max_angle_rad: must be in (0, 1] rad, got {}",
            o.max_angle_rad
        ));
    }
    if !(o.duration_s.is_finite() && o.duration_s > 0.0 && o.duration_s <= 120.0) {
        return Err(format!(
            "duration_s: must be in (0, 120] s, got {}",
            o.duration_s
        ));
    }
    Ok(())
}

/// A·sin(ωt) sampled every dt for `duration` s, then 0.
fn schedule(w: f64, amp: f64, dt: f64, duration: f64) -> String {
    let n = (duration / dt).round() as usize;
    let mut parts: Vec<String> = (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            format!("{}@{}", round(amp * (w * t).sin()), round(t))
        })
        .collect();
    parts.push(format!("0@{}", round(n as f64 * dt)));
    parts.join(",")
}

fn median(values: impl Iterator<Item = f64>) -> Option<f64> {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

fn interval_map(names: &[&str], theta: &[f64], hw: &[f64]) -> BTreeMap<String, [f64; 2]> {
    names
        .iter()
        .zip(theta.iter().zip(hw))
        .map(|(n, (v, h))| (n.to_string(), [v - h, v + h]))
        .collect()
}

/// JᵀJ of the problem's residuals at θ (central differences, no bounds).
fn information(problem: &FreqProblem, theta: &[f64]) -> Option<Mat<f64>> {
    let mut r = vec![0.0; problem.len()];
    if !problem.eval(theta, &mut r) {
        return None;
    }
    let p = theta.len();
    let (lo, hi) = (vec![f64::NEG_INFINITY; p], vec![f64::INFINITY; p]);
    let j = lm::jacobian(problem, theta, &r, &lo, &hi);
    Some(j.transpose() * &j)
}
