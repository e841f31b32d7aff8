//! One fit, whatever produced it: every identification result (and the theoretical models kept
//! beside them) as one typed value, [`Fit`], with what the store, the API and the pages ask of
//! it, so that none of them reads a result by key or re-derives its physics.
//!
//! A stored fit is its kind, a schema version and the variant's JSON ([`Fit::encode`],
//! [`Fit::decode`]); the JSON is the `result` the HTTP API has always answered with.

use super::experiment::DataRef;
use super::height::{HeightFit, Segment};
use super::lenient::from_json;
use super::pitch::{PitchFit, PitchSineOptions, PitchTableOptions, PitchTimeOptions, PointOut};
use super::tf_fit::{TfFit, TfOptions};
use super::{FitStatus, HeightOptions, Param};
use crate::model::height::{HeightLoop, HeightScheme};
use crate::model::pitch::PitchModel;
use crate::model::{ModelError, TransferFunction};
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// The version of the result JSON this build writes. Version 1 is the shape of quadid 0.1,
/// every row written before the version was recorded included.
pub const FIT_SCHEMA_VERSION: i64 = 1;

/// What a model is: one of the fits, or a theoretical model built from parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FitKind {
    Height,
    PitchSine,
    PitchTable,
    PitchTime,
    Tf,
    TheoryHeight,
    TheoryPitch,
}

impl FitKind {
    pub const ALL: [FitKind; 7] = [
        Self::Height,
        Self::PitchSine,
        Self::PitchTable,
        Self::PitchTime,
        Self::Tf,
        Self::TheoryHeight,
        Self::TheoryPitch,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Height => "height",
            Self::PitchSine => "pitch-sine",
            Self::PitchTable => "pitch-table",
            Self::PitchTime => "pitch-time",
            Self::Tf => "tf",
            Self::TheoryHeight => "theory-height",
            Self::TheoryPitch => "theory-pitch",
        }
    }

    pub fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.as_str() == text)
    }

    /// True for the kinds identified from data (the fit routes' kinds).
    pub fn is_fitted(self) -> bool {
        !matches!(self, Self::TheoryHeight | Self::TheoryPitch)
    }

    /// True for the pitch model of eq 48, however it was identified.
    pub fn is_pitch(self) -> bool {
        matches!(
            self,
            Self::PitchSine | Self::PitchTable | Self::PitchTime | Self::TheoryPitch
        )
    }
}

impl std::fmt::Display for FitKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Where a height model's delay sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DelayPlacement {
    /// On the output: e^(−sT)·G(s).
    Output,
    /// Inside the loop, before the plant (the loop structure); the stored system carries it
    /// as a [3/3] Padé approximant.
    InLoop,
}

impl DelayPlacement {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Output => "output",
            Self::InLoop => "in_loop",
        }
    }
}

/// The theoretical height loop (eq 40 or 41) with its ωn and ζ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeightTheory {
    #[serde(rename = "loop")]
    pub height_loop: HeightLoop,
    pub wn: f64,
    pub zeta: f64,
}

/// The theoretical pitch model of eq 48.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PitchTheory {
    pub pitch: PitchModel,
}

/// Every stored model's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "result", rename_all = "kebab-case")]
pub enum Fit {
    Height(HeightFit),
    PitchSine(PitchFit),
    PitchTable(PitchFit),
    PitchTime(TfFit),
    Tf(TfFit),
    TheoryHeight(HeightTheory),
    TheoryPitch(PitchTheory),
}

/// A stored result that this build cannot read.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    #[error("unknown model kind {0:?}")]
    Kind(String),
    #[error("result schema version {0} is newer than this quadid reads ({FIT_SCHEMA_VERSION})")]
    Version(i64),
    #[error("{kind} result: {source}")]
    Json {
        kind: FitKind,
        source: serde_json::Error,
    },
}

/// A quantity as the fits name it (`mass_kg`, `kd`, `wn`, ...), with its value.
pub type Named = (&'static str, f64);

/// The theory a fitted model is set against on its page, and what it is.
#[derive(Debug, Clone)]
pub struct TheoryComparison {
    pub name: &'static str,
    pub description: &'static str,
    pub tf: TransferFunction,
    pub params: Vec<Named>,
}

fn zero_gain() -> TransferFunction {
    TransferFunction::gain(0.0).expect("static gain is valid")
}

impl Fit {
    pub fn kind(&self) -> FitKind {
        match self {
            Fit::Height(_) => FitKind::Height,
            Fit::PitchSine(_) => FitKind::PitchSine,
            Fit::PitchTable(_) => FitKind::PitchTable,
            Fit::PitchTime(_) => FitKind::PitchTime,
            Fit::Tf(_) => FitKind::Tf,
            Fit::TheoryHeight(_) => FitKind::TheoryHeight,
            Fit::TheoryPitch(_) => FitKind::TheoryPitch,
        }
    }

    /// The result as JSON (the `result` of the API), with its kind and schema version.
    pub fn encode(&self) -> (FitKind, i64, Value) {
        let value = match self {
            Fit::Height(f) => serde_json::to_value(f),
            Fit::PitchSine(f) | Fit::PitchTable(f) => serde_json::to_value(f),
            Fit::PitchTime(f) | Fit::Tf(f) => serde_json::to_value(f),
            Fit::TheoryHeight(t) => serde_json::to_value(t),
            Fit::TheoryPitch(t) => serde_json::to_value(t),
        };
        // Every field is a number, string, list or map with string keys: this cannot fail.
        (
            self.kind(),
            FIT_SCHEMA_VERSION,
            value.unwrap_or(Value::Null),
        )
    }

    /// Reads a stored result back: its kind, the version it was written with, its JSON.
    pub fn decode(kind: &str, version: i64, json: &str) -> Result<Fit, DecodeError> {
        let kind = FitKind::parse(kind).ok_or_else(|| DecodeError::Kind(kind.to_string()))?;
        if version > FIT_SCHEMA_VERSION {
            return Err(DecodeError::Version(version));
        }
        let err = |source| DecodeError::Json { kind, source };
        // Version 1 is today's shape; a later version that changes it maps the old rows here.
        Ok(match kind {
            FitKind::Height => Fit::Height(from_json(json).map_err(err)?),
            FitKind::PitchSine => Fit::PitchSine(from_json(json).map_err(err)?),
            FitKind::PitchTable => Fit::PitchTable(from_json(json).map_err(err)?),
            FitKind::PitchTime => Fit::PitchTime(from_json(json).map_err(err)?),
            FitKind::Tf => Fit::Tf(from_json(json).map_err(err)?),
            FitKind::TheoryHeight => Fit::TheoryHeight(from_json(json).map_err(err)?),
            FitKind::TheoryPitch => Fit::TheoryPitch(from_json(json).map_err(err)?),
        })
    }

    /// The system to simulate. A height loop with its delay inside carries the delay as a
    /// [3/3] Padé approximant; a fit that failed before it had a model is a zero gain.
    pub fn model(&self) -> TransferFunction {
        match self {
            Fit::Height(f) => f.model(),
            Fit::PitchSine(f) | Fit::PitchTable(f) => f.model(),
            Fit::PitchTime(f) | Fit::Tf(f) => f.model(),
            Fit::TheoryHeight(t) => t.height_loop.closed_loop().unwrap_or_else(|_| zero_gain()),
            Fit::TheoryPitch(t) => t.pitch.transfer_function().unwrap_or_else(|_| zero_gain()),
        }
    }

    /// The rational part as the fit reports it (`num`, `den` beside `delay_s`): for a height
    /// loop with its delay inside, the loop without it.
    pub fn rational_part(&self) -> TransferFunction {
        let reported = |num: &[f64], den: &[f64]| TransferFunction::new(num.to_vec(), den.to_vec());
        let tf = match self {
            Fit::Height(f) => reported(&f.num, &f.den),
            Fit::PitchSine(f) | Fit::PitchTable(f) => reported(&f.num, &f.den),
            Fit::PitchTime(f) | Fit::Tf(f) => reported(&f.num, &f.den),
            _ => Ok(self.model().rational()),
        };
        tf.unwrap_or_else(|_| self.model().rational())
    }

    /// The delay, inside or outside the loop, s.
    pub fn delay(&self) -> f64 {
        match self {
            Fit::Height(f) => f.delay_s,
            Fit::PitchSine(f) | Fit::PitchTable(f) => f.delay_s,
            Fit::PitchTime(f) | Fit::Tf(f) => f.delay_s,
            Fit::TheoryHeight(_) => 0.0,
            Fit::TheoryPitch(t) => t.pitch.delay,
        }
    }

    /// True when the delay sits inside a height loop (the stored system has its Padé form).
    pub fn delay_in_loop(&self) -> bool {
        matches!(self, Fit::Height(f) if f.delay_placement == DelayPlacement::InLoop)
    }

    /// How the model was obtained, in words.
    pub fn method(&self) -> &str {
        match self {
            Fit::Height(f) => &f.method,
            Fit::PitchSine(f) | Fit::PitchTable(f) => &f.method,
            Fit::PitchTime(f) | Fit::Tf(f) => &f.method,
            Fit::TheoryHeight(_) | Fit::TheoryPitch(_) => "theory",
        }
    }

    /// How the fit ended; none for a theoretical model.
    pub fn status(&self) -> Option<&FitStatus> {
        match self {
            Fit::Height(f) => Some(&f.status),
            Fit::PitchSine(f) | Fit::PitchTable(f) => Some(&f.status),
            Fit::PitchTime(f) | Fit::Tf(f) => Some(&f.status),
            _ => None,
        }
    }

    /// Marks a fit whose [budget](super::budget) ran out while it ran: its status becomes
    /// `time_limit` (a failure stays a failure) and its warnings say why, since some of its
    /// optimiser runs stopped at their best point so far.
    pub fn out_of_budget(&mut self, why: super::budget::Spent) {
        let (status, warnings) = match self {
            Fit::Height(f) => (&mut f.status, Some(&mut f.warnings)),
            Fit::PitchSine(f) | Fit::PitchTable(f) => (&mut f.status, None),
            Fit::PitchTime(f) | Fit::Tf(f) => (&mut f.status, Some(&mut f.warnings)),
            Fit::TheoryHeight(_) | Fit::TheoryPitch(_) => return,
        };
        if !matches!(status, FitStatus::Failed { .. }) {
            *status = FitStatus::TimeLimit;
        }
        if let Some(w) = warnings {
            w.push(format!("{why}: the estimates are the best found so far"));
        }
    }

    /// MATLAB's `compare` fit % of the simulated output, for the time-domain fits.
    pub fn fit_percent(&self) -> Option<f64> {
        match self {
            Fit::Height(f) => Some(f.fit_percent),
            Fit::PitchTime(f) | Fit::Tf(f) => Some(f.fit_percent),
            _ => None,
        }
        .filter(|f| f.is_finite())
    }

    /// The estimated parameters with their 95 % intervals.
    pub fn params(&self) -> &[Param] {
        match self {
            Fit::Height(f) => &f.params,
            Fit::PitchSine(f) | Fit::PitchTable(f) => &f.params,
            Fit::PitchTime(f) | Fit::Tf(f) => &f.params,
            _ => &[],
        }
    }

    /// The correlations of [`params`](Self::params), in their order; empty where the fit
    /// did not estimate its parameters directly or kept none.
    pub fn correlation(&self) -> &[Vec<f64>] {
        match self {
            Fit::Height(f) => &f.correlation,
            Fit::PitchSine(f) | Fit::PitchTable(f) => &f.correlation,
            Fit::PitchTime(f) | Fit::Tf(f) => &f.correlation,
            _ => &[],
        }
    }

    /// What the user should know before trusting the numbers.
    pub fn warnings(&self) -> &[String] {
        match self {
            Fit::Height(f) => &f.warnings,
            Fit::PitchTime(f) | Fit::Tf(f) => &f.warnings,
            _ => &[],
        }
    }

    /// The data the fit used: log, columns, window, in the order of its experiments.
    pub fn data(&self) -> &[DataRef] {
        match self {
            Fit::Height(f) => &f.data,
            Fit::PitchSine(f) | Fit::PitchTable(f) => &f.data,
            Fit::PitchTime(f) | Fit::Tf(f) => &f.data,
            _ => &[],
        }
    }

    /// The windows the fit used (the `window` of the API); none for a theoretical model.
    pub fn windows(&self) -> Option<Vec<[f64; 2]>> {
        match self {
            Fit::Height(f) => Some(f.window.clone()),
            Fit::TheoryHeight(_) | Fit::TheoryPitch(_) => None,
            _ => Some(self.data().iter().map(|d| d.window).collect()),
        }
    }

    /// The fit's own simulated output on experiment `e`, when it kept one.
    pub fn simulation(&self, e: usize) -> Option<&[f64]> {
        match self {
            Fit::Height(f) => f.simulation.get(e).map(Vec::as_slice),
            _ => None,
        }
    }

    /// The output level the fit rested experiment `e` at (its fitted `h0[e]` or `y0[e]`).
    pub fn rest_level(&self, e: usize) -> Option<f64> {
        let (h, y) = (format!("h0[{e}]"), format!("y0[{e}]"));
        self.params()
            .iter()
            .find(|p| p.name == h || p.name == y)
            .map(|p| p.value)
    }

    /// The measured frequency points of a pitch fit.
    pub fn frequency_points(&self) -> &[PointOut] {
        match self {
            Fit::PitchSine(f) | Fit::PitchTable(f) => &f.points,
            _ => &[],
        }
    }

    /// The poles the fit reports (for a height loop, of the loop without its delay).
    pub fn poles(&self) -> Vec<[f64; 2]> {
        match self {
            Fit::Height(f) => f.poles.clone(),
            Fit::PitchSine(f) | Fit::PitchTable(f) => f.poles.clone(),
            Fit::PitchTime(f) | Fit::Tf(f) => f.poles.clone(),
            _ => crate::model::tf::pairs(&self.rational_part().poles()),
        }
    }

    /// Every candidate step of a height fit's logs, kept or rejected and why.
    pub fn segments(&self) -> &[Segment] {
        match self {
            Fit::Height(f) => &f.segments,
            _ => &[],
        }
    }

    /// What the fit chose on its own, and why: (what, the choice), for the page.
    pub fn choices(&self) -> Vec<(&'static str, &str)> {
        let mut out = Vec::new();
        match self {
            Fit::Height(f) => {
                out.push(("structure", f.structure_choice.as_str()));
                if !f.initial_choice.is_empty() {
                    out.push(("initial state", f.initial_choice.as_str()));
                }
                out.push(("noise model", f.noise_model.as_str()));
            }
            Fit::PitchTime(f) | Fit::Tf(f) => {
                out.push(("initial state", f.initial_choice.as_str()));
                out.push(("noise model", f.noise_model.as_str()));
            }
            Fit::PitchSine(f) => {
                if let Some(s) = &f.settle {
                    out.push(("settling time", s.as_str()));
                }
            }
            _ => {}
        }
        out.retain(|(_, v)| !v.is_empty());
        out
    }

    /// Quantities a height fit derives from its parameters, without intervals.
    pub fn derived(&self) -> Vec<Named> {
        match self {
            Fit::Height(f) => vec![
                ("wn", f.wn),
                ("zeta", f.zeta),
                ("kp_over_m", f.kp_over_m),
                ("kd_over_m", f.kd_over_m),
                ("residual_rms", f.residual_rms),
            ],
            Fit::PitchSine(f) | Fit::PitchTable(f) => vec![("wn", f.wn), ("zeta", f.zeta)],
            Fit::PitchTime(f) | Fit::Tf(f) => vec![("residual_rms", f.residual_rms)],
            Fit::TheoryHeight(t) => vec![("wn", t.wn), ("zeta", t.zeta)],
            Fit::TheoryPitch(_) => Vec::new(),
        }
    }

    /// The pitch model of eq 48 the fit gives: its own parameters, or read off a
    /// time-domain fit's system when it has that form.
    pub fn pitch_model(&self) -> Option<PitchModel> {
        match self {
            Fit::PitchSine(f) | Fit::PitchTable(f) => Some(PitchModel {
                k: f.k,
                a: f.a,
                wn: f.wn,
                zeta: f.zeta,
                delay: f.delay_s,
            }),
            Fit::PitchTime(f) | Fit::Tf(f) => {
                PitchModel::from_transfer_function(&self.rational_part()).map(|p| PitchModel {
                    delay: f.delay_s,
                    ..p
                })
            }
            Fit::TheoryPitch(t) => Some(t.pitch),
            _ => None,
        }
    }

    /// The height loop's m, kd and kp (the first log's), from a height fit or a theoretical
    /// height model.
    pub fn height_loop(&self) -> Option<(f64, f64, f64)> {
        match self {
            Fit::Height(f) => Some((f.mass_kg, f.kd, *f.kp.first()?)),
            Fit::TheoryHeight(t) => {
                let lp = &t.height_loop;
                Some((lp.mass, lp.kd, lp.kp))
            }
            _ => None,
        }
    }

    /// The few numbers that tell models of a kind apart.
    pub fn key_parameters(&self) -> Vec<Named> {
        match self {
            Fit::Height(f) => {
                let mut key = vec![("mass_kg", f.mass_kg), ("kd", f.kd), ("delay_s", f.delay_s)];
                if f.lag_s > 0.0 {
                    key.push(("lag_s", f.lag_s));
                }
                key
            }
            Fit::PitchSine(_) | Fit::PitchTable(_) | Fit::PitchTime(_) => {
                match self.pitch_model() {
                    Some(p) => pitch_quantities(&p, true),
                    None => dominant(&self.model()),
                }
            }
            Fit::TheoryHeight(t) => {
                let lp = &t.height_loop;
                vec![("mass", lp.mass), ("kp", lp.kp), ("kd", lp.kd)]
            }
            Fit::TheoryPitch(t) => pitch_quantities(&t.pitch, false),
            Fit::Tf(_) => dominant(&self.model()),
        }
    }

    /// The value of a quantity the theory table names (`mass_kg`, `kd`, `kp`, `wn`, `zeta`,
    /// `k`, `a`), when the fit gives it.
    pub fn identified(&self, key: &str) -> Option<f64> {
        if let Fit::Height(f) = self {
            let value = match key {
                "mass_kg" => f.mass_kg,
                "kd" => f.kd,
                "kp" => *f.kp.first()?,
                "wn" => f.wn,
                "zeta" => f.zeta,
                "delay_s" => f.delay_s,
                _ => return None,
            };
            return Some(value);
        }
        let p = self.pitch_model()?;
        pitch_quantities(&p, true)
            .into_iter()
            .find(|(k, _)| *k == key)
            .map(|(_, v)| v)
    }

    /// The theory a fitted model is set against. Height fits: the report's eq 41 (the
    /// inner-outer loop, figure 2a) from the fitted m and kd at the kp flown, without delay.
    /// Pitch fits: the report's own fit of Table 3 (eq 48, section 4.2). Other kinds: none.
    pub fn theory(&self) -> Option<TheoryComparison> {
        match self.kind() {
            FitKind::Height => {
                let (mass, kd, kp) = self.height_loop()?;
                let lp = HeightLoop::new(mass, kp, kd, HeightScheme::InnerOuter).ok()?;
                let (wn, zeta) = lp.wn_zeta();
                Some(TheoryComparison {
                    name: "theory, eq 41",
                    description: "The report's eq 41, H/Href = (kp/m)/(s² + (kd/m)s + kp/m): the inner-outer height loop \
                                  of figure 2(a) built by block algebra with the fitted m and kd at the kp flown, \
                                  without the delay.",
                    tf: lp.closed_loop().ok()?,
                    params: vec![("mass_kg", mass), ("kd", kd), ("kp", kp), ("wn", wn), ("zeta", zeta)],
                })
            }
            FitKind::PitchSine | FitKind::PitchTable | FitKind::PitchTime => {
                let p = PitchModel::REPORT;
                Some(TheoryComparison {
                    name: "report, eq 48",
                    description: "The report's own fit of Table 3 (section 4.2), G(s) = k(s + a)/(s² + 2ζωn s + ωn²) (eq 48), \
                                  with k = 1.8838, a = 2.8285, ωn = 3.4057 rad/s, ζ = 0.4872 and no delay.",
                    tf: p.transfer_function().ok()?,
                    params: pitch_quantities(&p, false),
                })
            }
            _ => None,
        }
    }
}

fn pitch_quantities(p: &PitchModel, with_delay: bool) -> Vec<Named> {
    let mut out = vec![("k", p.k), ("a", p.a), ("wn", p.wn), ("zeta", p.zeta)];
    if with_delay {
        out.push(("delay_s", p.delay));
    }
    out
}

/// ωn and ζ of the slowest complex pair (or the slowest pole), and the delay when there is one.
fn dominant(tf: &TransferFunction) -> Vec<Named> {
    let damping = tf.damping();
    let complex = damping
        .iter()
        .filter(|d| d.pole[1] > 0.0)
        .min_by(|a, b| a.wn.total_cmp(&b.wn));
    let slowest = complex.or_else(|| damping.iter().min_by(|a, b| a.wn.total_cmp(&b.wn)));
    let mut out: Vec<Named> = slowest
        .map(|d| vec![("wn", d.wn), ("zeta", d.zeta)])
        .unwrap_or_default();
    if tf.delay() > 0.0 {
        out.push(("delay_s", tf.delay()));
    }
    out
}

/// The settings a model was made with, of its kind: what replays it.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum FitSettings {
    Height(HeightOptions),
    PitchSine(PitchSineOptions),
    PitchTable(PitchTableOptions),
    PitchTime(PitchTimeOptions),
    Tf(TfOptions),
    Theory(TheorySpec),
}

impl FitSettings {
    /// Reads stored settings back, by the model's kind.
    pub fn decode(kind: FitKind, json: &str) -> Result<FitSettings, DecodeError> {
        let err = |source| DecodeError::Json { kind, source };
        Ok(match kind {
            FitKind::Height => FitSettings::Height(from_json(json).map_err(err)?),
            FitKind::PitchSine => FitSettings::PitchSine(from_json(json).map_err(err)?),
            FitKind::PitchTable => FitSettings::PitchTable(from_json(json).map_err(err)?),
            FitKind::PitchTime => FitSettings::PitchTime(from_json(json).map_err(err)?),
            FitKind::Tf => FitSettings::Tf(from_json(json).map_err(err)?),
            FitKind::TheoryHeight | FitKind::TheoryPitch => {
                FitSettings::Theory(from_json(json).map_err(err)?)
            }
        })
    }

    /// The reference schedule the fit sampled as its input, when it used one.
    pub fn reference(&self) -> Option<&crate::log::ReferenceSchedule> {
        match self {
            FitSettings::Height(o) => o.reference.as_ref(),
            FitSettings::Tf(o) => o.reference.as_ref(),
            _ => None,
        }
    }
}

/// The physical system a theoretical model describes, as `POST /api/models/theory` takes it.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum TheorySpec {
    Height(HeightSpec),
    Pitch(PitchModelSpec),
}

/// The height loop's parameters: eq 41's inner-outer loop by default, or eq 40's `single`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct HeightSpec {
    pub mass: f64,
    pub kp: f64,
    pub kd: f64,
    #[serde(default)]
    pub scheme: HeightScheme,
}

/// Eq 48's parameters and an optional delay.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PitchModelSpec {
    pub k: f64,
    pub a: f64,
    pub wn: f64,
    pub zeta: f64,
    #[serde(default)]
    pub delay: f64,
}

impl TheorySpec {
    /// The theoretical model and its default name; parameters it cannot be built from are an
    /// error naming them.
    pub fn build(self) -> Result<(Fit, String), ModelError> {
        match self {
            TheorySpec::Height(HeightSpec {
                mass,
                kp,
                kd,
                scheme,
            }) => {
                let lp = HeightLoop::new(mass, kp, kd, scheme)?;
                lp.closed_loop()?;
                let (wn, zeta) = lp.wn_zeta();
                let fit = Fit::TheoryHeight(HeightTheory {
                    height_loop: lp,
                    wn,
                    zeta,
                });
                Ok((fit, format!("height loop m={mass} kp={kp} kd={kd}")))
            }
            TheorySpec::Pitch(PitchModelSpec {
                k,
                a,
                wn,
                zeta,
                delay,
            }) => {
                if !(wn.is_finite() && wn > 0.0) {
                    return Err(ModelError::InvalidParameter {
                        name: "wn",
                        requirement: "finite and > 0 rad/s",
                        value: wn,
                    });
                }
                if !zeta.is_finite() {
                    return Err(ModelError::InvalidParameter {
                        name: "zeta",
                        requirement: "finite",
                        value: zeta,
                    });
                }
                let pitch = PitchModel {
                    k,
                    a,
                    wn,
                    zeta,
                    delay,
                };
                pitch.transfer_function()?;
                let fit = Fit::TheoryPitch(PitchTheory { pitch });
                Ok((fit, format!("pitch k={k} a={a} wn={wn} zeta={zeta}")))
            }
        }
    }
}
