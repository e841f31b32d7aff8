//! Height identification (the report's section 3): H/Href = (kp/m)/(s² + (kd/m)s + kp/m) from
//! step responses with kp known, in three structures.
//!
//! - `free`: b0/(s² + a1 s + a0), as `tfest(data, 2, 0)`; m = kp/b0 as the report computes it.
//! - `theory`: a0/(s² + a1 s + a0), the numerator tied to the constant term (eq 41).
//! - `loop`: m·s²·H = e^(−sT)·(kp·(Href − H) − kd·s·H), the delay inside the loop where the
//!   radio link puts it, the controller evaluated at the log's sample times and its output held
//!   (as it runs); m, kd and T are fitted directly (see [`loop_sim`]).
//!
//! With a delay, `free` and `theory` put it on the output (e^(−sT)·G), which a loop delay is not:
//! a 2-pole model with an output dead time then fits well but puts the mass low. Only `loop`
//! gives the mass as physics means it. The default (`best`) fits all three and keeps the one
//! with the lowest AIC, N·ln(SSE/N) + 2p, and says so.

use super::experiment::{self, DataRef, Saturation};
use super::lm::{self, LmReport, LmSettings};
use super::stats::{self, derived_std_error, t_quantile_975};
use super::tf_fit::{self, status_text, Structure};
use super::{DelayOption, Experiment, IdentifyError, Param};
use crate::log::FlightLog;
use crate::model::tf::{pairs, TransferFunction};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

pub mod loop_sim;

/// Which height model to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum HeightStructure {
    Free,
    Theory,
    Loop,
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
            "best" => Ok(Self::Best),
            _ => Err(format!("expected free, theory, loop or best, got {s:?}")),
        }
    }
}

/// Options of `quadid fit height`, with the CLI's names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeightOptions {
    /// The outer gain of each log (one value for all, or one per log).
    pub kp: Vec<f64>,
    pub time: String,
    pub input: String,
    pub output: String,
    /// A schedule `value@time,...` when the reference is not logged.
    pub reference: Option<String>,
    pub window: Option<[f64; 2]>,
    pub structure: HeightStructure,
    pub delay: DelayOption,
    pub joint: bool,
    /// The vertical-speed reference limit, m/s.
    pub vz_max: f64,
    /// A logged vertical-speed reference column for the saturation check (default: `vz_ref`
    /// when the log has one, else kp·(h_ref − h)).
    pub vz_ref: Option<String>,
    pub max_iterations: usize,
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
            structure: HeightStructure::Best,
            delay: DelayOption::Estimate,
            joint: false,
            vz_max: 1.0,
            vz_ref: None,
            max_iterations: LmSettings::default().max_iterations,
        }
    }
}

/// The result of a height fit: the model, its physical parameters with 95 % intervals, and its
/// provenance.
#[derive(Debug, Clone, Serialize)]
pub struct HeightFit {
    pub kind: &'static str,
    pub structure: HeightStructure,
    pub kp: Vec<f64>,
    pub num: Vec<f64>,
    pub den: Vec<f64>,
    pub delay_s: f64,
    /// `output` (e^(−sT)·G) or `in_loop`.
    pub delay_placement: &'static str,
    pub kp_over_m: f64,
    pub kd_over_m: f64,
    pub mass_kg: f64,
    pub kd: f64,
    pub wn: f64,
    pub zeta: f64,
    pub poles: Vec<[f64; 2]>,
    pub fit_percent: f64,
    pub residual_rms: f64,
    pub aic: f64,
    pub ci95: BTreeMap<String, [f64; 2]>,
    pub params: Vec<Param>,
    pub window: Vec<[f64; 2]>,
    pub saturated: bool,
    pub saturation: Vec<Saturation>,
    /// Median sample time of the (first) window, s.
    pub sample_time_s: f64,
    pub status: String,
    pub iterations: usize,
    pub alternatives: Vec<Alternative>,
    pub method: String,
    pub settings: HeightOptions,
    pub data: Vec<DataRef>,
    /// The simulated output on each window's time grid, for plots beside the measurement.
    pub simulation: Vec<Vec<f64>>,
}

/// Another structure tried for `best`, with how well it did.
#[derive(Debug, Clone, Serialize)]
pub struct Alternative {
    pub structure: HeightStructure,
    pub fit_percent: f64,
    pub aic: f64,
    pub mass_kg: f64,
    pub delay_s: f64,
}

impl HeightFit {
    /// The identified H/Href. For the loop structure the in-loop delay is replaced by its
    /// [3/3] Padé approximant, so the result is rational and can be simulated anywhere.
    /// For the loop structure (joint fits included) the model is the loop at the first log's
    /// kp. A model that cannot be built (only after a failed fit) is a zero gain.
    pub fn model(&self) -> TransferFunction {
        let fallback = || TransferFunction::gain(0.0).expect("static gain is valid");
        if self.delay_placement == "in_loop" {
            // The fitted controller is sampled and its output held, which lags it by about half
            // a sample more than T: the continuous model carries T + dt/2 in the loop.
            let kp = self.kp.first().copied().unwrap_or(1.0);
            let dt = self.sample_time_s;
            return loop_sim::padé_closed_loop(self.mass_kg, self.kd, kp, self.delay_s + 0.5 * dt)
                .unwrap_or_else(|_| fallback());
        }
        TransferFunction::with_delay(self.num.clone(), self.den.clone(), self.delay_s)
            .unwrap_or_else(|_| fallback())
    }
    pub fn kind(&self) -> &'static str {
        self.kind
    }
}

/// `quadid fit height`: each log in turn, or jointly (one m and kd for all) with `joint`.
pub fn fit_height(
    logs: &[FlightLog],
    opts: &HeightOptions,
) -> Result<Vec<HeightFit>, IdentifyError> {
    let kps = gains(opts, logs.len())?;
    let mut prepared = Vec::new();
    for (log, &kp) in logs.iter().zip(&kps) {
        prepared.push(prepare(log, opts, kp)?);
    }
    if opts.joint {
        if opts.structure == HeightStructure::Free {
            return Err(IdentifyError::InvalidOption {
                name: "structure",
                message: "the free structure shares no physical parameter across logs; use theory, loop or best with --joint".into(),
            });
        }
        return Ok(vec![fit_group(prepared, opts)?]);
    }
    prepared
        .into_iter()
        .map(|p| fit_group(vec![p], opts))
        .collect()
}

/// One experiment with its gain and saturation check.
struct Prepared {
    exp: Experiment,
    data: DataRef,
    kp: f64,
    saturation: Saturation,
}

fn gains(opts: &HeightOptions, logs: usize) -> Result<Vec<f64>, IdentifyError> {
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

fn prepare(log: &FlightLog, opts: &HeightOptions, kp: f64) -> Result<Prepared, IdentifyError> {
    let window = match opts.window {
        Some(w) => w,
        None => {
            let (r, _) = experiment::reference(log, &opts.input, opts.reference.as_deref())?;
            experiment::height_step_window(log.name(), log.time(), &r, log.column(&opts.output)?)?
        }
    };
    let (exp, data) = experiment::select(
        log,
        &opts.input,
        &opts.output,
        opts.reference.as_deref(),
        Some(window),
    )?;
    // A logged vertical-speed reference is the better saturation check: it is what the drone
    // was actually sent. It is used when named, or when the log has a `vz_ref` column.
    let vz_col = opts.vz_ref.clone().or_else(|| {
        log.column_names()
            .contains(&"vz_ref")
            .then(|| "vz_ref".to_string())
    });
    let vz = match &vz_col {
        Some(c) => {
            let col = log.column(c)?;
            let t = log.time();
            Some(
                (0..t.len())
                    .filter(|&k| t[k] >= exp.time[0] && t[k] <= exp.time[exp.time.len() - 1])
                    .map(|k| col[k])
                    .collect::<Vec<_>>(),
            )
        }
        None => None,
    };
    let logged = vz_col.as_deref().zip(vz.as_deref());
    let saturation = experiment::saturation(&exp, kp, opts.vz_max, logged);
    Ok(Prepared {
        exp,
        data,
        kp,
        saturation,
    })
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
        fits.push(fit_structure(&group, s, opts, &settings)?);
    }
    // A failed fit never wins; among the rest the lowest AIC does.
    let failed = |f: &HeightFit| f.status.starts_with("failed");
    let best = (0..fits.len())
        .min_by(|&a, &b| {
            (failed(&fits[a]), fits[a].aic)
                .partial_cmp(&(failed(&fits[b]), fits[b].aic))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .unwrap_or(0);
    let alternatives: Vec<Alternative> = fits
        .iter()
        .map(|f| Alternative {
            structure: f.structure,
            fit_percent: f.fit_percent,
            aic: f.aic,
            mass_kg: f.mass_kg,
            delay_s: f.delay_s,
        })
        .collect();
    let mut chosen = fits.swap_remove(best);
    if opts.structure == HeightStructure::Best {
        chosen.alternatives = alternatives;
    }
    Ok(chosen)
}

fn aic(sse: f64, n: usize, p: usize) -> f64 {
    let n = n.max(1) as f64;
    n * (sse / n).max(1e-300).ln() + 2.0 * p as f64
}

fn fit_structure(
    group: &[Prepared],
    s: HeightStructure,
    opts: &HeightOptions,
    settings: &LmSettings,
) -> Result<HeightFit, IdentifyError> {
    match s {
        HeightStructure::Loop => fit_loop(group, opts, settings),
        _ => fit_rational(group, s, opts, settings),
    }
}

/// `free` and `theory`, through the general engine; the physical quantities are derived.
fn fit_rational(
    group: &[Prepared],
    s: HeightStructure,
    opts: &HeightOptions,
    settings: &LmSettings,
) -> Result<HeightFit, IdentifyError> {
    let exps: Vec<Experiment> = group.iter().map(|p| p.exp.clone()).collect();
    let structure = Structure {
        poles: 2,
        zeros: 0,
        delay: opts.delay,
        unit_dc_gain: s == HeightStructure::Theory,
    };
    let est = tf_fit::estimate(&exps, &structure, settings)?;
    let th = &est.lm.theta;
    let kp = group[0].kp;
    // θ = [b0, a1, a0, ...] (free) or [a1, a0, ...] (theory).
    let (ib0, ia1, ia0) = if s == HeightStructure::Free {
        (Some(0), 1, 2)
    } else {
        (None, 0, 1)
    };
    let b0 = ib0.map_or(th[ia0], |i| th[i]);
    let a1 = th[ia1];
    let mass = kp / b0;
    let cov = stats::covariance(&est.lm.jacobian, est.lm.sse);
    let dof = est.lm.residuals.len().saturating_sub(th.len());
    let mut grad_m = vec![0.0; th.len()];
    grad_m[ib0.unwrap_or(ia0)] = -kp / (b0 * b0);
    let mut grad_kd = vec![0.0; th.len()];
    grad_kd[ia1] = kp / b0;
    grad_kd[ib0.unwrap_or(ia0)] += -a1 * kp / (b0 * b0);
    let mut params = tf_fit::theta_params(&names(s, opts.delay, exps.len()), &est.lm);
    let t = t_quantile_975(dof);
    params.push(Param::new(
        "mass_kg",
        mass,
        derived_std_error(cov.as_ref(), &grad_m),
        t,
    ));
    params.push(Param::new(
        "kd",
        a1 * mass,
        derived_std_error(cov.as_ref(), &grad_kd),
        t,
    ));
    // kp/m is read from the numerator, as the report computes the mass; the denominator is
    // the fitted one (for `free` its constant term need not equal the numerator).
    let phys = Physical {
        kp_over_m: b0,
        kd_over_m: a1,
        mass,
        kd: a1 * mass,
        delay: est.model.delay(),
    };
    Ok(assemble(
        group,
        s,
        opts,
        &est.lm,
        est.fit_percent,
        (est.model.num().to_vec(), est.model.den().to_vec()),
        phys,
        params,
        est.predictions,
        "output",
    ))
}

fn names(s: HeightStructure, delay: DelayOption, experiments: usize) -> Vec<String> {
    let mut n: Vec<String> = match s {
        // The reported kp/m of the free model is its numerator b0 (as the report reads it).
        HeightStructure::Free => vec!["kp_over_m".into(), "kd_over_m".into(), "a0".into()],
        _ => vec!["kd_over_m".into(), "kp_over_m".into()],
    };
    if delay == DelayOption::Estimate {
        n.push("delay_s".into());
    }
    n.extend((0..experiments).map(|e| format!("h0[{e}]")));
    n
}

/// The physical reading of a fitted model.
struct Physical {
    kp_over_m: f64,
    kd_over_m: f64,
    mass: f64,
    kd: f64,
    delay: f64,
}

#[allow(clippy::too_many_arguments)]
fn assemble(
    group: &[Prepared],
    s: HeightStructure,
    opts: &HeightOptions,
    lm: &LmReport,
    fit_percent: f64,
    (num, den): (Vec<f64>, Vec<f64>),
    phys: Physical,
    params: Vec<Param>,
    simulation: Vec<Vec<f64>>,
    placement: &'static str,
) -> HeightFit {
    let g = TransferFunction::new(num.clone(), den.clone()).ok();
    // ωn and ζ of the fitted characteristic polynomial s² + d1 s + d0.
    let wn = den[2].sqrt();
    let zeta = den[1] / (2.0 * wn);
    let n = lm.residuals.len();
    HeightFit {
        kind: "height",
        structure: s,
        kp: group.iter().map(|p| p.kp).collect(),
        num,
        den,
        delay_s: phys.delay,
        delay_placement: placement,
        kp_over_m: phys.kp_over_m,
        kd_over_m: phys.kd_over_m,
        mass_kg: phys.mass,
        kd: phys.kd,
        wn,
        zeta,
        poles: g.map(|g| pairs(&g.poles())).unwrap_or_default(),
        fit_percent,
        residual_rms: (lm.sse / n.max(1) as f64).sqrt(),
        aic: aic(lm.sse, n, lm.theta.len()),
        ci95: params.iter().map(|p| (p.name.clone(), p.ci95)).collect(),
        params,
        window: group.iter().map(|p| p.data.window).collect(),
        saturated: group.iter().any(|p| p.saturation.saturated),
        saturation: group.iter().map(|p| p.saturation.clone()).collect(),
        sample_time_s: group[0].exp.sample_time(),
        status: status_text(&lm.status),
        iterations: lm.iterations,
        alternatives: Vec::new(),
        method: method_text(s, opts.delay),
        settings: opts.clone(),
        data: group.iter().map(|p| p.data.clone()).collect(),
        simulation,
    }
}

fn method_text(s: HeightStructure, delay: DelayOption) -> String {
    let what = match s {
        HeightStructure::Free => "free 2-pole model b0/(s^2+a1 s+a0), delay on the output",
        HeightStructure::Theory => "theory model (kp/m)/(s^2+(kd/m)s+kp/m), delay on the output",
        _ => "physical loop m s^2 H = e^(-sT)(kp(Href-H) - kd s H), controller at the log's sample times",
    };
    format!("{what}; delay {delay}; output error by bounded Levenberg-Marquardt (Clarabel QP steps) from an SVF least-squares start")
}

/// The loop structure: θ = [m, kd, T?, h0 per experiment].
fn fit_loop(
    group: &[Prepared],
    opts: &HeightOptions,
    settings: &LmSettings,
) -> Result<HeightFit, IdentifyError> {
    // Start from the theory structure of the first log (its kd/m, kp/m give m and kd, and a
    // single log has a single kp); the delay from a grid.
    let theory = fit_rational(
        &group[..1],
        HeightStructure::Theory,
        &HeightOptions {
            delay: DelayOption::None,
            ..opts.clone()
        },
        settings,
    )?;
    let problem =
        loop_sim::LoopProblem::new(group.iter().map(|p| (&p.exp, p.kp)).collect(), opts.delay);
    let theta0 = problem.initial(
        theory.mass_kg,
        theory.kd,
        group.iter().map(|p| p.exp.output[0]).collect(),
    );
    let (lower, upper) = problem.bounds();
    let lm = lm::minimize(&problem, &theta0, &lower, &upper, settings);
    let (mass, kd, delay) = problem.physical(&lm.theta);
    let simulation = problem.simulate_all(&lm.theta);
    let exps: Vec<Experiment> = group.iter().map(|p| p.exp.clone()).collect();
    let fit_percent = tf_fit::joint_fit_percent(&exps, &simulation);
    let se = stats::standard_errors(&lm.jacobian, lm.sse);
    let t = t_quantile_975(lm.residuals.len().saturating_sub(lm.theta.len()));
    let params: Vec<Param> = problem
        .names()
        .iter()
        .zip(&lm.theta)
        .zip(&se)
        .map(|((n, v), s)| Param::new(n, *v, *s, t))
        .collect();
    let kp = group[0].kp;
    let phys = Physical {
        kp_over_m: kp / mass,
        kd_over_m: kd / mass,
        mass,
        kd,
        delay,
    };
    Ok(assemble(
        group,
        HeightStructure::Loop,
        opts,
        &lm,
        fit_percent,
        (vec![kp / mass], vec![1.0, kd / mass, kp / mass]),
        phys,
        params,
        simulation,
        "in_loop",
    ))
}
