//! Step-response metrics: rise time, overshoot, settling time, steady-state value.

use serde::{Deserialize, Serialize};

/// What MATLAB's `stepinfo` reports, for a response that starts at `initial` and settles at
/// `steady_state`. Rise time is 10 % → 90 % of the change; settling time is the last time the
/// response is outside ±`settling_band` (default 2 %) of the change around `steady_state`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepInfo {
    pub initial: f64,
    pub steady_state: f64,
    /// None when the response never crosses 90 % of the change.
    pub rise_time: Option<f64>,
    /// None when the response never enters the settling band for good.
    pub settling_time: Option<f64>,
    /// Peak excursion past `steady_state`, as a percentage of the change (0 if none).
    pub overshoot_percent: f64,
    pub peak: f64,
    pub peak_time: f64,
}

/// A horizon that shows a step response settle: seven time constants of the slowest pole past
/// the delay, within [1 s, 600 s] (10 s past the delay without a decaying pole).
pub fn settling_horizon(tf: &crate::model::TransferFunction) -> f64 {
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

/// Metrics of a sampled step response. `steady_state` defaults to the last sample (pass the DC
/// gain times the step when it is known); times are relative to `time[0]`. Crossing times are
/// interpolated linearly between samples. `None` when there are fewer than 2 samples or the
/// response does not change.
pub fn step_info(
    time: &[f64],
    y: &[f64],
    steady_state: Option<f64>,
    settling_band: f64,
) -> Option<StepInfo> {
    if time.len() < 2 || time.len() != y.len() {
        return None;
    }
    let t0 = time[0];
    let initial = y[0];
    let fin = steady_state.unwrap_or(y[y.len() - 1]);
    let change = fin - initial;
    if change == 0.0 || !change.is_finite() {
        return None;
    }
    // Work on the normalised response r = (y − y0)/change, which rises from 0 to 1.
    let r: Vec<f64> = y.iter().map(|v| (v - initial) / change).collect();
    let cross = |level: f64| {
        (1..r.len()).find(|&k| r[k] >= level).map(|k| {
            let (a, b) = (r[k - 1], r[k]);
            let frac = if b == a { 0.0 } else { (level - a) / (b - a) };
            time[k - 1] + frac.clamp(0.0, 1.0) * (time[k] - time[k - 1]) - t0
        })
    };
    let rise_time = match (cross(0.1), cross(0.9)) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    let (kpk, rpk) = r
        .iter()
        .enumerate()
        .fold((0, f64::MIN), |m, (k, &v)| if v > m.1 { (k, v) } else { m });
    let outside = r.iter().rposition(|v| (v - 1.0).abs() > settling_band);
    let settling_time = match outside {
        None => Some(0.0),
        Some(k) if k + 1 < r.len() => Some(time[k + 1] - t0),
        Some(_) => None,
    };
    Some(StepInfo {
        initial,
        steady_state: fin,
        rise_time,
        settling_time,
        overshoot_percent: 100.0 * (rpk - 1.0).max(0.0),
        peak: y[kpk],
        peak_time: time[kpk] - t0,
    })
}
