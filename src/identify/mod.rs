//! Identification: continuous-time models from sampled flight data, by constrained optimisation.
//!
//! # The problems
//! Every fit has the same two stages, on experiments e = 1..E, each a record of times t_k, an
//! input u_k (the reference) and an output y_k (the measurement), with weights w_k ∈ {0, 1}
//! (0 for samples the log repeats: a held sensor value is not a measurement).
//!
//! 1. **First estimate: bounded linear least squares** (equation error on state-variable-filtered
//!    signals, Young 1981; Garnier & Wang, *Identification of Continuous-time Models from Sampled
//!    Data*, 2008, ch. 4). With F(s) = λⁿ/(s + λ)ⁿ and the filtered derivatives
//!    yᵢ = sⁱF·y, uᵢ = sⁱF·u (computed exactly by ZOH simulation),
//!
//!    minimise Σₖ wₖ (yₙ,ₖ + Σᵢ aᵢ yₙ₋ᵢ,ₖ − Σⱼ bⱼ uₘ₋ⱼ,ₖ)²  over (a, b)
//!    subject to aᵢ ≥ 0 (every denominator coefficient of a stable polynomial is positive; for
//!    n ≤ 2 this is also sufficient), and the structure's own bounds,
//!
//!    solved by Clarabel as a QP (`qp::bounded_least_squares`), for a few λ and, when the delay is
//!    estimated, on a grid of delays; the candidate with the best simulation fit is kept.
//! 2. **Refinement: output error** (what MATLAB's `tfest` and `nlinfit` minimise),
//!
//!    minimise Σₑ Σₖ wₖ (yₖ − ŷₖ(θ))²,  ŷ = y₀ₑ + G(s; θ)·(u − u₀ₑ),  lower ≤ θ ≤ upper,
//!
//!    where the simulation is exact ZOH with an exact (fractional-sample) delay, and y₀ₑ is the
//!    output level the experiment rests at (a fitted nuisance parameter: the initial condition
//!    of a system at rest). It is solved by Levenberg–Marquardt (`lm`) whose every step is a
//!    bounded QP in Clarabel; a θ whose poles leave the left half-plane is refused.
//!
//! # What every result carries
//! Fit % = 100·(1 − ‖y − ŷ‖/‖y − mean(y)‖) on the simulated output (MATLAB's `compare`); the
//! residual RMS; for each parameter a 95 % interval θ ± t₀.₉₇₅(N − p)·se, se from
//! s²(JᵀJ)⁻¹ at the optimum (MATLAB's `nlparci`); derived quantities (mass, kd, ωn, ζ) by the
//! delta method; the status (`converged`, `iteration_limit`, `no_progress`, `failed`); and the method,
//! settings, windows and data names needed to replay it.

pub mod bands;
pub mod budget;
pub mod experiment;
pub mod fit;
pub mod from_meta;
pub mod height;
mod lenient;
pub mod lm;
pub mod noise;
pub mod pitch;
pub mod plan;
pub mod qp;
pub mod sine;
pub mod stats;
pub mod tf_fit;
pub mod validate;

pub use fit::{DelayPlacement, Fit, FitKind, FitSettings, TheorySpec};
pub use height::{fit_height, fit_height_on, HeightFit, HeightOptions, SegmentChoice};
pub use pitch::{
    fit_pitch_sine, fit_pitch_table, fit_pitch_time, FrequencyTable, PitchFit, PitchSineOptions,
    PitchTableOptions, PitchTimeOptions,
};
pub use tf_fit::{fit_tf, fit_tf_on, TfFit, TfOptions};
pub use validate::{validate, ValidateOptions, Validation};

use serde::{Deserialize, Serialize};

/// How a fit ended. Not an error: a fit that stops at its iteration limit is still a result.
/// Written as one word (`converged`, `iteration_limit`, `no_progress`), a failure with its
/// reason after a colon (`failed: ...`), as the results and the `status` column carry it.
#[derive(Debug, Clone, PartialEq)]
pub enum FitStatus {
    Converged,
    IterationLimit,
    /// No step lowers the cost, yet the linearised model says one should: the optimiser is
    /// stuck against the region where the model cannot be simulated.
    NoProgress,
    /// The fit's [budget](budget) ran out first: the estimate is the best so far.
    TimeLimit,
    Failed {
        reason: String,
    },
}

impl FitStatus {
    pub fn as_str(&self) -> &'static str {
        match self {
            FitStatus::Converged => "converged",
            FitStatus::IterationLimit => "iteration_limit",
            FitStatus::NoProgress => "no_progress",
            FitStatus::TimeLimit => "time_limit",
            FitStatus::Failed { .. } => "failed",
        }
    }

    pub fn is_converged(&self) -> bool {
        *self == FitStatus::Converged
    }
}

impl std::fmt::Display for FitStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FitStatus::Failed { reason } => write!(f, "failed: {reason}"),
            other => f.write_str(other.as_str()),
        }
    }
}

impl std::str::FromStr for FitStatus {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "converged" => Ok(Self::Converged),
            "iteration_limit" => Ok(Self::IterationLimit),
            "no_progress" => Ok(Self::NoProgress),
            "time_limit" => Ok(Self::TimeLimit),
            "failed" => Ok(Self::Failed {
                reason: String::new(),
            }),
            _ => match s.strip_prefix("failed: ") {
                Some(reason) => Ok(Self::Failed {
                    reason: reason.to_string(),
                }),
                None => Err(format!(
                    "expected converged, iteration_limit, no_progress, time_limit or failed: REASON, got {s:?}"
                )),
            },
        }
    }
}

impl Serialize for FitStatus {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for FitStatus {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

/// The state of the system at the first sample of a time-domain fit, as MATLAB's
/// `InitialCondition`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InitialCondition {
    /// At rest at the first sample's input: ŷ = y₀ + G·(u − u₀), y₀ fitted per experiment.
    Rest,
    /// At 0 before the log: ŷ = G·u, so a step at the first sample is a step.
    Zero,
    /// The initial state x₀ fitted (n values per experiment): ŷ = C·e^(At)·x₀ + G·u, for
    /// records that start mid-run.
    Estimate,
    /// Each of the three, the one with the lowest AIC of the simulated output kept (rest, then
    /// zero, preferred within 2), and the result says which.
    #[default]
    Auto,
}

impl InitialCondition {
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Rest => "rest",
            Self::Zero => "zero",
            Self::Estimate => "estimate",
            Self::Auto => "auto",
        }
    }
}

impl std::str::FromStr for InitialCondition {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "rest" => Ok(Self::Rest),
            "zero" => Ok(Self::Zero),
            "estimate" => Ok(Self::Estimate),
            "auto" => Ok(Self::Auto),
            _ => Err(format!("expected rest, zero, estimate or auto, got {s:?}")),
        }
    }
}

/// The noise model of a time-domain fit (see [`noise`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum NoiseKind {
    /// An autoregressive noise model, its order by BIC (0, plain output error, when the
    /// residuals are white): intervals that hold on coloured residuals.
    #[default]
    Ar,
    /// White noise: plain output error with `nlparci`'s intervals.
    White,
}

impl std::str::FromStr for NoiseKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "ar" => Ok(Self::Ar),
            "white" => Ok(Self::White),
            _ => Err(format!("expected ar or white, got {s:?}")),
        }
    }
}

/// How a [`Param`]'s 95 % interval is drawn about its value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    /// value ± t·se, as `nlparci`.
    #[default]
    Linear,
    /// value·exp(±t·se/value): the same delta method on log(value), for a quantity positive by
    /// its physics (the mass). The interval stays positive however wide it is (a slow loop over
    /// a short window can leave t·se above the value), and it is the image of the interval of
    /// the log, so it is the same whether the loop is read as m or as kp/m; to first order in
    /// se/value it is the linear one.
    Log,
}

impl Scale {
    fn is_linear(&self) -> bool {
        *self == Scale::Linear
    }
}

/// One estimated quantity with its 95 % interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Param {
    pub name: String,
    pub value: f64,
    pub ci95: [f64; 2],
    pub std_error: f64,
    /// How `ci95` is drawn (absent: linear).
    #[serde(default, skip_serializing_if = "Scale::is_linear")]
    pub scale: Scale,
}

impl Param {
    /// True for a nuisance parameter: an experiment's rest level (`h0[e]`, `y0[e]`) or initial
    /// state (`x0[e][i]`), which the model's dynamics do not depend on.
    pub fn is_nuisance(&self) -> bool {
        ["h0[", "v0[", "y0[", "x0["]
            .iter()
            .any(|p| self.name.starts_with(p))
    }

    /// A value with its standard error; the 95 % interval is value ± t·se, t the 0.975
    /// quantile of Student's t for the fit's degrees of freedom (as `nlparci`).
    pub fn new(name: &str, value: f64, std_error: f64, t: f64) -> Self {
        Self::on(Scale::Linear, name, value, std_error, t)
    }

    /// A quantity positive by its physics, its interval on the log scale ([`Scale::Log`]);
    /// the linear one where the value is not positive and finite (a bound's 0, a failed fit).
    pub fn positive(name: &str, value: f64, std_error: f64, t: f64) -> Self {
        Self::on(Scale::Log, name, value, std_error, t)
    }

    fn on(scale: Scale, name: &str, value: f64, std_error: f64, t: f64) -> Self {
        let half_width = t * std_error;
        let scale = if value > 0.0 && value.is_finite() {
            scale
        } else {
            Scale::Linear
        };
        let ci95 = match scale {
            Scale::Linear => [value - half_width, value + half_width],
            Scale::Log => {
                let r = (half_width / value).exp();
                [value / r, value * r]
            }
        };
        Self {
            name: name.into(),
            value,
            ci95,
            std_error,
            scale,
        }
    }

    /// A quantity as the fits name it, on the scale its physics asks for: the mass
    /// (`mass_kg`, positive) on the log ([`Self::positive`]), every other linear.
    pub fn of(name: &str, value: f64, std_error: f64, t: f64) -> Self {
        let scale = if name == "mass_kg" {
            Scale::Log
        } else {
            Scale::Linear
        };
        Self::on(scale, name, value, std_error, t)
    }

    /// The same quantity with another standard error and multiplier, on its own scale.
    pub fn with_error(&self, std_error: f64, t: f64) -> Self {
        Self::on(self.scale, &self.name, self.value, std_error, t)
    }

    /// The multiplier of its interval, the t it was made with: (upper − value)/se on the
    /// linear scale, value·ln(upper/value)/se on the log (not finite for a standard error of
    /// 0).
    pub fn t(&self) -> f64 {
        match self.scale {
            Scale::Linear => (self.ci95[1] - self.value) / self.std_error,
            Scale::Log => self.value * (self.ci95[1] / self.value).ln() / self.std_error,
        }
    }
}

/// Signals of one experiment, ready to fit: times, input, output and weights of equal length.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    pub time: Vec<f64>,
    pub input: Vec<f64>,
    pub output: Vec<f64>,
    pub weight: Vec<f64>,
}

impl Experiment {
    /// Number of samples that count (non-zero weight).
    pub fn used(&self) -> usize {
        self.weight.iter().filter(|&&w| w > 0.0).count()
    }

    /// The median sample time.
    pub fn sample_time(&self) -> f64 {
        let mut d: Vec<f64> = self.time.windows(2).map(|w| w[1] - w[0]).collect();
        if d.is_empty() {
            return f64::NAN;
        }
        // The element a sort would put in the middle, found without sorting.
        let mid = d.len() / 2;
        *d.select_nth_unstable_by(mid, f64::total_cmp).1
    }
}

/// What keeps a fit from being attempted: bad data or options, located.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
    #[error("invalid option {name}: {message}")]
    InvalidOption { name: &'static str, message: String },
    #[error("{file}: {message}")]
    NoExperiment { file: String, message: String },
    #[error("{file}: too few samples to fit ({found} used, {needed} needed)")]
    TooFewSamples {
        file: String,
        found: usize,
        needed: usize,
    },
    #[error("{file}: frequency {omega} rad/s is above the Nyquist limit {nyquist:.3} rad/s of the sample time")]
    AboveNyquist {
        file: String,
        omega: f64,
        nyquist: f64,
    },
    #[error("{file}, row {row}, column {column}: {message}")]
    Table {
        file: String,
        row: usize,
        column: String,
        message: String,
    },
}

impl IdentifyError {
    /// A stable machine-readable code for the HTTP layer.
    pub fn code(&self) -> &'static str {
        match self {
            IdentifyError::Log(e) => e.code(),
            IdentifyError::InvalidOption { .. } => "invalid_option",
            IdentifyError::NoExperiment { .. } => "no_experiment",
            IdentifyError::TooFewSamples { .. } => "too_few_samples",
            IdentifyError::AboveNyquist { .. } => "above_nyquist",
            IdentifyError::Table { .. } => "bad_table",
        }
    }
}

/// The warnings of a fit that explains nothing: its fit % at or below 0 (no better than the
/// mean of the output), or a zero gain.
pub fn explains_nothing(fit_percent: f64, has_gain: bool) -> Vec<String> {
    let mut w = Vec::new();
    if !has_gain {
        w.push("the fitted gain is zero: the model does not respond to the input; check the input and output columns, the window, and the initial state (a step at the very first sample needs --initial zero or estimate)".to_string());
    }
    if !(fit_percent > 0.0) {
        w.push(format!(
            "fit {fit_percent:.1} %: the model explains no more than the mean of the output; the window, the columns or the initial state are likely wrong"
        ));
    }
    w
}

/// The longest fixed delay accepted: far beyond any radio link, short of absurd allocations.
pub const MAX_DELAY_S: f64 = 10.0;

/// How the delay is treated: fitted, absent, or fixed at a number of seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum DelayOption {
    #[default]
    Estimate,
    None,
    Fixed(f64),
}

impl std::str::FromStr for DelayOption {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "estimate" => Ok(Self::Estimate),
            "none" | "0" => Ok(Self::None),
            v => match v.parse::<f64>() {
                Ok(x) if x.is_finite() && x >= 0.0 => Ok(Self::Fixed(x)),
                _ => Err(format!(
                    "expected estimate, none or a delay in seconds >= 0, got {v:?}"
                )),
            },
        }
    }
}

impl std::fmt::Display for DelayOption {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Estimate => f.write_str("estimate"),
            Self::None => f.write_str("none"),
            Self::Fixed(x) => write!(f, "{x}"),
        }
    }
}

impl Serialize for DelayOption {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::Fixed(x) => s.serialize_f64(*x),
            other => s.serialize_str(&other.to_string()),
        }
    }
}

impl<'de> Deserialize<'de> for DelayOption {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match serde_json::Value::deserialize(d)? {
            // The same check as the string form: a number is a delay in seconds >= 0.
            serde_json::Value::Number(n) => n.to_string().parse().map_err(serde::de::Error::custom),
            serde_json::Value::String(s) => s.parse().map_err(serde::de::Error::custom),
            serde_json::Value::Null => Ok(Self::Estimate),
            other => Err(serde::de::Error::custom(format!(
                "delay: expected a string or a number, got {other}"
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_positive_quantity_s_interval_is_the_image_of_its_log_s() {
        // m = 0.5 kg, se 0.073, t 12.7 (a level barely read): linear 0.5 ± 0.927 crosses 0.
        let lin = Param::new("mass_kg", 0.5, 0.073, 12.7);
        assert!(lin.ci95[0] < 0.0);
        let p = Param::positive("mass_kg", 0.5, 0.073, 12.7);
        assert_eq!(p.scale, Scale::Log);
        // ln m ± t·se/m, mapped back: positive, and geometric about the value.
        let x: f64 = 12.7 * 0.073 / 0.5;
        assert!((p.ci95[0] - 0.5 * (-x).exp()).abs() < 1e-15);
        assert!((p.ci95[1] - 0.5 * x.exp()).abs() < 1e-14);
        assert!((p.ci95[0] * p.ci95[1] - 0.25).abs() < 1e-14);
        assert!(p.ci95[0] > 0.0);
        // The multiplier it was made with, on either scale.
        assert!((p.t() - 12.7).abs() < 1e-12);
        assert!((lin.t() - 12.7).abs() < 1e-12);
        // Another error keeps the scale.
        let w = p.with_error(0.01, 2.0);
        assert_eq!(w.scale, Scale::Log);
        assert!((w.t() - 2.0).abs() < 1e-12);
        // To first order in se/m the two agree: at se/m = 1e-4 within (t·se/m)²/2 of the value.
        let (a, b) = (
            Param::positive("m", 0.42, 0.42e-4, 1.96),
            Param::new("m", 0.42, 0.42e-4, 1.96),
        );
        for i in 0..2 {
            assert!((a.ci95[i] - b.ci95[i]).abs() <= 0.42 * (1.96e-4f64).powi(2));
        }
        // No log of a value that is not positive: the linear interval.
        assert_eq!(Param::positive("m", 0.0, 0.1, 2.0).scale, Scale::Linear);
        assert_eq!(
            Param::positive("m", f64::NAN, 0.1, 2.0).scale,
            Scale::Linear
        );
    }

    #[test]
    fn the_scale_is_written_only_where_it_is_not_linear() {
        let lin = serde_json::to_value(Param::new("kd", 0.3, 0.01, 2.0)).unwrap();
        assert!(lin.get("scale").is_none(), "{lin}");
        let log = Param::positive("mass_kg", 0.42, 0.01, 2.0);
        let v = serde_json::to_value(&log).unwrap();
        assert_eq!(v["scale"], "log");
        assert_eq!(serde_json::from_value::<Param>(v).unwrap(), log);
        // A parameter stored before scales were written reads as linear.
        let old: Param = serde_json::from_value(
            serde_json::json!({"name": "kd", "value": 0.3, "ci95": [0.28, 0.32], "std_error": 0.01}),
        )
        .unwrap();
        assert_eq!(old.scale, Scale::Linear);
    }
}
