//! The pitch model from time responses (2 poles, 1 zero, a dead time).

use super::*;
use crate::identify::{experiment, InitialCondition, NoiseKind};

/// Options of `quadid fit pitch-time`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PitchTimeOptions {
    pub time: String,
    pub input: String,
    pub output: String,
    pub window: Option<[f64; 2]>,
    pub delay: DelayOption,
    pub noise: NoiseKind,
    pub initial: InitialCondition,
    pub max_iterations: usize,
}

impl Default for PitchTimeOptions {
    fn default() -> Self {
        Self {
            time: "t".into(),
            input: "theta_ref".into(),
            output: "theta".into(),
            window: None,
            delay: DelayOption::Estimate,
            noise: NoiseKind::Ar,
            initial: InitialCondition::Auto,
            max_iterations: 100,
        }
    }
}

/// `quadid fit pitch-time`: 2 poles and 1 zero (and a dead time) from one or several time
/// responses. Several logs are "concatenated" as the report's section 4.4 does, but each as its
/// own experiment from its own rest, so no artificial jump enters the fit. Without a window,
/// every reference pulse found in a log (eq 50's kind) is an experiment of its own; a log
/// without one is used whole.
pub fn fit_pitch_time(logs: &[FlightLog], opts: &PitchTimeOptions) -> Result<TfFit, IdentifyError> {
    let tf_opts = TfOptions {
        input: opts.input.clone(),
        output: opts.output.clone(),
        time: opts.time.clone(),
        poles: 2,
        zeros: 1,
        delay: opts.delay,
        window: opts.window,
        reference: None,
        joint: true,
        noise: opts.noise,
        initial: opts.initial,
        max_iterations: opts.max_iterations,
    };
    let experiments = match opts.window {
        Some(_) => logs.to_vec(),
        None => pulse_windows(logs, &opts.input)?,
    };
    let mut fits = tf_fit::fit_tf(&experiments, &tf_opts)?;
    let mut fit = fits.pop().ok_or_else(|| IdentifyError::InvalidOption {
        name: "logs",
        message: "no log given".into(),
    })?;
    fit.kind = FitKind::PitchTime;
    Ok(fit)
}

/// Each log cut to its pulses (from 2 s before each to 5 s or two widths after it, at most to
/// the next one), or whole when it has none.
fn pulse_windows(logs: &[FlightLog], input: &str) -> Result<Vec<FlightLog>, IdentifyError> {
    let mut out = Vec::new();
    for log in logs {
        let (t, r) = (log.time(), log.column(input)?);
        let found = experiment::pulses(t, r);
        if found.is_empty() {
            out.push(log.clone());
            continue;
        }
        for (i, &(rise, fall)) in found.iter().enumerate() {
            let next = found.get(i + 1).map_or(f64::INFINITY, |p| p.0 - 2.0);
            let end = (fall + (2.0 * (fall - rise)).max(5.0))
                .min(next)
                .min(t[t.len() - 1]);
            out.push(log.window((rise - 2.0).max(t[0]), end)?);
        }
    }
    Ok(out)
}
