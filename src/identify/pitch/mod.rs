//! Pitch identification (the report's section 4): G(s) = k(s + a)/(s² + 2ζωn s + ωn²), with
//! an optional dead time, from sinusoidal tests, from a table of amplitudes, or from time
//! responses.
//!
//! Frequency fits, on points (ωᵢ, Hᵢ) with Hᵢ = (meas/ref)·e^(jφᵢ):
//! - first estimate by bounded linear least squares (Clarabel). Magnitudes only:
//!   Mᵢ²|D(jωᵢ)|² = |N(jωᵢ)|² is linear in c1 = 4ζ²ωn² − 2ωn², c0 = ωn⁴, p1 = k², p0 = k²a²:
//!   minimise Σ (Mᵢ²ωᵢ⁴ + c1 Mᵢ²ωᵢ² + c0 Mᵢ² − p1 ωᵢ² − p0)² with c0, p1, p0 ≥ 0.
//!   With phase (Levy's method): N(jω) − H·D(jω) = 0 is linear in (k, k·a, 2ζωn, ωn²), with
//!   2ζωn, ωn² ≥ 0, on H·e^(jωT) over a grid of delays T.
//! - refinement by bounded Levenberg–Marquardt on |G(jωᵢ)| − Mᵢ (as the report's nlinfit on its
//!   eq 49) or on the real and imaginary parts of G(jωᵢ)e^(−jωᵢT) − Hᵢ.
//!
//! Magnitudes cannot tell a zero at −a from one at +a (eq 49 holds a²): a magnitude-only fit
//! reports a ≥ 0 and says the sign is ambiguous. With phase, the sign is fitted. A complex fit
//! that ignores a dead time pushes the zero into the right half-plane to imitate the delay's
//! phase lag, so with phase the delay is estimated by default.
//!
//! Sine points (`sine_points`) are the sampled response's sine fit over the sampled
//! reference's, and are compared with the exact discrete-time response of the held input,
//! H(e^(jω·dt)) of the zero-order-hold discretisation with its fractional delay
//! (`sine::HeldResponse`), not with G(jω): nothing of the held reference's harmonics (at
//! 2π/dt ± ω, which fold back onto ω in the samples; against G(jω) with the hold's sinc
//! correction they bias the report's loop with a 0.1 s delay, at dt = 0.03 s, by 0.2 % at
//! 10 rad/s and 1 % at 20 rad/s) is left as bias: noise-free, a point and H agree to 2e-4. Tables are compared
//! with G(jω) unless they say they were sampled (`sampled` with `sample_time`). Sine points are
//! weighted by 1/σ of their ratio; table points equally.

use super::experiment::DataRef;
use super::lm::{self, LmReport, LmSettings, Residuals};
use super::sine::{estimate_frequency, fit_sine, moving_segments, HeldResponse};
use super::tf_fit::{self, TfFit, TfOptions};
use super::{qp, DelayOption, FitKind, FitStatus, IdentifyError, Param};
use crate::log::FlightLog;
use crate::model::pitch::PitchModel;
use crate::model::tf::{pairs, TransferFunction};
use faer::{c64, Mat};
use serde::{Deserialize, Serialize};
pub mod plan;
mod sine_points;
mod start;
mod table;
mod time;

pub use plan::{plan_pitch, PitchPlan, PitchPlanOptions, PitchProposal};
pub use sine_points::{fit_pitch_sine, SineReading, Skipped};
use start::{levy_start, magnitude_start};
pub use table::{fit_pitch_table, FreqPoint, FrequencyTable};
pub use time::{fit_pitch_time, PitchTimeOptions};

/// What to fit to the frequency points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FreqFitKind {
    /// Complex where every point has a phase, magnitude otherwise.
    #[default]
    Auto,
    Magnitude,
    Complex,
}

/// Options of `quadid fit pitch-table`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PitchTableOptions {
    pub fit: FreqFitKind,
    /// The sample time of the tests (s); points at or above its Nyquist limit π/dt are refused.
    pub sample_time: Option<f64>,
    /// `estimate` (default where there is phase), `none`, or seconds.
    pub delay: Option<DelayOption>,
    /// The points were read off samples against the sampled reference (as pitch-sine reads
    /// them): compare them with the held input's exact discrete-time response at
    /// e^(jω·sample_time) rather than with G(jω).
    pub sampled: bool,
    pub max_iterations: usize,
}

impl Default for PitchTableOptions {
    fn default() -> Self {
        Self {
            fit: FreqFitKind::Auto,
            sample_time: None,
            sampled: false,
            delay: None,
            max_iterations: LmSettings::default().max_iterations,
        }
    }
}

/// Options of `quadid fit pitch-sine`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PitchSineOptions {
    pub time: String,
    pub input: String,
    pub output: String,
    pub fit: FreqFitKind,
    pub delay: Option<DelayOption>,
    /// Seconds of each segment skipped as transient (default: from the loop itself, its
    /// delay and 5 time constants of its slowest pole, refined fit by fit; see `sine_points`).
    pub settle: Option<f64>,
    pub max_iterations: usize,
}

impl Default for PitchSineOptions {
    fn default() -> Self {
        Self {
            time: "t".into(),
            input: "theta_ref".into(),
            output: "theta".into(),
            fit: FreqFitKind::Auto,
            delay: None,
            settle: None,
            max_iterations: LmSettings::default().max_iterations,
        }
    }
}

/// A pitch model fitted to a frequency response.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PitchFit {
    pub kind: FitKind,
    pub k: f64,
    pub a: f64,
    pub wn: f64,
    pub zeta: f64,
    pub delay_s: f64,
    pub num: Vec<f64>,
    pub den: Vec<f64>,
    pub poles: Vec<[f64; 2]>,
    pub zeros: Vec<[f64; 2]>,
    /// Sum of squared errors of the amplitude ratio meas/ref.
    pub sse: f64,
    /// Sum of squared errors of the fitted residuals (amplitude, or complex response), as
    /// weighted (`weighting`).
    pub sse_fitted: f64,
    pub fit: FreqFitKind,
    /// How the sign of the zero was decided.
    #[serde(default)]
    pub zero_sign: String,
    pub params: Vec<Param>,
    /// The correlations of `params` (in their order), for the uncertainty bands.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub correlation: Vec<Vec<f64>>,
    pub points: Vec<PointOut>,
    /// What the points were compared with: G(jω), or the sampled test's exact response.
    #[serde(default)]
    pub response: String,
    /// How the points were weighted.
    #[serde(default)]
    pub weighting: String,
    /// Sine fits: how each point was read (window, settling time skipped, residual), in the
    /// order of `points`.
    #[serde(default)]
    pub readings: Vec<SineReading>,
    /// Sine fits: the files and segments that gave no point, and why.
    #[serde(default)]
    pub skipped: Vec<Skipped>,
    /// Sine fits: how the settling time was chosen.
    #[serde(default)]
    pub settle: Option<String>,
    pub status: FitStatus,
    pub iterations: usize,
    pub method: String,
    pub data: Vec<DataRef>,
}

/// A measured point as reported: ω, the amplitude ratio, its dB, and the phase.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PointOut {
    pub w: f64,
    pub magnitude: f64,
    pub magnitude_db: f64,
    pub phase: Option<f64>,
}

impl PointOut {
    fn of(p: &FreqPoint) -> PointOut {
        PointOut {
            w: p.w,
            magnitude: p.ratio(),
            magnitude_db: 20.0 * p.ratio().log10(),
            phase: p.phase,
        }
    }
}

impl PitchFit {
    pub fn model(&self) -> TransferFunction {
        PitchModel {
            k: self.k,
            a: self.a,
            wn: self.wn,
            zeta: self.zeta,
            delay: self.delay_s,
        }
        .transfer_function()
        .unwrap_or_else(|_| TransferFunction::gain(0.0).expect("static gain is valid"))
    }
}

/// The residuals of a frequency fit: θ = [k, a, ωn, ζ, T?], each point's weighted by
/// `weights` (1/σ of its ratio where that is known, else 1).
struct FreqProblem<'a> {
    points: &'a [FreqPoint],
    weights: Vec<f64>,
    complex: bool,
    delay: DelayOption,
}

impl FreqProblem<'_> {
    fn model(&self, th: &[f64]) -> PitchModel {
        let delay = match self.delay {
            DelayOption::Estimate => th[4],
            DelayOption::None => 0.0,
            DelayOption::Fixed(t) => t,
        };
        PitchModel {
            k: th[0],
            a: th[1],
            wn: th[2],
            zeta: th[3],
            delay,
        }
    }
}

impl Residuals for FreqProblem<'_> {
    fn len(&self) -> usize {
        self.points.len() * if self.complex { 2 } else { 1 }
    }
    fn eval(&self, th: &[f64], out: &mut [f64]) -> bool {
        let Some(g) = ModelResponse::new(&self.model(th), self.points) else {
            return false;
        };
        for (i, p) in self.points.iter().enumerate() {
            let (model, wt) = (g.at(p), self.weights[i]);
            if self.complex {
                let h = c64::from_polar(p.ratio(), p.phase.unwrap_or(0.0));
                let d = (model - h) * wt;
                out[2 * i] = d.re;
                out[2 * i + 1] = d.im;
            } else {
                out[i] = (model.norm() - p.ratio()) * wt;
            }
        }
        out.iter().all(|v| v.is_finite())
    }
}

/// A model's response at the points: G(jω) where a point has no sample time, the exact
/// discrete-time response of the held input at e^(jω·dt) where it has one (one
/// discretisation per distinct sample time).
struct ModelResponse {
    continuous: TransferFunction,
    held: Vec<(f64, HeldResponse)>,
}

impl ModelResponse {
    fn new(m: &PitchModel, points: &[FreqPoint]) -> Option<Self> {
        let continuous = m.transfer_function().ok()?;
        let mut held: Vec<(f64, HeldResponse)> = Vec::new();
        for dt in points.iter().filter_map(|p| p.sample_time) {
            if !held.iter().any(|(d, _)| *d == dt) {
                held.push((dt, HeldResponse::new(&continuous, dt)));
            }
        }
        Some(Self { continuous, held })
    }

    fn at(&self, p: &FreqPoint) -> c64 {
        match p
            .sample_time
            .and_then(|dt| self.held.iter().find(|(d, _)| *d == dt))
        {
            Some((_, h)) => h.eval(p.w),
            None => self.continuous.eval(c64::new(0.0, p.w)),
        }
    }
}

pub(super) fn fit_points(
    table: &FrequencyTable,
    weights: Vec<f64>,
    fit: FreqFitKind,
    delay: Option<DelayOption>,
    max_iter: usize,
    data: Vec<DataRef>,
) -> Result<PitchFit, IdentifyError> {
    table.validate()?;
    let complex = complex_fit(table, fit)?;
    let delay = delay.unwrap_or(if complex {
        DelayOption::Estimate
    } else {
        DelayOption::None
    });
    let problem = FreqProblem {
        points: &table.points,
        weights,
        complex,
        delay,
    };
    let theta0 = if complex {
        levy_start(&table.points, &problem.weights, delay)
    } else {
        magnitude_start(&table.points)
    };
    let inf = f64::INFINITY;
    let mut lower = vec![-inf, if complex { -inf } else { 0.0 }, 1e-6, 1e-4];
    let mut upper = vec![inf, inf, inf, 10.0];
    let mut theta0 = theta0;
    if delay == DelayOption::Estimate {
        lower.push(0.0);
        upper.push(1.0);
    } else {
        theta0.truncate(4);
    }
    // Intervals need spare data: more residuals than parameters.
    if problem.len() <= theta0.len() {
        return Err(IdentifyError::TooFewSamples {
            file: table.name.clone(),
            found: table.points.len(),
            needed: points_needed(complex, delay),
        });
    }
    let settings = LmSettings {
        max_iterations: max_iter,
        ..LmSettings::default()
    };
    let lm = lm::minimize(&problem, &theta0, &lower, &upper, &settings);
    Ok(report(table, &problem, &lm, fit, data))
}

/// Whether the fit is complex (on the phase too) or on magnitudes only.
fn complex_fit(table: &FrequencyTable, fit: FreqFitKind) -> Result<bool, IdentifyError> {
    match fit {
        FreqFitKind::Auto => Ok(table.has_phase()),
        FreqFitKind::Magnitude => Ok(false),
        FreqFitKind::Complex if table.has_phase() => Ok(true),
        FreqFitKind::Complex => Err(IdentifyError::InvalidOption {
            name: "fit",
            message: "a complex fit needs a phase at every point".into(),
        }),
    }
}

/// The fewest points that leave more residuals than parameters (and at least 3).
fn points_needed(complex: bool, delay: DelayOption) -> usize {
    let params = 4 + usize::from(delay == DelayOption::Estimate);
    let per_point = if complex { 2 } else { 1 };
    (params / per_point + 1).max(3)
}

/// Sum of squared errors of the amplitude ratio meas/ref against the model's.
fn amplitude_sse(m: &PitchModel, points: &[FreqPoint]) -> f64 {
    let response = ModelResponse::new(m, points);
    points
        .iter()
        .map(|p| {
            let model = response.as_ref().map_or(f64::NAN, |r| r.at(p).norm());
            (model - p.ratio()).powi(2)
        })
        .sum()
}

/// The fitted parameters' names: eq 48's, and the delay when it is estimated.
fn param_names(delay: DelayOption) -> Vec<String> {
    let mut names = vec!["k", "a", "wn", "zeta"];
    if delay == DelayOption::Estimate {
        names.push("delay_s");
    }
    names.into_iter().map(String::from).collect()
}

/// How the sign of the zero was decided.
fn zero_sign_text(complex: bool) -> &'static str {
    match complex {
        true => "fitted from the phase",
        false => "ambiguous: magnitudes cannot tell a zero at -a from one at +a; a >= 0 reported",
    }
}

/// What the points were compared with, for `sampled` of `points` read off samples.
fn response_text(sampled: usize, points: usize) -> &'static str {
    match sampled {
        0 => "continuous G(jw)",
        n if n == points => "exact discrete-time response of the held input at e^(jw dt) (ZOH, fractional delay exact)",
        _ => "G(jw) at the table's points, the held input's discrete-time response at the sampled ones",
    }
}

/// How the points were weighted.
fn weighting_text(weights: &[f64]) -> &'static str {
    match weights.iter().all(|w| *w == 1.0) {
        true => "none",
        false => "each point by 1/sigma of its ratio (the sine fit's residual, its samples and its reference amplitude)",
    }
}

fn method_text(problem: &FreqProblem, fit: FreqFitKind) -> String {
    format!(
        "{} fit of k(s+a)/(s^2+2 zeta wn s+wn^2), delay {}: bounded linear least squares start (Clarabel), bounded Levenberg-Marquardt; requested {:?}",
        if problem.complex { "complex" } else { "magnitude" },
        problem.delay,
        fit
    )
}

fn report(
    table: &FrequencyTable,
    problem: &FreqProblem,
    lm: &LmReport,
    fit: FreqFitKind,
    data: Vec<DataRef>,
) -> PitchFit {
    let m = problem.model(&lm.theta);
    let g = m
        .transfer_function()
        .unwrap_or_else(|_| TransferFunction::gain(0.0).expect("valid"));
    let sampled = table
        .points
        .iter()
        .filter(|p| p.sample_time.is_some())
        .count();
    PitchFit {
        kind: if data.is_empty() {
            FitKind::PitchTable
        } else {
            FitKind::PitchSine
        },
        k: m.k,
        a: m.a,
        wn: m.wn,
        zeta: m.zeta,
        delay_s: m.delay,
        num: g.num().to_vec(),
        den: g.den().to_vec(),
        poles: pairs(&g.poles()),
        zeros: pairs(&g.zeros()),
        sse: amplitude_sse(&m, &table.points),
        sse_fitted: lm.sse,
        fit: if problem.complex {
            FreqFitKind::Complex
        } else {
            FreqFitKind::Magnitude
        },
        zero_sign: zero_sign_text(problem.complex).into(),
        params: tf_fit::theta_params(&param_names(problem.delay), lm),
        correlation: super::stats::correlation(&lm.jacobian, lm.sse),
        points: table.points.iter().map(PointOut::of).collect(),
        response: response_text(sampled, table.points.len()).into(),
        weighting: weighting_text(&problem.weights).into(),
        readings: Vec::new(),
        skipped: Vec::new(),
        settle: None,
        status: lm.status.clone(),
        iterations: lm.iterations,
        method: method_text(problem, fit),
        data,
    }
}
