//! Height identification (the report's section 3): H/Href = (kp/m)/(s² + (kd/m)s + kp/m) from
//! step responses with kp known, in three structures.
//!
//! - `free`: b0/(s² + a1 s + a0), as `tfest(data, 2, 0)`; m = kp/b0 as the report computes it.
//! - `theory`: a0/(s² + a1 s + a0), the numerator tied to the constant term (eq 41).
//! - `loop`: m·s²·H = e^(−sT)·(kp·(Href − H) − kd·s·H), the delay inside the loop where the
//!   radio link puts it, the controller evaluated at the log's sample times and its output held
//!   (as it runs); m, kd and T are fitted directly (see [`loop_sim`]). Where the log holds a
//!   measured vertical speed v, a second stage minimises Σ(h − ĥ)² + w²·Σ(v − v̂)² with
//!   w = σ_h/σ_v read off the heights-only fit (two-stage weighted least squares).
//!
//! With a delay, `free` and `theory` put it on the output (e^(−sT)·G), which a loop delay is not:
//! a 2-pole model with an output dead time then fits well but puts the mass low. Only `loop`
//! gives the mass as physics means it. The default (`best`) fits all three, compares the AIC of
//! their prediction errors (each with its noise model, so coloured residuals do not inflate the
//! differences), keeps the loop unless another structure beats it by more than 10, and says
//! why, with each alternative's ΔAIC. Where the logs record the command sent and the speed the
//! loop acted on, it also fits `plant` (the loop's physics fitted to them, with white errors and
//! honest intervals) and reports it instead when the data bear its premise out
//! ([`plant::agreement`], the plant's own delay check).

use super::experiment::{self, DataRef, InputSignal, Saturation};
use super::lm::{LmReport, LmSettings};
use super::noise::{self, NoiseModel, PemReport};
use super::stats::{self, derived_std_error};
use super::tf_fit::{self, Structure};
use super::{
    DelayOption, DelayPlacement, Experiment, FitKind, FitStatus, IdentifyError, InitialCondition,
    NoiseKind, Param,
};
use crate::log::{FlightLog, ReferenceSchedule};
use crate::model::tf::{pairs, TransferFunction};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

mod bootstrap;
pub mod consistency;
pub mod loop_sim;
mod plant;
pub mod segments;
mod structures;
pub use loop_sim::Share;
pub use segments::{Segment, SegmentChoice};
use structures::fit_structure;

/// Which height model to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum HeightStructure {
    Free,
    Theory,
    Loop,
    /// The loop with a first-order lag τ of the drone's own vertical-speed loop between the
    /// command and the thrust (see [`loop_sim`]): never chosen by `best`, fitted when asked
    /// and offered beside a joint loop fit whose flights disagree.
    LoopLag,
    /// The drone's own dynamics m·ḧ = vz_ref(t − T) − kd·vz(t − T) fitted to the logged
    /// command and speed (see [`plant`]): where the log records them, white errors and honest
    /// intervals; `best` takes it where the data bear its premise out.
    Plant,
    #[default]
    Best,
}

impl std::str::FromStr for HeightStructure {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "free" => Ok(Self::Free),
            "theory" => Ok(Self::Theory),
            "loop" => Ok(Self::Loop),
            "loop_lag" => Ok(Self::LoopLag),
            "plant" => Ok(Self::Plant),
            "best" => Ok(Self::Best),
            _ => Err(format!(
                "expected free, theory, loop, loop_lag, plant or best, got {s:?}"
            )),
        }
    }
}

/// Options of `quadid fit height`, with the CLI's names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeightOptions {
    /// The outer gain of each log (one value for all, or one per log); a single number is
    /// read as a list of one.
    #[serde(deserialize_with = "one_or_many")]
    pub kp: Vec<f64>,
    pub time: String,
    pub input: String,
    pub output: String,
    /// A schedule `value@time,...` when the reference is not logged.
    pub reference: Option<ReferenceSchedule>,
    /// START,END in seconds; without it the steps of the log are found (see [`segments`]).
    pub window: Option<[f64; 2]>,
    /// One START,END per log, in the logs' order, instead of `window` (flights of one drone
    /// rarely share a window).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub windows: Vec<[f64; 2]>,
    /// Which clean steps to fit when no window is given.
    pub segments: SegmentChoice,
    pub structure: HeightStructure,
    pub delay: DelayOption,
    pub joint: bool,
    /// What a joint loop fit shares across its flights: the mass always, kd and the delay
    /// when named (`m`, the default; `m,kd`; `m,kd,delay`). Every fit records the value it
    /// used; results written before the option existed have none, and shared all three.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub share: Option<Share>,
    /// The noise model behind the intervals and the structure choice: `ar` (default) or
    /// `white` (plain output error, `nlparci`'s intervals).
    pub noise: NoiseKind,
    /// The state at each window's first sample: `rest`, `estimate` (the loop structures fit
    /// the height and speed the window starts at, `x0[e]`; `free` and `theory` their model's
    /// state) or `auto` (the default: the loop structures fit both and estimate it where that
    /// lowers the prediction errors' AIC by more than 2, every other fit takes rest; see
    /// [`HeightFit::initial_choice`]). `zero` does not apply: a height window starts in the
    /// rest before its step, not on the ground.
    pub initial: InitialCondition,
    /// The vertical-speed reference limit, m/s.
    pub vz_max: f64,
    /// A measured vertical-speed column (m/s, up positive) that the loop structure fits beside
    /// the height (default: `vz` when the log has one that moves).
    pub vz: Option<String>,
    /// A logged vertical-speed reference column for the saturation check (default: `vz_ref`
    /// when the log has one, else kp·(h_ref − h)).
    pub vz_ref: Option<String>,
    pub max_iterations: usize,
    /// Refits of a parametric bootstrap widening the loop structure's intervals (0, the
    /// default: none; see [`bootstrap`]).
    #[serde(skip_serializing_if = "is_zero")]
    pub bootstrap: usize,
}

/// The most bootstrap refits one fit may ask for.
pub const MAX_BOOTSTRAP: usize = 1000;

/// A number or a list of numbers, as a list.
fn one_or_many<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum OneOrMany {
        One(f64),
        Many(Vec<f64>),
    }
    match OneOrMany::deserialize(d) {
        Ok(OneOrMany::One(k)) => Ok(vec![k]),
        Ok(OneOrMany::Many(k)) => Ok(k),
        Err(_) => Err(serde::de::Error::custom(
            "kp: expected a number or a list of numbers",
        )),
    }
}

impl HeightOptions {
    /// What a joint fit shares (`share`, else the mass alone).
    pub fn share(&self) -> Share {
        self.share.unwrap_or_default()
    }
}

/// A field at its zero value (`0.0`, `0`), left out of the JSON.
fn is_zero<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

impl Default for HeightOptions {
    fn default() -> Self {
        Self {
            kp: Vec::new(),
            time: "t".into(),
            input: "h_ref".into(),
            output: "h".into(),
            reference: None,
            window: None,
            windows: Vec::new(),
            segments: SegmentChoice::Longest,
            structure: HeightStructure::Best,
            delay: DelayOption::Estimate,
            joint: false,
            share: None,
            noise: NoiseKind::Ar,
            initial: InitialCondition::Auto,
            vz_max: 1.0,
            vz: None,
            vz_ref: None,
            max_iterations: LmSettings::default().max_iterations,
            bootstrap: 0,
        }
    }
}

/// The result of a height fit: the model, its physical parameters with 95 % intervals, and its
/// provenance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeightFit {
    pub kind: FitKind,
    pub structure: HeightStructure,
    pub kp: Vec<f64>,
    pub num: Vec<f64>,
    pub den: Vec<f64>,
    pub delay_s: f64,
    /// `output` (e^(−sT)·G) or `in_loop`.
    pub delay_placement: DelayPlacement,
    pub kp_over_m: f64,
    pub kd_over_m: f64,
    pub mass_kg: f64,
    /// kd of the (first) flight: with kd fitted per flight the others are in `params`.
    pub kd: f64,
    /// τ of the lagged loop (`loop_lag`), s; 0 (and absent from the JSON) for every other
    /// structure.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub lag_s: f64,
    pub wn: f64,
    pub zeta: f64,
    pub poles: Vec<[f64; 2]>,
    pub fit_percent: f64,
    pub residual_rms: f64,
    /// AIC of the prediction errors: N·ln(SSE_w/N) + 2·(parameters + noise parameters).
    pub aic: f64,
    /// The noise model behind the intervals and the AIC.
    #[serde(default)]
    pub noise_model: String,
    /// a₁..a_p of the noise model of each window's heights (absent: white): what turns the
    /// output errors into prediction errors, for validation on other data.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub noise_ar: Vec<Vec<f64>>,
    pub ci95: BTreeMap<String, [f64; 2]>,
    pub params: Vec<Param>,
    /// The correlations of `params` (in their order), where the fit estimated them directly
    /// (the loop structure): what the uncertainty bands of its responses are drawn from.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub correlation: Vec<Vec<f64>>,
    pub window: Vec<[f64; 2]>,
    /// Every candidate step of every log, kept or rejected and why (empty with `window`).
    #[serde(default)]
    pub segments: Vec<Segment>,
    /// What the user should know before trusting the numbers.
    #[serde(default)]
    pub warnings: Vec<String>,
    pub saturated: bool,
    #[serde(default)]
    pub saturation: Vec<Saturation>,
    /// Median sample time of the (first) window, s.
    pub sample_time_s: f64,
    pub status: FitStatus,
    pub iterations: usize,
    #[serde(default)]
    pub alternatives: Vec<Alternative>,
    /// Why this structure was reported.
    #[serde(default)]
    pub structure_choice: String,
    /// The state each window's first sample was taken in (`rest` or `estimate`, never
    /// `auto`); `rest` is absent from the JSON, as in results written before the choice
    /// existed, which all started at rest.
    #[serde(default = "at_rest", skip_serializing_if = "is_at_rest")]
    pub initial: InitialCondition,
    /// Why (empty in results written before the choice existed).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub initial_choice: String,
    pub method: String,
    pub settings: HeightOptions,
    pub data: Vec<DataRef>,
    /// The simulated output on each window's time grid, for plots beside the measurement.
    #[serde(default)]
    pub simulation: Vec<Vec<f64>>,
    /// A joint loop fit of several flights: whether the flights, each fitted on its own,
    /// agree on the physics the joint fit shares (see [`consistency`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub consistency: Option<consistency::Consistency>,
}

/// Another closed-loop structure tried for `best`, with how well it did. (The plant, whose AIC
/// is of another signal, is compared by its own checks: `structure_choice` gives them.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Alternative {
    pub structure: HeightStructure,
    pub fit_percent: f64,
    pub aic: f64,
    /// AIC of this structure minus that of the closed-loop structure chosen (the plant taken in
    /// its place keeps its figures).
    pub delta_aic: f64,
    pub mass_kg: f64,
    pub delay_s: f64,
}

impl HeightFit {
    /// The fitted parameter `name`, if the fit has it.
    pub fn param(&self, name: &str) -> Option<&Param> {
        self.params.iter().find(|p| p.name == name)
    }

    /// The value of the fitted parameter `name`, if the fit has it.
    pub fn value_of(&self, name: &str) -> Option<f64> {
        self.param(name).map(|p| p.value)
    }

    /// The covariance of the parameters `names` (from their standard errors and the fit's
    /// correlations); none where the fit kept no correlations or an error is not finite.
    pub fn covariance_of(&self, names: &[&str]) -> Option<faer::Mat<f64>> {
        if self.correlation.len() != self.params.len() {
            return None;
        }
        let idx: Vec<usize> = names
            .iter()
            .map(|n| self.params.iter().position(|p| p.name == *n))
            .collect::<Option<_>>()?;
        let se: Vec<f64> = idx.iter().map(|&i| self.params[i].std_error).collect();
        se.iter().all(|s| s.is_finite() && *s > 0.0).then(|| {
            faer::Mat::from_fn(idx.len(), idx.len(), |r, c| {
                se[r] * se[c] * self.correlation[idx[r]][idx[c]]
            })
        })
    }

    /// The identified H/Href. For the loop structure the in-loop delay is replaced by its
    /// [3/3] Padé approximant, so the result is rational and can be simulated anywhere.
    /// For the loop structure (joint fits included) the model is the loop at the first log's
    /// kp. A model that cannot be built (only after a failed fit) is a zero gain.
    pub fn model(&self) -> TransferFunction {
        let fallback = || TransferFunction::gain(0.0).expect("static gain is valid");
        if self.delay_placement == DelayPlacement::InLoop {
            // The fitted controller is sampled and its output held, which lags it by about half
            // a sample more than T: the continuous model carries T + dt/2 in the loop.
            let kp = self.kp.first().copied().unwrap_or(1.0);
            return self
                .loop_physics()
                .closed_loop(kp)
                .unwrap_or_else(|_| fallback());
        }
        TransferFunction::with_delay(self.num.clone(), self.den.clone(), self.delay_s)
            .unwrap_or_else(|_| fallback())
    }

    /// The loop's physics of the (first) flight, as a continuous model carries them: the
    /// fitted controller is sampled and its output held, which lags it by about half a sample
    /// more than T, so the delay is T + dt/2.
    pub fn loop_physics(&self) -> loop_sim::LoopPhysics {
        loop_sim::LoopPhysics {
            mass: self.mass_kg,
            kd: self.kd,
            delay: self.delay_s + 0.5 * self.sample_time_s,
            lag: self.lag_s,
        }
    }

    /// Whether the model gives the loop's physics directly (`loop`, `loop_lag`, `plant`).
    pub fn is_loop(&self) -> bool {
        matches!(
            self.structure,
            HeightStructure::Loop | HeightStructure::LoopLag | HeightStructure::Plant
        )
    }
}

/// `quadid fit height`: each log in turn, or jointly with `joint` (one mass for all, kd and the
/// delay shared as `share` says).
pub fn fit_height(
    logs: &[FlightLog],
    opts: &HeightOptions,
) -> Result<Vec<HeightFit>, IdentifyError> {
    fit_height_on(logs, opts, 1)
}

/// [`fit_height`] with the logs shared among `threads` threads: each log prepared (its step
/// found and checked) and, unless `joint`, fitted on its own on whichever thread is free. The
/// same results in log order, and the same error: every log is prepared before any is fitted,
/// and the first failure in log order is the one reported.
pub fn fit_height_on(
    logs: &[FlightLog],
    opts: &HeightOptions,
    threads: usize,
) -> Result<Vec<HeightFit>, IdentifyError> {
    // The settings every result carries say what was shared, default or not.
    let opts = &HeightOptions {
        share: Some(opts.share()),
        ..opts.clone()
    };
    let kps = gains(opts, logs.len())?;
    let indices: Vec<usize> = (0..logs.len()).collect();
    let per_log = crate::par::map(&indices, threads, |&i| {
        prepare(&logs[i], &log_options(opts, i, logs.len())?, kps[i])
    });
    let per_log = per_log.into_iter().collect::<Result<Vec<_>, _>>()?;
    if opts.joint {
        let mut segments = Vec::new();
        let mut prepared = Vec::new();
        for (p, s) in per_log {
            prepared.extend(p);
            segments.extend(s);
        }
        if opts.structure == HeightStructure::Free {
            return Err(IdentifyError::InvalidOption {
                name: "structure",
                message: "the free structure shares no physical parameter across logs; use theory, loop or best with --joint".into(),
            });
        }
        let mut fit = finish(fit_group(prepared, opts)?, segments);
        if logs.len() > 1 && fit.is_loop() {
            let c = flights_consistency(logs, opts, &kps, &fit);
            // A joint plant fit: a flight whose own plant fit is refused leaves the joint fit
            // standing, untested, and says so.
            let mut c = match c {
                Err(e) if fit.structure == HeightStructure::Plant => {
                    fit.warnings.push(format!(
                        "the flights were not tested against each other: one could not be fitted with the plant on its own ({e})"
                    ));
                    return Ok(vec![fit]);
                }
                c => c?,
            };
            if !c.consistent {
                fit.warnings.push(c.summary.clone());
                if fit.structure == HeightStructure::Loop && !super::budget::spent() {
                    let richer = lagged_alternative(logs, opts, &kps, &fit)?;
                    fit.warnings.push(richer.summary.clone());
                    c.richer = Some(Box::new(richer));
                }
            }
            fit.consistency = Some(c);
        }
        return Ok(vec![fit]);
    }
    let fits = crate::par::map_owned(per_log, threads, |(p, s)| {
        Ok(finish(fit_group(p, opts)?, s))
    });
    fits.into_iter().collect()
}

/// The options of log `i` of `logs`: its own window when `windows` gives one per log.
fn log_options(
    opts: &HeightOptions,
    i: usize,
    logs: usize,
) -> Result<HeightOptions, IdentifyError> {
    if opts.windows.is_empty() {
        return Ok(opts.clone());
    }
    let bad = |message: String| IdentifyError::InvalidOption {
        name: "windows",
        message,
    };
    if opts.window.is_some() {
        return Err(bad(
            "give window (one for every log) or windows (one per log), not both".into(),
        ));
    }
    if opts.windows.len() != logs {
        return Err(bad(format!(
            "{} windows for {logs} logs: give one per log",
            opts.windows.len()
        )));
    }
    Ok(HeightOptions {
        window: Some(opts.windows[i]),
        windows: Vec::new(),
        ..opts.clone()
    })
}

/// The flights' loop fitted jointly with the speed loop's lag, and its flights each on their
/// own: the richer structure set beside a joint loop fit whose flights disagree.
fn lagged_alternative(
    logs: &[FlightLog],
    opts: &HeightOptions,
    kps: &[f64],
    simple: &HeightFit,
) -> Result<consistency::Richer, IdentifyError> {
    let lag_opts = HeightOptions {
        structure: HeightStructure::LoopLag,
        ..opts.clone()
    };
    let mut prepared = Vec::new();
    for (i, (log, &kp)) in logs.iter().zip(kps).enumerate() {
        prepared.extend(prepare(log, &log_options(&lag_opts, i, logs.len())?, kp)?.0);
    }
    let lagged = fit_group(prepared, &lag_opts)?;
    let c = flights_consistency(logs, &lag_opts, kps, &lagged)?;
    let name = name(HeightStructure::LoopLag);
    let delta_aic = lagged.aic - simple.aic;
    let (supported, verdict) = consistency::Richer::verdict(name, delta_aic, &c);
    Ok(consistency::Richer {
        structure: name.into(),
        aic: lagged.aic,
        delta_aic,
        fit_percent: lagged.fit_percent,
        params: lagged
            .params
            .iter()
            .filter(|p| !p.is_nuisance())
            .cloned()
            .collect(),
        consistency: c,
        supported,
        summary: format!(
            "the speed loop's lag (tau = {:.3} s, m = {:.3} kg): {verdict}",
            lagged.lag_s, lagged.mass_kg
        ),
    })
}

/// The parameters a joint fit with `opts` shares across its flights, as the fits name them.
fn shared_names(opts: &HeightOptions) -> Vec<&'static str> {
    let mut names = vec!["mass_kg"];
    if opts.share().kd {
        names.push("kd");
    }
    if opts.share().delay && opts.delay == DelayOption::Estimate {
        names.push("delay_s");
    }
    if opts.structure == HeightStructure::LoopLag {
        names.push("lag_s");
    }
    names
}

/// Each flight fitted on its own with the joint fit's loop structure, set against the joint
/// fit on the parameters it shares.
fn flights_consistency(
    logs: &[FlightLog],
    opts: &HeightOptions,
    kps: &[f64],
    joint: &HeightFit,
) -> Result<consistency::Consistency, IdentifyError> {
    let alone = HeightOptions {
        joint: false,
        structure: joint.structure,
        bootstrap: 0,
        ..opts.clone()
    };
    let shared = shared_names(&alone);
    let mut flights = Vec::new();
    for (i, (log, &kp)) in logs.iter().zip(kps).enumerate() {
        let (prepared, _) = prepare(log, &log_options(&alone, i, logs.len())?, kp)?;
        let f = fit_group(prepared, &alone)?;
        flights.push(consistency::FlightEstimate {
            log: log.name().to_string(),
            kp,
            fit_percent: f.fit_percent,
            params: f
                .params
                .iter()
                .filter(|p| shared.contains(&p.name.as_str()))
                .cloned()
                .collect(),
        });
    }
    let joint_values: Vec<f64> = shared
        .iter()
        .map(|n| joint.value_of(n).unwrap_or(f64::NAN))
        .collect();
    Ok(consistency::assess(
        name(joint.structure),
        flights,
        &shared,
        &joint_values,
    ))
}

/// Attaches the segments and the warnings every height result carries.
fn finish(mut fit: HeightFit, segments: Vec<Segment>) -> HeightFit {
    let used: Vec<&Segment> = segments.iter().filter(|s| s.used).collect();
    if !used.is_empty() && used.iter().all(|s| s.saturated) {
        fit.warnings.push(
            "only saturated steps were found: the speed reference passes its limit, so the linear loop is not the whole story and the mass may be off; fly a smaller step (kp*|dh| under the limit)".into(),
        );
    }
    fit.segments = segments;
    fit.warnings.extend(super::explains_nothing(
        fit.fit_percent,
        fit.mass_kg.is_finite() && fit.kp_over_m > 0.0,
    ));
    fit
}

/// One experiment with its gain and saturation check.
struct Prepared {
    exp: Experiment,
    data: DataRef,
    kp: f64,
    saturation: Saturation,
    /// A measured vertical speed on the experiment's samples, when the log has one that moves.
    speed: Option<Vec<f64>>,
    /// The logged vertical-speed reference on the experiment's samples, when there is one.
    command: Option<Vec<f64>>,
}

impl Prepared {
    /// The same experiment with other data: `output` for the heights and, where a speed is
    /// logged, `speed` for it; no command (what a refit of the loop on simulated data needs).
    fn with_data(&self, output: Vec<f64>, speed: impl FnOnce() -> Vec<f64>) -> Self {
        Prepared {
            exp: Experiment {
                output,
                ..self.exp.clone()
            },
            data: self.data.clone(),
            kp: self.kp,
            saturation: self.saturation.clone(),
            speed: self.speed.as_ref().map(|_| speed()),
            command: None,
        }
    }
}

fn at_rest() -> InitialCondition {
    InitialCondition::Rest
}

fn is_at_rest(i: &InitialCondition) -> bool {
    *i == InitialCondition::Rest
}

fn gains(opts: &HeightOptions, logs: usize) -> Result<Vec<f64>, IdentifyError> {
    if opts.initial == InitialCondition::Zero {
        return Err(IdentifyError::InvalidOption {
            name: "initial",
            message: "a height window starts in the air, in the rest before its step, not at 0 on the ground: use rest, estimate or auto, not zero".into(),
        });
    }
    if opts.bootstrap > MAX_BOOTSTRAP {
        return Err(IdentifyError::InvalidOption {
            name: "bootstrap",
            message: format!(
                "at most {MAX_BOOTSTRAP} bootstrap refits, got {}",
                opts.bootstrap
            ),
        });
    }
    if !(opts.vz_max.is_finite() && opts.vz_max > 0.0) {
        return Err(IdentifyError::InvalidOption {
            name: "vz_max",
            message: format!("must be finite and > 0 m/s, got {}", opts.vz_max),
        });
    }
    let bad = |m: String| IdentifyError::InvalidOption {
        name: "kp",
        message: m,
    };
    if let Some(k) = opts.kp.iter().find(|k| !(k.is_finite() && **k > 0.0)) {
        return Err(bad(format!("every kp must be finite and > 0, got {k}")));
    }
    match opts.kp.len() {
        0 => Err(bad("kp is required (one value, or one per log)".into())),
        1 => Ok(vec![opts.kp[0]; logs]),
        n if n == logs => Ok(opts.kp.clone()),
        n => Err(bad(format!(
            "{n} gains for {logs} logs: give one, or one per log"
        ))),
    }
}

fn prepare(
    log: &FlightLog,
    opts: &HeightOptions,
    kp: f64,
) -> Result<(Vec<Prepared>, Vec<Segment>), IdentifyError> {
    let vz_col = vz_ref_column(log, opts);
    let (windows, segments) = windows_of(log, opts, kp)?;
    let mut out = Vec::new();
    for window in windows {
        out.push(prepare_window(log, opts, kp, window, vz_col.as_deref())?);
    }
    Ok((out, segments))
}

/// The logged vertical-speed reference the saturation check reads: the one named, else the
/// log's `vz_ref` column when it has one.
fn vz_ref_column(log: &FlightLog, opts: &HeightOptions) -> Option<String> {
    opts.vz_ref.clone().or_else(|| {
        log.column_names()
            .contains(&"vz_ref")
            .then(|| "vz_ref".to_string())
    })
}

/// The windows a height fit with `opts` uses on `log` flown at `kp`: `opts.window`, or the
/// clean steps the segment finder keeps, with every candidate step kept or rejected and why
/// (none listed with a window). No usable step is an error that gives each step's reason.
pub fn windows_of(
    log: &FlightLog,
    opts: &HeightOptions,
    kp: f64,
) -> Result<(Vec<[f64; 2]>, Vec<Segment>), IdentifyError> {
    if let Some(w) = opts.window {
        return Ok((vec![w], Vec::new()));
    }
    let vz_col = vz_ref_column(log, opts);
    let r = InputSignal::new(&opts.input, opts.reference.as_ref()).sample(log)?;
    let held = log.held_mask(&opts.output)?;
    let fresh: Vec<bool> = held.iter().map(|h| !h).collect();
    let vz_ref = vz_col.as_deref().map(|c| log.column(c)).transpose()?;
    let segs = segments::find_segments(
        &segments::StepData {
            log: log.name(),
            time: log.time(),
            reference: &r,
            height: log.column(&opts.output)?,
            fresh: &fresh,
            kp,
            vz_max: opts.vz_max,
            vz_ref,
        },
        opts.segments,
    );
    let used: Vec<[f64; 2]> = segs.iter().filter(|s| s.used).map(|s| s.window).collect();
    if used.is_empty() {
        let why: Vec<String> = segs
            .iter()
            .map(|s| format!("step at {:.2} s: {}", s.step_time_s, s.reason))
            .collect();
        return Err(IdentifyError::NoExperiment {
            file: log.name().into(),
            message: if segs.is_empty() {
                "no step in the height reference (give --reference or --window)".into()
            } else {
                format!("no usable height step ({})", why.join("; "))
            },
        });
    }
    Ok((used, segs))
}

fn prepare_window(
    log: &FlightLog,
    opts: &HeightOptions,
    kp: f64,
    window: [f64; 2],
    vz_col: Option<&str>,
) -> Result<Prepared, IdentifyError> {
    let (exp, data) = experiment::select(
        log,
        &opts.input,
        &opts.output,
        opts.reference.as_ref(),
        Some(window),
    )?;
    // A logged vertical-speed reference is the better saturation check: it is what the drone
    // was actually sent. It is used when named, or when the log has a `vz_ref` column.
    let vz = vz_col.map(|c| window_column(log, c, &exp)).transpose()?;
    let logged = vz_col.zip(vz.as_deref());
    let saturation = experiment::saturation(&exp, kp, opts.vz_max, logged);
    // The measured vertical speed, fitted beside the height by the loop structure. A column
    // that never moves (the kit's h_dot is all zeros) carries no information and is left out.
    let speed_col = opts
        .vz
        .clone()
        .or_else(|| log.column_names().contains(&"vz").then(|| "vz".to_string()));
    let speed = speed_col
        .as_deref()
        .map(|c| window_column(log, c, &exp))
        .transpose()?;
    let speed = speed.filter(|v| v.iter().any(|x| *x != v[0]));
    Ok(Prepared {
        exp,
        data,
        kp,
        saturation,
        speed,
        command: vz,
    })
}

/// A log column on the samples of an experiment's window.
fn window_column(
    log: &FlightLog,
    column: &str,
    exp: &Experiment,
) -> Result<Vec<f64>, IdentifyError> {
    let (col, t) = (log.column(column)?, log.time());
    let (t0, t1) = (exp.time[0], exp.time[exp.time.len() - 1]);
    Ok((0..t.len())
        .filter(|&k| t[k] >= t0 && t[k] <= t1)
        .map(|k| col[k])
        .collect())
}

/// How far (in AIC units) another structure must beat the physical loop before the loop is
/// given up: Burnham & Anderson (*Model Selection and Multimodel Inference*, 2002, §2.6) read
/// Δ < 2 as substantial support, 4–7 as considerably less and > 10 as essentially none. The
/// loop is the lab's own physics (the report's eq 41 with the radio delay where it acts), so it
/// is kept unless the data essentially rule it out.
pub const LOOP_MARGIN_AIC: f64 = 10.0;
/// Between the two rational structures, the tied numerator (theory) is kept within this margin.
pub const THEORY_MARGIN_AIC: f64 = 2.0;

/// The structure to report, and why. The AIC compared is that of the prediction errors (each
/// structure with its own noise model, see [`crate::identify::noise`]), so coloured residuals
/// do not over-count the differences as a white-noise AIC does. Failed fits never win.
fn choose(fits: &[HeightFit]) -> (usize, String) {
    let ok: Vec<usize> = (0..fits.len())
        .filter(|&i| !matches!(fits[i].status, FitStatus::Failed { .. }))
        .collect();
    let pool = if ok.is_empty() {
        (0..fits.len()).collect()
    } else {
        ok
    };
    let min = pool
        .iter()
        .map(|&i| fits[i].aic)
        .fold(f64::INFINITY, f64::min);
    let find = |s: HeightStructure| pool.iter().copied().find(|&i| fits[i].structure == s);
    let lowest = pool
        .iter()
        .copied()
        .min_by(|&a, &b| fits[a].aic.total_cmp(&fits[b].aic))
        .unwrap_or(0);
    if let Some(l) = find(HeightStructure::Loop) {
        if fits[l].aic <= min + LOOP_MARGIN_AIC {
            let why = if l == lowest {
                "the physical loop has the lowest AIC".to_string()
            } else {
                format!(
                    "the physical loop is within {LOOP_MARGIN_AIC} AIC of the lowest ({:.1} above {}), so the data do not rule it out and its physics is kept",
                    fits[l].aic - min,
                    name(fits[lowest].structure)
                )
            };
            return (l, why);
        }
    }
    if let (Some(t), Some(f)) = (find(HeightStructure::Theory), find(HeightStructure::Free)) {
        if fits[t].aic <= fits[f].aic + THEORY_MARGIN_AIC && fits[t].aic <= min + THEORY_MARGIN_AIC
        {
            return (t, format!("theory is within {THEORY_MARGIN_AIC} AIC of the lowest and ties the numerator as eq 41 does; the loop is more than {LOOP_MARGIN_AIC} above it"));
        }
    }
    (
        lowest,
        format!(
            "{} has the lowest AIC{}",
            name(fits[lowest].structure),
            if find(HeightStructure::Loop).is_some() {
                format!(" and the loop is more than {LOOP_MARGIN_AIC} above it: the data rule the report's loop out; read the mass with care")
            } else {
                String::new()
            }
        ),
    )
}

/// `best`: the plant in the place of the closed-loop structures where the logs record the
/// command and the speed the loop acted on and the data bear that out (the plant's delay check
/// passes and it agrees with the closed loop's fit, [`plant::agreement`]); else why not.
fn plant_in_place_of_loop(
    group: &[Prepared],
    opts: &HeightOptions,
    settings: &LmSettings,
    closed: &HeightFit,
) -> Result<(HeightFit, String), String> {
    if group
        .iter()
        .any(|p| p.command.is_none() || p.speed.is_none())
    {
        return Err(
            "the log does not record the command sent (vz_ref) and the measured speed (vz)".into(),
        );
    }
    if super::budget::spent() {
        return Err("the fit's time limit was reached".into());
    }
    let (plant, check) = plant::fit_checked(group, opts, settings).map_err(|e| match e {
        IdentifyError::InvalidOption { message, .. } => message,
        e => e.to_string(),
    })?;
    if matches!(plant.status, FitStatus::Failed { .. }) {
        return Err("its fit failed".into());
    }
    match &check {
        Some(c) if !c.agrees() => {
            return Err(format!("{} differ, so the logged vz or vz_ref is not what the drone's loop acted on when it did", c.describe()));
        }
        None if opts.delay == DelayOption::Estimate => {
            return Err("the speed's own delay could not be told from the command's (its refit failed or its covariance is singular), so the premise is not checked".into());
        }
        _ => {}
    }
    let mut names = vec!["mass_kg", "kd"];
    if opts.delay == DelayOption::Estimate {
        names.push("delay_s");
    }
    let a = plant::agreement(&plant, closed, &names)
        .ok_or("its intervals or the loop's could not be compared")?;
    let test = format!(
        "{} (chi2 = {:.1} on {} dof, p = {:.2e})",
        a.detail, a.statistic, a.dof, a.p_value
    );
    let delays = check.map_or(String::new(), |c| format!("; {} agree", c.describe()));
    if a.agrees() {
        Ok((plant, format!("the log records the command sent (vz_ref) and the speed the drone's loop acted on (vz), and the loop's physics fitted to them, whose errors are the altimeter's white noise, agree with the closed loop's: {test}{delays}; its estimates are the efficient ones and its intervals hold (README)")))
    } else {
        Err(format!("the physics fitted to the logged command and speed disagree with the closed loop's, {test}, so the logged vz or vz_ref is not what the loop acted on"))
    }
}

fn name(s: HeightStructure) -> &'static str {
    s.as_str()
}

impl HeightStructure {
    /// The structure's name as options and results write it.
    pub fn as_str(self) -> &'static str {
        match self {
            HeightStructure::Free => "free",
            HeightStructure::Theory => "theory",
            HeightStructure::Loop => "loop",
            HeightStructure::LoopLag => "loop_lag",
            HeightStructure::Plant => "plant",
            HeightStructure::Best => "best",
        }
    }
}

/// Fits one group of experiments (one, or several jointly) with the chosen structure.
fn fit_group(group: Vec<Prepared>, opts: &HeightOptions) -> Result<HeightFit, IdentifyError> {
    let settings = LmSettings {
        max_iterations: opts.max_iterations,
        ..LmSettings::default()
    };
    let candidates = match opts.structure {
        HeightStructure::Best => vec![
            HeightStructure::Free,
            HeightStructure::Theory,
            HeightStructure::Loop,
        ],
        s => vec![s],
    };
    let joint = group.len() > 1;
    // One kp/m is shared by the rational structures, so jointly they need one kp.
    let one_kp = group.iter().all(|p| p.kp == group[0].kp);
    if joint && !one_kp && opts.structure == HeightStructure::Theory {
        return Err(IdentifyError::InvalidOption {
            name: "structure",
            message: "a joint theory fit shares kp/m, so every log needs the same kp; use loop for logs at different gains".into(),
        });
    }
    let mut fits = Vec::new();
    for s in candidates {
        if joint && (s == HeightStructure::Free || (s == HeightStructure::Theory && !one_kp)) {
            continue;
        }
        // Past the fit's time limit the structures fitted so far are all there is to choose
        // from (the result says the limit was reached).
        if !fits.is_empty() && super::budget::spent() {
            break;
        }
        fits.push(fit_structure(&group, s, opts, &settings)?);
    }
    let (best, why) = choose(&fits);
    let alternatives: Vec<Alternative> = fits
        .iter()
        .map(|f| Alternative {
            structure: f.structure,
            fit_percent: f.fit_percent,
            aic: f.aic,
            delta_aic: f.aic - fits[best].aic,
            mass_kg: f.mass_kg,
            delay_s: f.delay_s,
        })
        .collect();
    // With the noise inside the loop the closed-loop structures' AIC cannot be relied on alone
    // (README); the plant, where the data bear its premise out, takes the place of whichever
    // won, checked against the closed loop's fit.
    let plant = match fits.iter().find(|f| f.structure == HeightStructure::Loop) {
        Some(closed)
            if opts.structure == HeightStructure::Best
                && !matches!(closed.status, FitStatus::Failed { .. }) =>
        {
            Some(plant_in_place_of_loop(&group, opts, &settings, closed))
        }
        _ => None,
    };
    let mut chosen = fits.swap_remove(best);
    if opts.structure == HeightStructure::Best {
        let why = match plant {
            Some(Ok((plant, because))) => {
                chosen = plant;
                format!("plant: {because}; among the closed-loop structures {why}")
            }
            Some(Err(because)) => format!("{why}; the plant was not used: {because}"),
            None => why,
        };
        chosen.alternatives = alternatives;
        chosen.structure_choice = why;
    } else {
        chosen.structure_choice = format!("{} as asked", name(chosen.structure));
    }
    if opts.bootstrap > 0 {
        let why_not = match (chosen.structure, group.as_slice()) {
            (HeightStructure::Loop, [one]) => {
                bootstrap::widen(&mut chosen, one, opts, &settings, opts.bootstrap).err()
            }
            (HeightStructure::Loop, _) => Some("it applies to a single flight's loop fit".into()),
            (s, _) => Some(format!(
                "it applies to the loop structure, and this fit is {}",
                name(s)
            )),
        };
        if let Some(why) = why_not {
            chosen.method.push_str(&format!("; no bootstrap: {why}"));
        }
    }
    Ok(chosen)
}
