//! The pitch model from time responses (2 poles, 1 zero, a dead time).

use super::*;

/// Options of `quadid fit pitch-time`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PitchTimeOptions {
    pub time: String,
    pub input: String,
    pub output: String,
    pub window: Option<[f64; 2]>,
    pub delay: DelayOption,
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
            max_iterations: 100,
        }
    }
}

/// `quadid fit pitch-time`: 2 poles and 1 zero (and a dead time) from one or several time
/// responses. Several logs are "concatenated" as the report's section 4.4 does, but each as its
/// own experiment from its own rest, so no artificial jump enters the fit.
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
        max_iterations: opts.max_iterations,
    };
    let mut fits = tf_fit::fit_tf(logs, &tf_opts)?;
    let mut fit = fits.pop().ok_or_else(|| IdentifyError::InvalidOption {
        name: "logs",
        message: "no log given".into(),
    })?;
    fit.kind = "pitch-time";
    Ok(fit)
}
