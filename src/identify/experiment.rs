//! Finding the experiment in a log: choosing signals, the reference (logged or scheduled), the
//! window, the weights of held samples, the saturation check and reference pulses (the height
//! steps of a whole flight are found in `height::segments`).

use super::{Experiment, IdentifyError};
use crate::log::{FlightLog, ReferenceSchedule};
use serde::{Deserialize, Serialize};

/// Which data a fit used, so it can be replayed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataRef {
    pub name: String,
    pub input: String,
    pub output: String,
    pub window: [f64; 2],
    pub samples: usize,
    /// Samples left out because the log repeats the previous value there.
    pub held_samples: usize,
}

/// The reference signal on the log's time grid: a logged column or a schedule.
pub fn reference(
    log: &FlightLog,
    input: &str,
    schedule: Option<&str>,
) -> Result<(Vec<f64>, String), IdentifyError> {
    match schedule {
        Some(text) => {
            let s = ReferenceSchedule::parse(text).map_err(|e| IdentifyError::InvalidOption {
                name: "reference",
                message: e.to_string(),
            })?;
            Ok((s.sample(log.time()), format!("schedule {s}")))
        }
        None => Ok((log.column(input)?.to_vec(), input.to_string())),
    }
}

/// The signals of `log` between `window` (whole log if None), with held output samples weighted
/// out.
pub fn select(
    log: &FlightLog,
    input: &str,
    output: &str,
    schedule: Option<&str>,
    window: Option<[f64; 2]>,
) -> Result<(Experiment, DataRef), IdentifyError> {
    let (u, input_name) = reference(log, input, schedule)?;
    let y = log.column(output)?;
    let held = log.held_mask(output)?;
    let t = log.time();
    let [t0, t1] = window.unwrap_or([t[0], t[t.len() - 1]]);
    if !(t0.is_finite() && t1.is_finite() && t1 > t0) {
        return Err(IdentifyError::InvalidOption {
            name: "window",
            message: format!("need START < END, got {t0},{t1}"),
        });
    }
    let idx: Vec<usize> = (0..t.len()).filter(|&k| t[k] >= t0 && t[k] <= t1).collect();
    // The first sample of a window is a measurement even if it repeats the one before it.
    let weight: Vec<f64> = idx
        .iter()
        .enumerate()
        .map(|(i, &k)| if i > 0 && held[k] { 0.0 } else { 1.0 })
        .collect();
    let exp = Experiment {
        time: idx.iter().map(|&k| t[k]).collect(),
        input: idx.iter().map(|&k| u[k]).collect(),
        output: idx.iter().map(|&k| y[k]).collect(),
        weight,
    };
    let used = exp.used();
    if used < 8 {
        return Err(IdentifyError::TooFewSamples {
            file: log.name().into(),
            found: used,
            needed: 8,
        });
    }
    let data = DataRef {
        name: log.name().into(),
        input: input_name,
        output: output.into(),
        window: [exp.time[0], exp.time[exp.time.len() - 1]],
        samples: exp.time.len(),
        held_samples: exp.time.len() - used,
    };
    Ok((exp, data))
}

/// Times at which a piecewise-constant reference changes, with the size of each change.
pub fn steps(time: &[f64], reference: &[f64]) -> Vec<(f64, f64)> {
    let span = reference
        .iter()
        .fold(0.0_f64, |m, v| m.max(v.abs()))
        .max(1e-9);
    (1..reference.len())
        .filter(|&k| (reference[k] - reference[k - 1]).abs() > 1e-6 * span)
        .map(|k| (time[k], reference[k] - reference[k - 1]))
        .collect()
}

/// A part of a window where the vertical-speed reference kp·(h_ref − h) passes its limit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Saturation {
    pub saturated: bool,
    /// What was checked: a logged speed-reference column, or kp·(h_ref − h).
    pub source: String,
    pub limit_m_s: f64,
    pub peak_speed_reference_m_s: f64,
    /// [start, end] of each interval over the limit, in seconds.
    pub intervals: Vec<[f64; 2]>,
}

/// Checks kp·(h_ref − h) against ±`limit` over an experiment (or a logged speed reference).
pub fn saturation(
    exp: &Experiment,
    kp: f64,
    limit: f64,
    logged_vz_ref: Option<(&str, &[f64])>,
) -> Saturation {
    let (source, v): (String, Vec<f64>) = match logged_vz_ref {
        Some((name, vz)) => (format!("logged {name}"), vz.to_vec()),
        None => {
            let v = exp
                .input
                .iter()
                .zip(&exp.output)
                .map(|(r, h)| kp * (r - h))
                .collect();
            ("kp*(h_ref - h)".into(), v)
        }
    };
    let mut intervals = Vec::new();
    let mut open: Option<f64> = None;
    for (k, &t) in exp.time.iter().enumerate() {
        // A logged reference is clamped at the limit, so reaching it counts as saturating.
        match (v[k].abs() >= limit * (1.0 - 1e-9), open) {
            (true, None) => open = Some(t),
            (false, Some(s)) => {
                intervals.push([s, exp.time[k - 1]]);
                open = None;
            }
            _ => {}
        }
    }
    if let Some(s) = open {
        intervals.push([s, exp.time[exp.time.len() - 1]]);
    }
    Saturation {
        saturated: !intervals.is_empty(),
        source,
        limit_m_s: limit,
        peak_speed_reference_m_s: v.iter().fold(0.0, |m, x| m.max(x.abs())),
        intervals,
    }
}

/// Rectangular pulses of a reference: a change to a level held for at least 0.3 s, then back
/// to the level before it, with at least 1 s without change before the rise and after the
/// fall (so a sampled sinusoid, which changes every sample, has none). (rise, fall) times.
pub fn pulses(time: &[f64], reference: &[f64]) -> Vec<(f64, f64)> {
    let changes: Vec<usize> = (1..reference.len())
        .filter(|&k| reference[k] != reference[k - 1])
        .collect();
    let quiet = |a: f64, b: f64| b - a >= 1.0;
    let mut out = Vec::new();
    for (i, w) in changes.windows(2).enumerate() {
        let (k1, k2) = (w[0], w[1]);
        let before = if i == 0 {
            time[0]
        } else {
            time[changes[i - 1]]
        };
        let after = changes
            .get(i + 2)
            .map_or(time[time.len() - 1], |&k| time[k]);
        let back = reference[k2] == reference[k1 - 1];
        if back && time[k2] - time[k1] >= 0.3 && quiet(before, time[k1]) && quiet(time[k2], after) {
            out.push((time[k1], time[k2]));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pulse_is_found_and_a_sinusoid_is_not() {
        let t: Vec<f64> = (0..2000).map(|k| k as f64 * 0.03).collect();
        let pulse: Vec<f64> = t
            .iter()
            .map(|&t| if (20.0..23.0).contains(&t) { 0.2 } else { 0.0 })
            .collect();
        let p = pulses(&t, &pulse);
        assert_eq!(p.len(), 1);
        assert!(
            (p[0].0 - 20.0).abs() < 0.031 && (p[0].1 - 23.0).abs() < 0.031,
            "{p:?}"
        );
        let sine: Vec<f64> = t.iter().map(|&t| 0.2 * (3.0 * t).sin()).collect();
        assert!(pulses(&t, &sine).is_empty());
        // A step that never comes back is not a pulse.
        let step: Vec<f64> = t
            .iter()
            .map(|&t| if t > 20.0 { 0.2 } else { 0.0 })
            .collect();
        assert!(pulses(&t, &step).is_empty());
    }
}
