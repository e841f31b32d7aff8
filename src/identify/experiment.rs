//! Finding the experiment in a log: choosing signals, the reference (logged or scheduled), the
//! window, the weights of held samples, the saturation check and reference pulses (the height
//! steps of a whole flight are found in `height::segments`).

use super::{Experiment, IdentifyError};
use crate::log::{FlightLog, LogError, ReferenceSchedule};
use serde::{Deserialize, Serialize};

/// The input of an experiment: a logged column, or a reference schedule sampled on the log's
/// times. Written as the column's name or `schedule value@time,...`, as [`DataRef`] records it.
#[derive(Debug, Clone, PartialEq)]
pub enum InputSignal {
    Column(String),
    Schedule(ReferenceSchedule),
}

impl InputSignal {
    /// A column, or the schedule when there is one (a schedule is given when the reference
    /// is not logged).
    pub fn new(column: &str, schedule: Option<&ReferenceSchedule>) -> InputSignal {
        match schedule {
            Some(s) => InputSignal::Schedule(s.clone()),
            None => InputSignal::Column(column.to_string()),
        }
    }

    /// The signal on the log's time grid.
    pub fn sample(&self, log: &FlightLog) -> Result<Vec<f64>, LogError> {
        match self {
            InputSignal::Column(c) => Ok(log.column(c)?.to_vec()),
            InputSignal::Schedule(s) => Ok(s.sample(log.time())),
        }
    }

    pub fn column(&self) -> Option<&str> {
        match self {
            InputSignal::Column(c) => Some(c),
            InputSignal::Schedule(_) => None,
        }
    }
}

impl std::fmt::Display for InputSignal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            InputSignal::Column(c) => f.write_str(c),
            InputSignal::Schedule(s) => write!(f, "schedule {s}"),
        }
    }
}

impl std::str::FromStr for InputSignal {
    type Err = crate::log::ScheduleError;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text.strip_prefix("schedule ") {
            Some(s) => Ok(InputSignal::Schedule(ReferenceSchedule::parse(s)?)),
            None => Ok(InputSignal::Column(text.to_string())),
        }
    }
}

impl Serialize for InputSignal {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for InputSignal {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

/// Which signals of a log make an experiment: the input, the output column, the window (the
/// whole log when none). What the fits, the simulations on a log, the comparisons and the
/// dashboard's plots all read a log through.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    pub input: InputSignal,
    pub output: String,
    pub window: Option<[f64; 2]>,
}

/// A log's signals over a selection's window, every sample (none weighted out).
#[derive(Debug, Clone, PartialEq)]
pub struct Signals {
    pub time: Vec<f64>,
    pub input: Vec<f64>,
    pub output: Vec<f64>,
}

impl Selection {
    /// The selection a fit made on experiment `e` of its data.
    pub fn of(data: &DataRef) -> Selection {
        Selection {
            input: data.input.clone(),
            output: data.output.clone(),
            window: Some(data.window),
        }
    }

    /// The samples of the window, inputs and outputs as logged; a window that holds no sample
    /// or does not lie in the log is the log's error.
    pub fn signals(&self, log: &FlightLog) -> Result<Signals, LogError> {
        let part = match self.window {
            Some([t0, t1]) => log.window(t0, t1)?,
            None => log.clone(),
        };
        Ok(Signals {
            input: self.input.sample(&part)?,
            output: part.column(&self.output)?.to_vec(),
            time: part.time().to_vec(),
        })
    }

    /// The experiment a fit runs on: the signals in the window, held output samples weighted
    /// out, and the record of what was used.
    pub fn experiment(&self, log: &FlightLog) -> Result<(Experiment, DataRef), IdentifyError> {
        let u = self.input.sample(log)?;
        let y = log.column(&self.output)?;
        let held = log.held_mask(&self.output)?;
        let t = log.time();
        let [t0, t1] = self.window.unwrap_or([t[0], t[t.len() - 1]]);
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
            input: self.input.clone(),
            output: self.output.clone(),
            window: [exp.time[0], exp.time[exp.time.len() - 1]],
            samples: exp.time.len(),
            held_samples: exp.time.len() - used,
        };
        Ok((exp, data))
    }
}

/// Which data a fit used, so it can be replayed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataRef {
    pub name: String,
    pub input: InputSignal,
    pub output: String,
    pub window: [f64; 2],
    pub samples: usize,
    /// Samples left out because the log repeats the previous value there.
    pub held_samples: usize,
}

/// The signals of `log` between `window` (whole log if None), with held output samples weighted
/// out: [`Selection::experiment`] of the input column, or of the schedule when one is given.
pub fn select(
    log: &FlightLog,
    input: &str,
    output: &str,
    schedule: Option<&ReferenceSchedule>,
    window: Option<[f64; 2]>,
) -> Result<(Experiment, DataRef), IdentifyError> {
    Selection {
        input: InputSignal::new(input, schedule),
        output: output.to_string(),
        window,
    }
    .experiment(log)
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
