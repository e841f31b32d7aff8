//! Fitting each height structure: the rational ones through the general engine with their
//! physical reading derived, the loop through its own simulator; and the report they share.

use super::*;
use crate::identify::lm::Residuals;

/// The fit's error terms: the output errors' SSE (for the RMS), the prediction errors' SSE
/// and the number of noise parameters (for the AIC).
pub(super) struct Errors {
    raw_sse: f64,
    sse: f64,
    n: usize,
    noise: NoiseModel,
}

/// The error terms of a fit whose residuals are white (no noise model).
pub(super) fn white_errors(lm: &LmReport) -> Errors {
    let n = lm.residuals.len();
    Errors {
        raw_sse: lm.sse,
        sse: lm.sse,
        n,
        noise: NoiseModel {
            blocks: vec![n],
            ar: vec![Vec::new()],
        },
    }
}

fn aic(sse: f64, n: usize, p: usize) -> f64 {
    let n = n.max(1) as f64;
    n * (sse / n).max(1e-300).ln() + 2.0 * p as f64
}

pub(super) fn fit_structure(
    group: &[Prepared],
    s: HeightStructure,
    opts: &HeightOptions,
    settings: &LmSettings,
) -> Result<HeightFit, IdentifyError> {
    match s {
        HeightStructure::Loop => fit_loop(group, opts, settings, false, true),
        HeightStructure::LoopLag => fit_loop(group, opts, settings, true, true),
        HeightStructure::Plant => super::plant::fit_plant(group, opts, settings),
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
    let (initial, why) = match opts.initial {
        InitialCondition::Estimate => (
            InitialCondition::Estimate,
            "estimate, as asked: the model's state at each window's first sample fitted (x0[e])",
        ),
        InitialCondition::Rest => (
            InitialCondition::Rest,
            "rest, as asked: the model at rest at each window's first input",
        ),
        _ => (
            InitialCondition::Rest,
            "auto: rest, the model at rest at each window's first input (every window the segment finder keeps starts in 1 s of rest before its step)",
        ),
    };
    let est = tf_fit::estimate(&exps, &rational_structure(s, opts, initial), settings)?;
    let (phys, params, correlation) =
        mass_and_kd(&est, s, group[0].kp, &names(s, opts.delay, exps.len()));
    let errors = Errors {
        raw_sse: est.raw_sse,
        sse: est.lm.sse,
        n: est.lm.residuals.len(),
        noise: est.noise.clone(),
    };
    let mut fit = assemble(
        group,
        s,
        opts,
        &est.lm,
        &errors,
        est.fit_percent,
        (est.model.num().to_vec(), est.model.den().to_vec()),
        phys,
        params,
        est.predictions,
        DelayPlacement::Output,
    );
    fit.correlation = correlation;
    fit.initial = initial;
    fit.initial_choice = why.into();
    Ok(fit)
}

/// The free or theory structure as a transfer-function fit: two poles, no zero, the delay on
/// the output.
fn rational_structure(
    s: HeightStructure,
    opts: &HeightOptions,
    initial: InitialCondition,
) -> Structure {
    Structure {
        poles: 2,
        zeros: 0,
        delay: opts.delay,
        unit_dc_gain: s == HeightStructure::Theory,
        // b0 = kp/m: a negative value would be a negative mass.
        nonnegative_gain: true,
        noise: opts.noise,
        initial,
    }
}

/// m = kp/b0 and kd = a1·m from the fitted coefficients, with their intervals by the delta
/// method, after the fitted parameters' own; and the correlations of all of them (the derived
/// two by the delta method too), for the uncertainty bands.
fn mass_and_kd(
    est: &tf_fit::Estimate,
    s: HeightStructure,
    kp: f64,
    names: &[String],
) -> (Physical, Vec<Param>, Vec<Vec<f64>>) {
    let th = &est.lm.theta;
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
    let mut grad_m = vec![0.0; th.len()];
    grad_m[ib0.unwrap_or(ia0)] = -kp / (b0 * b0);
    let mut grad_kd = vec![0.0; th.len()];
    grad_kd[ia1] = kp / b0;
    grad_kd[ib0.unwrap_or(ia0)] += -a1 * kp / (b0 * b0);
    let mut params = tf_fit::theta_params(names, &est.lm);
    let t = est.lm.t_975();
    params.push(Param::of(
        "mass_kg",
        mass,
        derived_std_error(cov.as_ref(), &grad_m),
        t,
    ));
    params.push(Param::of(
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
    let correlation = cov
        .as_ref()
        .map(|c| stats::correlation_of(&stats::with_derived(c, &[grad_m, grad_kd])))
        .unwrap_or_default();
    (phys, params, correlation)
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
pub(super) struct Physical {
    pub(super) kp_over_m: f64,
    pub(super) kd_over_m: f64,
    pub(super) mass: f64,
    pub(super) kd: f64,
    pub(super) delay: f64,
}

#[allow(clippy::too_many_arguments)]
pub(super) fn assemble(
    group: &[Prepared],
    s: HeightStructure,
    opts: &HeightOptions,
    lm: &LmReport,
    errors: &Errors,
    fit_percent: f64,
    (num, den): (Vec<f64>, Vec<f64>),
    phys: Physical,
    params: Vec<Param>,
    simulation: Vec<Vec<f64>>,
    placement: DelayPlacement,
) -> HeightFit {
    let g = TransferFunction::new(num.clone(), den.clone()).ok();
    // ωn and ζ of the fitted characteristic polynomial s² + d1 s + d0.
    let wn = den[2].sqrt();
    let zeta = den[1] / (2.0 * wn);
    let n = errors.n;
    HeightFit {
        kind: FitKind::Height,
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
        lag_s: 0.0,
        wn,
        zeta,
        poles: g.map(|g| pairs(&g.poles())).unwrap_or_default(),
        fit_percent,
        residual_rms: (errors.raw_sse / n.max(1) as f64).sqrt(),
        aic: aic(errors.sse, n, lm.theta.len() + errors.noise.parameters()),
        noise_model: errors.noise.describe(),
        noise_ar: errors.noise.kept(),
        ci95: params.iter().map(|p| (p.name.clone(), p.ci95)).collect(),
        params,
        correlation: Vec::new(),
        window: group.iter().map(|p| p.data.window).collect(),
        segments: Vec::new(),
        warnings: Vec::new(),
        saturated: group.iter().any(|p| p.saturation.saturated),
        saturation: group.iter().map(|p| p.saturation.clone()).collect(),
        sample_time_s: group[0].exp.sample_time(),
        status: lm.status.clone(),
        iterations: lm.iterations,
        alternatives: Vec::new(),
        structure_choice: String::new(),
        initial: InitialCondition::Rest,
        initial_choice: String::new(),
        method: method_text(s, opts.delay),
        settings: opts.clone(),
        data: group.iter().map(|p| p.data.clone()).collect(),
        simulation,
        consistency: None,
    }
}

fn method_text(s: HeightStructure, delay: DelayOption) -> String {
    let what = match s {
        HeightStructure::Free => "free 2-pole model b0/(s^2+a1 s+a0), delay on the output",
        HeightStructure::Theory => "theory model (kp/m)/(s^2+(kd/m)s+kp/m), delay on the output",
        HeightStructure::Plant => "the drone's plant m s^2 H = e^(-sT)(vz_ref - kd vz) on the logged command and speed, linear least squares over a delay grid refined by Levenberg-Marquardt; white errors (the altimeter's own)",
        HeightStructure::LoopLag => "physical loop with the speed loop's lag, m s^2 (tau s + 1) H = e^(-sT)(kp(Href-H) - kd s H), controller at the log's sample times",
        _ => "physical loop m s^2 H = e^(-sT)(kp(Href-H) - kd s H), controller at the log's sample times",
    };
    format!("{what}; delay {delay}; output error by bounded Levenberg-Marquardt (Clarabel QP steps) from an SVF least-squares start; the mass's 95 % interval on the log scale, m exp(+-t se/m), positive however wide")
}

/// A loop fit: its problem, its prediction-error fit, and the weight it gave the measured
/// speeds (None: heights only).
type LoopEstimate<'a> = (loop_sim::LoopProblem<'a>, PemReport, Option<f64>);

/// The loop's fit over `group` (see [`loop_estimate_started`] for its start).
pub(super) fn loop_estimate<'a>(
    group: &'a [Prepared],
    opts: &HeightOptions,
    settings: &LmSettings,
    lag: bool,
) -> Result<LoopEstimate<'a>, IdentifyError> {
    loop_estimate_started(group, opts, settings, lag).map(|(fit, _)| fit)
}

/// [`loop_estimate`] with the state its windows start in (`rest` or `estimate`) and why.
///
/// `auto` fits both and keeps rest unless the fitted start lowers the AIC of the heights'
/// prediction errors (their noise model's parameters counted) by more than 2, window by window
/// in a joint fit ([`window_aics`]), which is then fitted once more with the start where it
/// pays (all or none covered the joint heights-only mass 90 % on 100 sets of simulated
/// flights, `SEED0=50000`; window by window, 94 %). With the noise
/// inside the loop the drone is never quite at rest when a window starts; taken at rest, the
/// start's transient is read as noise, and the level of the speed's noise that the
/// heights-only intervals rest on comes out too low. Over 600 simulated whole flights per kp
/// (`examples/coverage.rs`, "loop, Ar, heights only") the mass intervals covered 93.2 % at kp
/// 0.5 and 1 from rest (90.7 and 92.3 % on 300 other flights), and 95.2 and 94.7 % (94.0 and
/// 93.3 %) with `auto`; fitting the start always covered 96.3 and 96.7 %, and wider than it
/// needs with the speed logged (up to 98 %).
///
/// The criterion is not the simulated output's AIC, which the transfer-function fits use
/// ([`tf_fit`]'s `choose_initial`, for records that start mid-run): here the output errors are
/// the loop's coloured noise, over which a white-noise AIC over-counts the start's two
/// parameters (on three of the four real flights of `tests/real_logs.rs` it chose the start,
/// by 14 to 45, with the start's estimates within one standard error of rest; the prediction
/// errors' AIC keeps rest on all four, by 0.6 to 4.2).
fn loop_estimate_started<'a>(
    group: &'a [Prepared],
    opts: &HeightOptions,
    settings: &LmSettings,
    lag: bool,
) -> Result<(LoopEstimate<'a>, (InitialCondition, String)), IdentifyError> {
    // `from`: the fit from rest, whose estimate (the start at rest) a fit of the start starts
    // from, so that it never fits worse than the rest it contains.
    let one = |starts: Vec<bool>,
               from: Option<&[f64]>|
     -> Result<LoopEstimate<'a>, IdentifyError> {
        let problem =
            loop_sim::LoopProblem::new(group.iter().map(|p| (&p.exp, p.kp)).collect(), opts.delay)
                .sharing(opts.share())
                .with_lag(lag)
                .with_starts(starts);
        let (lower, upper) = problem.bounds();
        let theta0 = match from {
            Some(rest) => {
                let mut th = rest.to_vec();
                th.resize(lower.len(), 0.0);
                th
            }
            None => loop_start(&problem, group, opts, settings)?,
        };
        let white = opts.noise == NoiseKind::White;
        let heights_only = noise::minimize(&problem, &theta0, &lower, &upper, settings, white);
        let (pem, speed_weight) = refit_with_speeds(&problem, group, heights_only, settings, white);
        Ok((problem, pem, speed_weight))
    };
    let n = group.len();
    match opts.initial {
        InitialCondition::Rest => one(vec![false; n], None).map(|fit| {
            let why = "rest, as asked: the loop at rest at each window's first sample";
            (fit, (InitialCondition::Rest, why.into()))
        }),
        InitialCondition::Estimate => one(vec![true; n], None).map(|fit| {
            let why = "estimate, as asked: each window's height off its rest level and speed at its first sample fitted (x0[e][0], x0[e][1])";
            (fit, (InitialCondition::Estimate, why.into()))
        }),
        _ => {
            let rest = one(vec![false; n], None)?;
            let all = one(vec![true; n], Some(&rest.1.lm.theta))?;
            let (at_rest, started) = (window_aics(&rest), window_aics(&all));
            let starts: Vec<bool> = match (&at_rest, &started) {
                (Some(r), Some(a)) => r.iter().zip(a).map(|(r, a)| *a < *r - 2.0).collect(),
                _ => vec![false; n],
            };
            let figures = match (&at_rest, &started) {
                (Some(r), Some(a)) if n == 1 => format!("rest {:.1}, estimate {:.1}", r[0], a[0]),
                (Some(r), Some(a)) => r
                    .iter()
                    .zip(a)
                    .enumerate()
                    .map(|(e, (r, a))| format!("window {e}: rest {r:.1}, estimate {a:.1}"))
                    .collect::<Vec<_>>()
                    .join("; "),
                _ => "a fit failed".into(),
            };
            let taken = starts.iter().filter(|s| **s).count();
            let chosen = match taken {
                0 => "rest".to_string(),
                k if k == n => "estimate".to_string(),
                _ => format!(
                    "estimate for window {} and rest for the others",
                    (0..n)
                        .filter(|e| starts[*e])
                        .map(|e| e.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            };
            let why = format!(
                "auto: {chosen} (AIC of the heights' prediction errors: {figures}; a window's height off its rest level and speed at its first sample, x0[e][0] and x0[e][1], fitted only where that lowers its AIC by more than 2)"
            );
            let initial = if taken > 0 {
                InitialCondition::Estimate
            } else {
                InitialCondition::Rest
            };
            let fit = match taken {
                0 => rest,
                k if k == n => all,
                _ => one(starts, Some(&rest.1.lm.theta))?,
            };
            Ok((fit, (initial, why)))
        }
    }
}

/// The AIC of each window's heights' prediction errors, its noise model and its start (when
/// fitted) counted: n ln(SSE/n) + 2 (AR order + 2 for a start). The parameters the windows
/// share cancel between two fits of the same windows. None for a failed fit.
fn window_aics((problem, pem, _): &LoopEstimate) -> Option<Vec<f64>> {
    if matches!(pem.lm.status, FitStatus::Failed { .. }) {
        return None;
    }
    let (_, raw, noise) = heights_prediction_errors(problem, pem, &pem.lm.theta);
    let mut at = 0;
    Some(
        noise
            .blocks
            .iter()
            .enumerate()
            .map(|(e, &len)| {
                let sse: f64 = raw[at..at + len].iter().map(|r| r * r).sum();
                at += len;
                let params = noise.ar[e].len() + 2 * usize::from(problem.starts()[e]);
                aic(sse, len, params)
            })
            .collect(),
    )
}

/// The loop structure's estimate with the prediction errors' intervals alone, for the full
/// bootstrap's refits, which need the estimate only (each would otherwise pay for the
/// fed-back intervals it throws away).
pub(super) fn fit_loop_estimate(
    group: &[Prepared],
    opts: &HeightOptions,
    settings: &LmSettings,
) -> Result<HeightFit, IdentifyError> {
    fit_loop(group, opts, settings, false, false)
}

/// The loop structures: θ = [m, kd (one or per flight), T? (one or per flight), τ (with
/// `lag`), h0 per experiment]; with `fed_back`, their intervals widened to the loop's own
/// noise fed back ([`widen_to_fed_back`]).
fn fit_loop(
    group: &[Prepared],
    opts: &HeightOptions,
    settings: &LmSettings,
    lag: bool,
    fed_back: bool,
) -> Result<HeightFit, IdentifyError> {
    let ((problem, pem, speed_weight), started) =
        loop_estimate_started(group, opts, settings, lag)?;
    let lm = &pem.lm;
    let first = problem.physics(&lm.theta, 0);
    let (mass, kd, delay) = (first.mass, first.kd, first.delay);
    let simulation = problem.simulate_all(&lm.theta);
    let exps: Vec<Experiment> = group.iter().map(|p| p.exp.clone()).collect();
    let fit_percent = tf_fit::joint_fit_percent(&exps, &simulation);
    let mut se = interval_errors(lm, &pem.noise, opts.noise);
    let fed_back = if fed_back {
        widen_to_fed_back(&problem, group, &pem, speed_weight, opts.noise, &mut se)
    } else {
        None
    };
    let mut params = tf_fit::params_with(&problem.names(), lm, &se);
    if let Some(Ok(FedBackWidening { t, widened, .. })) = &fed_back {
        for ((q, t), _) in params.iter_mut().zip(t).zip(widened).filter(|(_, w)| **w) {
            let base = q.t();
            if let Some(t) = t.filter(|t| *t > base || !base.is_finite()) {
                *q = q.with_error(q.std_error, t);
            }
        }
    }
    let kp = group[0].kp;
    let phys = Physical {
        kp_over_m: kp / mass,
        kd_over_m: kd / mass,
        mass,
        kd,
        delay,
    };
    let errors = height_errors(&problem, &pem, &lm.theta);
    let structure = if lag {
        HeightStructure::LoopLag
    } else {
        HeightStructure::Loop
    };
    let mut fit = assemble(
        group,
        structure,
        opts,
        lm,
        &errors,
        fit_percent,
        (vec![kp / mass], vec![1.0, kd / mass, kp / mass]),
        phys,
        params,
        simulation,
        DelayPlacement::InLoop,
    );
    fit.lag_s = first.lag;
    (fit.initial, fit.initial_choice) = started;
    if fit.initial == InitialCondition::Estimate {
        fit.method.push_str("; each window's start fitted: its height off the rest level and its speed at the first sample, the command in flight through the delay the one they call for");
    }
    if lag {
        // To first order a small lag acts as a delay of the same length, so near τ = 0 the
        // two cannot be told apart and the intervals widen or stop being finite.
        if let Some(p) = fit.param("lag_s") {
            if !(p.ci95[0] > 0.0 && p.ci95[1].is_finite()) {
                fit.warnings.push(format!(
                    "the lag of the speed loop is not resolved (tau = {:.3} s, 95 % interval {:.3} .. {:.3}): to first order a lag is one more delay, and these data do not tell them apart; the loop structure without a lag is enough",
                    p.value, p.ci95[0], p.ci95[1]
                ));
            }
        }
    }
    if group.len() > 1 && opts.share() != loop_sim::Share::ALL {
        fit.method.push_str(&format!(
            "; the flights share {}, the rest is fitted per flight (kd and delay_s are the first flight's)",
            opts.share()
        ));
    }
    fit.noise_model = pem.noise.describe();
    fit.correlation = stats::correlation(&lm.jacobian, lm.sse);
    match fed_back {
        Some(Ok(FedBackWidening {
            text,
            correlation,
            warning,
            ..
        })) => {
            fit.method.push_str(&text);
            fit.warnings.extend(warning);
            if let Some(c) = correlation {
                fit.correlation = c;
            }
        }
        Some(Err(why)) => fit.method.push_str(&format!(
            "; intervals: the prediction errors' alone (the fed-back noise's could not be had: {why})"
        )),
        None => {}
    }
    if let Some(w) = speed_weight {
        fit.method.push_str(&format!(
            "; the measured vertical speed fitted beside the height, weighted sigma_h/sigma_v = {w:.4}"
        ));
    }
    Ok(fit)
}

/// A likelihood ratio (at least 1) as a reader takes it in.
fn odds(r: f64) -> String {
    if r.is_nan() {
        "undetermined".into()
    } else if r < 10.0 {
        format!("{r:.1}")
    } else if r < 1e6 {
        format!("{r:.0}")
    } else {
        "over a million".into()
    }
}

/// With a noise model, each standard error widened to the loop's own measurement noise fed
/// back through its controller ([`bootstrap::fed_back_covariance`]) where that is larger: the
/// method's text, and the correlations to report when any error was widened (the fed-back
/// covariance's, so that a test on several parameters at once, the plant's premise, sees the
/// same world as each interval). None for plain output error (`white`, `nlparci`'s intervals
/// as MATLAB reports them) and after a failed fit.
fn widen_to_fed_back(
    problem: &loop_sim::LoopProblem,
    group: &[Prepared],
    pem: &PemReport,
    speed_weight: Option<f64>,
    kind: NoiseKind,
    se: &mut [f64],
) -> Option<Result<FedBackWidening, String>> {
    if kind == NoiseKind::White || matches!(pem.lm.status, FitStatus::Failed { .. }) {
        return None;
    }
    let fb = match bootstrap::fed_back_covariance(problem, group, &pem.lm, &pem.noise, speed_weight)
    {
        Ok(fb) => fb,
        Err(why) => return Some(Err(why)),
    };
    let sd = stats::std_errors_of(Some(&fb.covariance), se.len());
    // A speed level read off the heights is itself uncertain, with few degrees of freedom
    // where the loop is slow: an interval that rests on it takes the multiplier of the
    // generalized pivot over that reading ([`bootstrap::FedBack::t`]).
    let t: Vec<Option<f64>> = match &fb.t {
        Some(t) => t.iter().map(|t| t.is_finite().then_some(*t)).collect(),
        None => vec![None; se.len()],
    };
    // Where both noise levels are read off their own signals (a speed logged) and the
    // heights' residuals are no larger than the draws of that noise make them, the noise fed
    // back is all the residuals hold, and its spread is each estimate's: the prediction
    // errors' (which take the residuals for an AR process, which they are not) as a floor
    // made kd's interval wider than it needs (on 300 simulated flights per kp, twice, it
    // covered 97.7 and 97.0 %, 97.7 and 98.3 % at kp 0.5 and 1; with this rule 97.0 and 96.0 %,
    // 97.0 and 98.0 %, and the other parameters within 93.3-97.3 % either way; README). Where a
    // level is read off the heights, or the residuals hold more than the noise, each interval
    // is the wider of the prediction errors' (at the fit's t) and the fed-back spread's (at
    // its own t): comparing the standard errors alone kept the prediction errors' narrower
    // interval wherever a level read low made the spread a little smaller, and with it a t
    // that ignores the level's uncertainty.
    let spread_alone = !fb.any_speed_from_heights && !fb.beyond_noise;
    let base = pem.lm.t_975();
    let widened: Vec<bool> = se
        .iter_mut()
        .zip(&sd)
        .zip(&t)
        .map(|((s, d), t)| {
            let taken = if spread_alone {
                d.is_finite()
            } else {
                fed_back_is_wider(*s, base, *d, *t)
            };
            if taken {
                *s = *d;
            }
            taken
        })
        .collect();
    let any = widened.iter().any(|w| *w);
    let largest_t = widened
        .iter()
        .zip(&t)
        .filter(|(w, _)| **w)
        .filter_map(|(_, t)| *t)
        .max_by(f64::total_cmp);
    let text = format!(
        "; intervals: {} the loop's own measurement noise fed back through its controller (a parametric bootstrap linearised at the estimate, its covariance summed exactly over every noise sample; altimeter sigma {:.2e} m{}; the heights' residuals' sum of squares is {:.2} times {}, above 1 where slower disturbances these intervals do not cover add to it{}){}{}",
        if spread_alone {
            "those of"
        } else {
            "the larger of the prediction errors' and those of"
        },
        fb.sigma_h,
        fb.sigma_v.map_or(String::new(), |s| format!(
            ", speed sigma {s:.2e} m/s, {}",
            match (fb.speed_fed_back < 1.0, fb.speed_likelihood_ratio) {
                _ if fb.speed_from_heights => "read off the heights, no speed being logged (the part of their residuals' autocovariance shaped as the fitted loop's response to white speed noise; slower disturbances of that shape count as it too, the wider reading), which the loop is taken to act on".to_string(),
                (true, Some(r)) => format!(
                    "of whose variance the loop is taken to act on {:.0} % (the heights do not follow the logged speed's errors in full: likelihood ratio {} to 1; the share is the heights' residuals in excess of what the altimeter's noise fed back explains)",
                    100.0 * fb.speed_fed_back.powi(2),
                    odds(r)
                ),
                (_, Some(r)) if r < 1.0 => format!(
                    "which the loop is taken to act on (the heights' regression on the logged speed's errors favours it, likelihood ratio {} to 1)",
                    odds(1.0 / r)
                ),
                (_, Some(r)) if fb.residuals_exceed => format!(
                    "which the loop is taken to act on: the heights do not follow the logged speed's errors in full (likelihood ratio {} to 1), but their residuals exceed what the altimeter's noise explains by at least the speed's share",
                    odds(r)
                ),
                (_, Some(r)) if r > bootstrap::STRONG_EVIDENCE => format!(
                    "which the loop is taken to act on: the heights do not follow the logged speed's errors in full (likelihood ratio {} to 1), but that speed's noise fed back does not move the heights' sum of squares, so no share can be read",
                    odds(r)
                ),
                (_, Some(r)) => format!(
                    "which the loop is taken to act on, the wider choice (the evidence against it, a likelihood ratio of {} to 1, is not strong)",
                    odds(r)
                ),
                (_, None) => "which the loop is taken to act on, the wider choice".to_string(),
            }
        )),
        fb.explained,
        if fb.speed_fed_back < 1.0 && fb.speed_likelihood_ratio.is_some() {
            "what the altimeter's noise fed back alone explains (the speed's share was read off the excess)"
        } else {
            "what that noise explains"
        },
        match (fb.beyond_noise, fb.disturbance) {
            (true, Some(d)) => format!(
                ", and above every draw of it: a disturbance the logged speed does not hold (wind, a slower drift) is read off the heights' excess as speed noise the loop acts on, sigma up to {d:.2e} m/s, and flown beside it; the prediction errors' intervals are kept where wider"
            ),
            (true, None) => ", and above every draw of it, so the prediction errors' intervals are kept where wider".to_string(),
            _ => String::new(),
        },
        match largest_t {
            Some(t) => format!(
                "; the intervals it widens at the multiplier (up to {t:.2}, in place of 1.96) of a generalized pivot over the reading of the level off the heights, which has {:.1} degrees of freedom",
                fb.speed_dof.unwrap_or(f64::NAN)
            ),
            None => String::new(),
        },
        if any || spread_alone {
            ""
        } else {
            ": the prediction errors' were the larger"
        }
    );
    let correlation = any
        .then(|| stats::correlation_of(&fb.covariance))
        .filter(|c| !c.is_empty());
    // A multiplier above Student's t of 2 degrees of freedom (4.3): the level is barely read,
    // and an interval resting on it is wide for that reason alone: the fit says so, and what
    // would narrow it.
    let warning = largest_t.filter(|t| *t > stats::t_quantile_975(2)).map(|t| {
        let dof = fb.speed_dof.unwrap_or(f64::NAN);
        if fb.any_speed_from_heights {
            format!(
                "the speed noise's level read off the heights is barely determined ({dof:.1} degrees of freedom), so the intervals it widens take a multiplier of {t:.2} in place of 1.96: a log with the measured speed (vz), a longer step, or a joint fit of several flights (--joint) reads it better"
            )
        } else {
            format!(
                "the level of a disturbance the logged speed does not hold, read off the heights' excess, is barely determined ({dof:.1} degrees of freedom), so the intervals it widens take a multiplier of {t:.2} in place of 1.96: a longer step, a calmer flight, or a joint fit of several flights (--joint) reads it better"
            )
        }
    });
    Some(Ok(FedBackWidening {
        text,
        correlation,
        t,
        widened,
        warning,
    }))
}

/// Whether the fed-back spread `d` at its own t (`t`, None for the fit's `base`; never under
/// it) gives a wider interval than the prediction errors' `se` at the fit's t.
fn fed_back_is_wider(se: f64, base: f64, d: f64, t: Option<f64>) -> bool {
    d.is_finite() && t.unwrap_or(base).max(base) * d > base * se
}

/// What [`widen_to_fed_back`] gives a loop fit.
struct FedBackWidening {
    /// The method's text.
    text: String,
    /// The correlations to report when any error was widened.
    correlation: Option<Vec<Vec<f64>>>,
    /// Student's t for each interval, where a widened one rests on a level read off the
    /// heights.
    t: Vec<Option<f64>>,
    /// Which errors the fed-back covariance widened.
    widened: Vec<bool>,
    /// What the fit warns of when that level is barely read.
    warning: Option<String>,
}

/// The loop's start: m and kd of the theory structure fitted to the first log without delay
/// (its kd/m, kp/m give m and kd, and a single log has a single kp), the delay from a grid,
/// each experiment's rest height at its first sample.
fn loop_start(
    problem: &loop_sim::LoopProblem,
    group: &[Prepared],
    opts: &HeightOptions,
    settings: &LmSettings,
) -> Result<Vec<f64>, IdentifyError> {
    let no_delay = HeightOptions {
        delay: DelayOption::None,
        ..opts.clone()
    };
    let theory = fit_rational(&group[..1], HeightStructure::Theory, &no_delay, settings)?;
    let rest = group.iter().map(|p| p.exp.output[0]).collect();
    Ok(problem.initial(theory.mass_kg, theory.kd, rest))
}

/// Fit %, RMS and AIC of the heights alone, comparable with the other structures: the
/// heights' blocks come first in the residuals, with their own noise models.
fn height_errors(problem: &loop_sim::LoopProblem, pem: &PemReport, theta: &[f64]) -> Errors {
    let (raw_sse, whitened, noise) = heights_prediction_errors(problem, pem, theta);
    Errors {
        raw_sse,
        sse: whitened.iter().map(|r| r * r).sum(),
        n: problem.len(),
        noise,
    }
}

/// The heights' output errors' sum of squares at θ, their prediction errors (whitened by the
/// fit's noise model of the heights, its first blocks) and that noise model.
fn heights_prediction_errors(
    problem: &loop_sim::LoopProblem,
    pem: &PemReport,
    theta: &[f64],
) -> (f64, Vec<f64>, NoiseModel) {
    let mut raw = vec![0.0; problem.len()];
    problem.eval(theta, &mut raw);
    let blocks = problem.blocks();
    let noise = NoiseModel {
        ar: pem.noise.ar[..blocks.len()].to_vec(),
        blocks,
    };
    let raw_sse: f64 = raw.iter().map(|r| r * r).sum();
    noise.whiten(&mut raw);
    (raw_sse, raw, noise)
}

/// When the logs hold a measured vertical speed, fits again with it beside the height: the
/// speed residuals weighted by σ_h/σ_v, both read off the heights-only fit, so each kind of
/// measurement counts by its own noise (two-stage weighted least squares).
fn refit_with_speeds(
    problem: &loop_sim::LoopProblem,
    group: &[Prepared],
    first: PemReport,
    settings: &LmSettings,
    white: bool,
) -> (PemReport, Option<f64>) {
    let speeds: Vec<Option<&[f64]>> = group.iter().map(|p| p.speed.as_deref()).collect();
    if speeds.iter().all(Option::is_none) || matches!(first.lm.status, FitStatus::Failed { .. }) {
        return (first, None);
    }
    let sigma_h = (first.raw_sse / first.raw_residuals.len().max(1) as f64).sqrt();
    let Some(sigma_v) = problem.speed_rms(&first.lm.theta, &speeds) else {
        return (first, None);
    };
    // A speed that the model reproduces to rounding must not swamp the heights: floor σ_v.
    let weight = sigma_h / sigma_v.max(1e-6 * sigma_h.max(1e-12)).max(1e-9);
    let with = problem.like().with_speeds(speeds, weight);
    let (lower, upper) = with.bounds();
    (
        noise::minimize(&with, &first.lm.theta, &lower, &upper, settings, white),
        Some(weight),
    )
}

/// Standard errors of θ: with the noise model, the larger of the prediction errors' classical
/// and sandwich (HAC) errors, so what the noise model leaves in the residuals cannot narrow
/// the intervals; with white noise, `nlparci`'s s²(JᵀJ)⁻¹.
pub(super) fn interval_errors(lm: &LmReport, noise: &NoiseModel, kind: NoiseKind) -> Vec<f64> {
    let classical = stats::standard_errors(&lm.jacobian, lm.sse);
    if kind == NoiseKind::White {
        return classical;
    }
    let hac = stats::sandwich_covariance(&lm.jacobian, &lm.residuals, &noise.blocks);
    let robust = stats::std_errors_of(hac.as_ref(), lm.theta.len());
    classical
        .iter()
        .zip(&robust)
        .map(|(a, b)| a.max(*b))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::lm;
    use crate::identify::noise::Whitened;
    use crate::synth::{flight_log, FlightTruth, Rng};

    /// A whole simulated flight at `kp` (noise inside the loop, held samples, speeds logged),
    /// prepared as the default fit would window it.
    fn prepared(kp: f64, seed: u64) -> (Vec<Prepared>, HeightOptions) {
        let truth = FlightTruth::lab(kp, crate::montecarlo::step_for(kp), seed);
        let csv = flight_log(&truth).to_csv();
        let log = FlightLog::from_csv("flight.csv", csv.as_bytes(), "t").expect("valid");
        let opts = HeightOptions {
            kp: vec![kp],
            structure: HeightStructure::Loop,
            ..Default::default()
        };
        let (group, _) = prepare(&log, &opts, kp).expect("a step is found");
        (group, opts)
    }

    #[test]
    fn the_fed_back_step_is_the_refit_on_the_moved_data() {
        // The linearised bootstrap's step against the fit itself run again on the data moved
        // by one draw of noise fed back (the noise model held, as in the step): to first
        // order they are the same move. The difference is second order in the move (its size
        // relative to θ is about 1 % here), and each fit stops at its tolerance: the steps
        // must agree within 10 % of their size, and not merely in sign.
        let (group, opts) = prepared(1.0, 7);
        let settings = LmSettings::default();
        let (problem, pem, speed_weight) =
            loop_estimate(&group, &opts, &settings, false).expect("fits");
        let map = bootstrap::FedBackMap::new(&problem, &group, &pem.lm, &pem.noise, speed_weight)
            .expect("a map");
        let mut rng = Rng::new(3);
        let len = group[0].exp.time.len();
        let nh = vec![(0..len).map(|_| 0.005 * rng.normal()).collect::<Vec<_>>()];
        let nv = vec![(0..len).map(|_| 0.02 * rng.normal()).collect::<Vec<_>>()];
        let change = map.data_change(&nh, &nv, 1.0);
        let step = map.step(&change).expect("a step");
        let moved: Vec<Prepared> = group
            .iter()
            .zip(&change)
            .map(|(p, (dh, dv))| {
                let output = p.exp.output.iter().zip(dh).map(|(y, d)| y + d).collect();
                p.with_data(output, || {
                    let v = p.speed.as_ref().expect("a logged speed");
                    v.iter().zip(dv).map(|(a, d)| a + d).collect()
                })
            })
            .collect();
        let refit = |gs: &[Prepared]| {
            let speeds: Vec<Option<&[f64]>> = gs.iter().map(|p| p.speed.as_deref()).collect();
            let inner =
                loop_sim::LoopProblem::new(gs.iter().map(|p| (&p.exp, p.kp)).collect(), opts.delay)
                    .with_speeds(speeds, speed_weight.expect("speeds are fitted"));
            let (lower, upper) = inner.bounds();
            let w = Whitened {
                inner: &inner,
                noise: &pem.noise,
            };
            lm::minimize(&w, &pem.lm.theta, &lower, &upper, &settings).theta
        };
        let (base, after) = (refit(&group), refit(&moved));
        let size: f64 = step.iter().map(|d| d * d).sum::<f64>().sqrt();
        let scale: Vec<f64> = pem.lm.theta.iter().map(|t| t.abs().max(1e-3)).collect();
        let rel = |v: &[f64]| -> f64 {
            v.iter()
                .zip(&scale)
                .map(|(d, s)| (d / s).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let moved_by: Vec<f64> = after.iter().zip(&base).map(|(a, b)| a - b).collect();
        let off: Vec<f64> = moved_by.iter().zip(&step).map(|(a, b)| a - b).collect();
        assert!(size > 0.0 && rel(&moved_by) > 1e-3, "{moved_by:?}");
        assert!(
            rel(&off) < 0.1 * rel(&moved_by),
            "step {step:?} against the refit's move {moved_by:?}"
        );
    }

    /// The share of the speed reading's error the loop acts on, and the heights' ratio of
    /// observed to explained sum of squares, for a fit of `group`.
    fn fed_back_share(group: &[Prepared], opts: &HeightOptions) -> (f64, f64) {
        let settings = LmSettings::default();
        let (problem, pem, speed_weight) =
            loop_estimate(group, opts, &settings, false).expect("fits");
        let fb = bootstrap::fed_back_covariance(&problem, group, &pem.lm, &pem.noise, speed_weight)
            .expect("a covariance");
        (fb.speed_fed_back, fb.explained)
    }

    #[test]
    fn the_share_of_the_speed_noise_the_loop_acts_on_is_read_off_the_heights() {
        // Three kinds of log against their truth. (1) The lab's loop acting on the logged
        // speed (the whole error fed back): 20 flights at kp 0.5 to 3 must keep all of it;
        // the test's false rate is about 3 % a flight at kp 1 (less at higher kp, where the
        // evidence is weaker and the wider choice stands), so at most 1 of 20 may read less.
        let mut short = 0;
        for kp in [0.5, 1.0, 2.0, 3.0] {
            for seed in 0..5 {
                let (group, opts) = prepared(kp, 100 + seed);
                let (beta, _) = fed_back_share(&group, &opts);
                if beta < 1.0 {
                    short += 1;
                }
            }
        }
        assert!(
            short <= 1,
            "{short} of 20 flights read less than the whole speed error fed back"
        );
        // (2) A second speed reading logged (0.05 m/s of its own noise over the loop's 0.02):
        // the loop acts on 0.02²/(0.02² + 0.05²) = 14 % of the logged error's variance. Where
        // the evidence is read as strong (about 3 flights in 5 at these noise levels), the
        // share must be that within the heights' sum of squares' scatter, which the excess
        // over the altimeter's share magnifies (0.05 to 0.30); and at least 5 of 15 flights
        // must tell.
        let mut told = 0;
        for kp in [0.5, 1.0, 2.0] {
            for seed in 0..5 {
                let truth = FlightTruth::lab(kp, crate::montecarlo::step_for(kp), 300 + seed);
                let mut table = flight_log(&truth);
                crate::synth::LogFault::SecondSpeedReading.apply(&mut table, truth.dt, 900 + seed);
                let csv = table.to_csv();
                let log = FlightLog::from_csv("flight.csv", csv.as_bytes(), "t").expect("valid");
                let opts = HeightOptions {
                    kp: vec![kp],
                    structure: HeightStructure::Loop,
                    ..Default::default()
                };
                let (group, _) = prepare(&log, &opts, kp).expect("a step");
                let (beta, _) = fed_back_share(&group, &opts);
                if beta < 1.0 {
                    told += 1;
                    assert!(
                        (0.05..=0.30).contains(&(beta * beta)),
                        "kp {kp} seed {seed}: share {}",
                        beta * beta
                    );
                }
            }
        }
        assert!(
            told >= 5,
            "only {told} of 15 flights with a second speed reading tell"
        );
        // (3) data/height_kp1.0.csv: its loop acts on the true speed and its vz is a separate
        // reading, none of whose error is fed back: at most 5 % of the variance.
        let name = "height_kp1.0.csv";
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("data")
            .join(name);
        let bytes = std::fs::read(&path).expect("data/height_kp1.0.csv");
        let log = FlightLog::from_csv(name, &bytes, "t").expect("valid");
        let opts = HeightOptions {
            kp: vec![1.0],
            structure: HeightStructure::Loop,
            ..Default::default()
        };
        let (group, _) = prepare(&log, &opts, 1.0).expect("a step");
        let (beta, _) = fed_back_share(&group, &opts);
        assert!(beta * beta <= 0.05, "{name}: share {}", beta * beta);
    }

    #[test]
    fn the_speed_noise_level_is_read_off_the_heights_where_no_speed_is_logged() {
        // Logs of t, h_ref and h alone (the kit's), flown by the lab's loop acting on a speed
        // reading with 0.02 m/s of white noise, 4 flights at each of kp 0.5, 1, 2 and 3. One
        // reading's scatter is large (its degrees of freedom about 4 to 12, so σ̂_v² scatters
        // by 40 to 70 %), and over the 16 its rms must be the truth within 25 %: the rms's own
        // scatter is about 12 % (2 of those). Over 100 flights per kp the mean level read is
        // 0.0197, 0.0199 and 0.0209 m/s at kp 0.5, 1 and 2 (from 32 shape draws it was 0.0172
        // to 0.0212, moving with their seeds).
        // Each flight's degrees of freedom are reported, and every parameter's multiplier lies
        // between 1.96 and the t of the fewest of its flights' levels. Flown again with a clean speed reading, the level
        // read must be under a quarter of the lab's on at least 7 of the 8 flights at kp 1
        // and 2 (the altimeter's noise fed back, shaped otherwise, is what remains).
        let bare = |truth: &FlightTruth| {
            let table = flight_log(truth).heights_only();
            let log =
                FlightLog::from_csv("flight.csv", table.to_csv().as_bytes(), "t").expect("valid");
            let opts = HeightOptions {
                kp: vec![truth.kp],
                structure: HeightStructure::Loop,
                ..Default::default()
            };
            let (group, _) = prepare(&log, &opts, truth.kp).expect("a step");
            let settings = LmSettings::default();
            let (problem, pem, speed_weight) =
                loop_estimate(&group, &opts, &settings, false).expect("fits");
            assert!(speed_weight.is_none());
            bootstrap::fed_back_covariance(&problem, &group, &pem.lm, &pem.noise, speed_weight)
                .expect("a covariance")
        };
        let mut squares = Vec::new();
        for kp in [0.5, 1.0, 2.0, 3.0] {
            for seed in 0..4 {
                let truth = FlightTruth::lab(kp, crate::montecarlo::step_for(kp), 1_700 + seed);
                let fb = bare(&truth);
                assert!(fb.speed_from_heights);
                let sigma = fb.sigma_v.unwrap_or(0.0);
                let dof = fb.speed_dof.expect("degrees of freedom");
                assert!(dof.is_finite() && dof > 0.0, "kp {kp}: {dof}");
                // A multiplier is Student's t of the level's degrees of freedom where the level
                // carries all of a variance, and nearer 1.96 the less it carries (within the
                // pivot's Monte Carlo error, 3 %; t of the whole degrees below is the larger).
                let most = stats::t_quantile_975(dof.floor().max(1.0) as usize);
                assert!(
                    fb.t.as_ref()
                        .is_some_and(|t| t.iter().all(|m| *m > 1.96 * 0.97 && *m < most * 1.03)),
                    "kp {kp}: {:?} against {most}",
                    fb.t
                );
                squares.push(sigma * sigma);
            }
        }
        let rms = (squares.iter().sum::<f64>() / squares.len() as f64).sqrt();
        eprintln!(
            "read off the heights: rms {rms:.4} m/s over {} flights",
            squares.len()
        );
        assert!(
            (rms / 0.02 - 1.0).abs() < 0.25,
            "rms {rms} over {squares:?}"
        );
        let mut quiet = 0;
        for kp in [1.0, 2.0] {
            for seed in 0..4 {
                let mut truth = FlightTruth::lab(kp, crate::montecarlo::step_for(kp), 1_800 + seed);
                truth.speed_noise_std_m_s = 0.0;
                let sigma = bare(&truth).sigma_v.unwrap_or(0.0);
                eprintln!("clean speed, kp {kp}: {sigma:.4}");
                if sigma < 0.005 {
                    quiet += 1;
                }
            }
        }
        assert!(quiet >= 7, "{quiet} of 8");
    }

    #[test]
    fn a_reading_moves_the_logged_value_at_once_and_the_loop_only_after_its_delay() {
        // An altimeter reading off by 1 at sample k is logged as it is read (+1 at k), and the
        // loop, whose command acts T = 0.1 s later, has not moved yet; after the delay the
        // loop pulls the height the other way (it believes it is too high). A speed reading
        // off by 1 is likewise logged as read.
        let (group, opts) = prepared(1.0, 5);
        let settings = LmSettings::default();
        let (problem, pem, speed_weight) =
            loop_estimate(&group, &opts, &settings, false).expect("fits");
        let map = bootstrap::FedBackMap::new(&problem, &group, &pem.lm, &pem.noise, speed_weight)
            .expect("a map");
        let exp = &group[0].exp;
        let len = exp.time.len();
        let k = len / 3;
        let mut unit = vec![0.0; len];
        unit[k] = 1.0;
        let zero = vec![0.0; len];
        let change = map.data_change(&[unit.clone()], &[zero.clone()], 1.0);
        let (dh, dv) = &change[0];
        assert!(dh[..k].iter().chain(&dv[..=k]).all(|d| *d == 0.0));
        assert!((dh[k] - 1.0).abs() < 1e-12, "{}", dh[k]);
        let later = (k..len)
            .find(|&j| exp.time[j] > exp.time[k] + 0.3)
            .expect("samples after");
        assert!(
            dh[later] < 0.0 && dv[later] < 0.0,
            "{} {}",
            dh[later],
            dv[later]
        );
        let change = map.data_change(&[zero], &[unit], 1.0);
        assert!((change[0].1[k] - 1.0).abs() < 1e-12 && change[0].0[k] == 0.0);
    }

    #[test]
    fn the_wider_interval_is_kept_not_the_larger_standard_error() {
        // A spread 5 % under the prediction errors' at t 2.45 (a level read with 4 degrees of
        // freedom) is the wider interval: 2.45·0.95 = 2.33 > 1.97.
        assert!(fed_back_is_wider(1.0, 1.97, 0.95, Some(2.45)));
        assert!(!fed_back_is_wider(1.0, 1.97, 0.95, None));
        assert!(fed_back_is_wider(1.0, 1.97, 1.01, None));
        // A t under the fit's own is not taken, and a spread that is not finite never is.
        assert!(!fed_back_is_wider(1.0, 1.97, 0.99, Some(1.5)));
        assert!(!fed_back_is_wider(1.0, 1.97, f64::NAN, Some(3.0)));
        assert!(!fed_back_is_wider(1.0, 1.97, f64::INFINITY, Some(3.0)));
    }

    #[test]
    fn a_disturbance_the_noise_does_not_hold_keeps_the_prediction_errors_floor() {
        // With the speed logged, both noise levels are read off their own signals: where the
        // heights' residuals are no larger than the noise's draws make them, every physical
        // interval is the fed-back spread's alone, smaller than the prediction errors' or not.
        // A slow wave on the logged heights (15 mm at 0.5 rad/s, three times the altimeter's
        // noise, not fed back) is more than that noise holds: the residuals' sum of squares
        // is then above every draw's, and the prediction errors' intervals are kept where wider.
        let settings = LmSettings::default();
        // A flight (seed 2) on which the prediction errors' interval is the wider for one of
        // the physical parameters, as on about one flight in four at kp 1.
        let (group, opts) = prepared(1.0, 2);
        let widen = |group: &[Prepared]| {
            let (problem, pem, speed_weight) =
                loop_estimate(group, &opts, &settings, false).expect("fits");
            let fb =
                bootstrap::fed_back_covariance(&problem, group, &pem.lm, &pem.noise, speed_weight)
                    .expect("a covariance");
            let spread = stats::std_errors_of(Some(&fb.covariance), pem.lm.theta.len());
            let own = interval_errors(&pem.lm, &pem.noise, NoiseKind::Ar);
            let mut se = own.clone();
            let w = widen_to_fed_back(&problem, group, &pem, speed_weight, NoiseKind::Ar, &mut se)
                .expect("a noise model")
                .expect("widened");
            (fb, spread, own, se, w)
        };
        let (fb, spread, own, se, w) = widen(&group);
        assert!(!fb.beyond_noise, "explained {}", fb.explained);
        assert!(
            w.text.contains("intervals: those of the loop"),
            "{}",
            w.text
        );
        // m, kd and the delay: at least one of them is one the prediction errors' made wider.
        assert!((0..3).any(|i| own[i] > spread[i]), "{own:?} {spread:?}");
        for i in 0..3 {
            assert_eq!(se[i], spread[i], "parameter {i}");
        }
        let p = &group[0];
        let waved: Vec<f64> = (p.exp.time.iter().zip(&p.exp.output))
            .map(|(t, h)| h + 0.015 * (0.5 * t).sin())
            .collect();
        let disturbed = [p.with_data(waved, || p.speed.clone().expect("speeds"))];
        let (fb, spread, own, se, w) = widen(&disturbed);
        assert!(fb.beyond_noise, "explained {}", fb.explained);
        assert!(w.text.contains("above every draw"), "{}", w.text);
        // The excess is read off the heights as a disturbance the loop acts on: its level is
        // of the order of what the wave adds (the heights' residual variance doubled, at the
        // loop's speed scale, so well above 0), and it is flown beside the noise.
        let d = fb.disturbance.expect("a disturbance read");
        assert!(d > 0.0 && d.is_finite(), "{d}");
        assert!(
            w.text
                .contains("a disturbance the logged speed does not hold"),
            "{}",
            w.text
        );
        for i in 0..3 {
            assert_eq!(se[i], own[i].max(spread[i]), "parameter {i}");
        }
    }

    #[test]
    fn the_fed_back_covariance_is_that_of_every_noise_sample_at_once() {
        // The covariance from one backward pass per parameter against the sum written out:
        // the step is linear in the noise, so Σ = Σ_k σ_h² s_k s_kᵀ + σ_v² u_k u_kᵀ
        // (+ σ_x² d_k d_kᵀ) over the steps s_k, u_k, d_k that unit impulses at each sample k
        // of the altimeter, of the speed and of a disturbance read off the heights (when one
        // was) take, each a forward simulation. Both are sums of the same terms in another
        // order: to rounding, 1e-9 of each entry's scale (√(Σ_aa·Σ_bb)). On a lab flight (the
        // loop acting on the whole logged speed error), and on one with a second speed reading
        // logged, where the loop acts on a share of it read off the heights.
        let share = covariance_against_the_sum(prepared(2.0, 11));
        assert_eq!(share, 1.0, "the lab's loop acts on all of its speed error");
        let truth = FlightTruth::lab(1.0, crate::montecarlo::step_for(1.0), 300);
        let mut table = flight_log(&truth);
        crate::synth::LogFault::SecondSpeedReading.apply(&mut table, truth.dt, 900);
        let csv = table.to_csv();
        let log = FlightLog::from_csv("flight.csv", csv.as_bytes(), "t").expect("valid");
        let opts = HeightOptions {
            kp: vec![1.0],
            structure: HeightStructure::Loop,
            ..Default::default()
        };
        let (group, _) = prepare(&log, &opts, 1.0).expect("a step");
        let share = covariance_against_the_sum((group, opts));
        assert!(share > 0.0 && share < 1.0, "a share read: {share}");
    }

    #[test]
    fn draws_flown_together_are_each_the_draw_flown_alone() {
        // Six draws (a block of four lanes and two left over) on a lab flight, each against
        // itself flown alone: the same numbers, to the bit.
        let (group, opts) = prepared(2.0, 11);
        let settings = LmSettings::default();
        let (problem, pem, speed_weight) =
            loop_estimate(&group, &opts, &settings, false).expect("fits");
        let map = bootstrap::FedBackMap::new(&problem, &group, &pem.lm, &pem.noise, speed_weight)
            .expect("a map");
        let len = group[0].exp.time.len();
        let mut rng = crate::synth::Rng::new(61);
        let draws: Vec<[Vec<Vec<f64>>; 3]> = (0..6)
            .map(|_| std::array::from_fn(|_| vec![(0..len).map(|_| rng.normal()).collect()]))
            .collect();
        let refs: Vec<[&[Vec<f64>]; 3]> = draws
            .iter()
            .map(|d| [&d[0][..], &d[1][..], &d[2][..]])
            .collect();
        let together = map.flown_many(&refs);
        assert_eq!(together.len(), 6);
        for (i, (d, got)) in draws.iter().zip(&together).enumerate() {
            assert_eq!(*got, map.flown(&d[0], &d[1], &d[2]), "draw {i}");
        }
    }

    /// [`the_fed_back_covariance_is_that_of_every_noise_sample_at_once`] on one flight; the
    /// share of the speed error it takes the loop to act on.
    fn covariance_against_the_sum((group, opts): (Vec<Prepared>, HeightOptions)) -> f64 {
        let settings = LmSettings::default();
        let (problem, pem, speed_weight) =
            loop_estimate(&group, &opts, &settings, false).expect("fits");
        let fb =
            bootstrap::fed_back_covariance(&problem, &group, &pem.lm, &pem.noise, speed_weight)
                .expect("a covariance");
        let map = bootstrap::FedBackMap::new(&problem, &group, &pem.lm, &pem.noise, speed_weight)
            .expect("a map");
        let len = group[0].exp.time.len();
        let p = pem.lm.theta.len();
        let mut exact = vec![vec![0.0; p]; p];
        // Where the residuals held more than the noise, a disturbance read off the heights is
        // flown too: noise at its level the loop acts on and the logged speed does not hold.
        // With the loop acting on a share β² of the logged speed's error, the error it acts on
        // is β²·n + β·√(1 − β²)·z, z a reading's own error independent of n.
        let (sigma_v, b2) = (fb.sigma_v.expect("speeds"), fb.speed_fed_back.powi(2));
        let own = (b2 * (1.0 - b2).max(0.0)).sqrt();
        let channels = [
            (fb.sigma_h, 0),
            (sigma_v, 1),
            (sigma_v * own, 2),
            (fb.disturbance.unwrap_or(0.0), 2),
        ];
        for (sigma, channel) in channels {
            for k in 0..len {
                let mut unit = vec![0.0; len];
                unit[k] = 1.0;
                let zero = vec![0.0; len];
                let change = match channel {
                    0 => map.data_change(&[unit], &[zero], fb.speed_fed_back),
                    1 => {
                        let acted: Vec<f64> = unit.iter().map(|u| b2 * u).collect();
                        map.flown(&[zero], &[unit], &[acted])
                    }
                    _ => map.flown(&[zero.clone()], &[zero], &[unit]),
                };
                let s = map.step(&change).expect("a step");
                for a in 0..p {
                    for b in 0..p {
                        exact[a][b] += sigma * sigma * s[a] * s[b];
                    }
                }
            }
        }
        for a in 0..p {
            assert!(exact[a][a] > 0.0, "parameter {a}: {}", exact[a][a]);
            for b in 0..p {
                let (summed, truth) = (fb.covariance[(a, b)], exact[a][b]);
                let scale = (exact[a][a] * exact[b][b]).sqrt();
                assert!(
                    (summed - truth).abs() < 1e-9 * scale,
                    "({a}, {b}): {summed:e} against {truth:e}"
                );
            }
        }
        fb.speed_fed_back
    }
}
