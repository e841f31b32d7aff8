//! The general fit: a continuous-time transfer function with `poles` poles, `zeros` zeros and
//! an optional delay from one or more experiments, as MATLAB's `tfest` does (module docs of
//! [`crate::identify`] write out the two problems it solves).

use super::experiment::{self, DataRef};
use super::lm::{LmReport, LmSettings, Residuals};
use super::noise::{self, NoiseModel};
use super::stats;
use super::{
    qp, DelayOption, Experiment, FitKind, FitStatus, IdentifyError, InitialCondition, NoiseKind,
    Param,
};
use crate::log::{FlightLog, ReferenceSchedule};
use crate::model::tf::{pairs, TransferFunction};
use crate::model::{poly, StateSpace};
use crate::simulate::{forced_response, simulate_ss};
use faer::Mat;
use serde::{Deserialize, Serialize};

mod sens;
mod svf;
use svf::initial_estimate;

/// The model structure: numbers of poles and zeros, the delay, whether the numerator is tied
/// to the denominator's constant term (unit DC gain: the report's "theory" height model), and
/// whether the numerator's constant term must be ≥ 0 (a physical gain, such as kp/m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Structure {
    pub poles: usize,
    pub zeros: usize,
    pub delay: DelayOption,
    pub unit_dc_gain: bool,
    pub nonnegative_gain: bool,
    pub noise: NoiseKind,
    pub initial: InitialCondition,
}

#[cfg(test)]
impl Structure {
    /// A structure of the tests: white noise, the gain free and not tied to the denominator.
    pub(super) fn for_tests(
        poles: usize,
        zeros: usize,
        delay: DelayOption,
        initial: InitialCondition,
    ) -> Self {
        Structure {
            poles,
            zeros,
            delay,
            unit_dc_gain: false,
            nonnegative_gain: false,
            noise: NoiseKind::White,
            initial,
        }
    }
}

#[cfg(test)]
impl<'a> OutputError<'a> {
    /// The problem of `structure` on `exps`, with its layout.
    pub(super) fn for_tests(exps: &'a [Experiment], structure: Structure) -> Self {
        OutputError {
            exps,
            structure,
            layout: Layout::new(&structure, exps.len()),
        }
    }
}

/// Where each parameter sits in θ = [b…, a…, T?, then per experiment y0 (rest), nothing
/// (zero) or x0 (estimate)].
#[derive(Debug, Clone, Copy)]
struct Layout {
    nb: usize,
    na: usize,
    delay: Option<usize>,
    offsets: usize,
    experiments: usize,
    /// Initial-condition parameters per experiment.
    per_exp: usize,
}

impl Layout {
    fn new(s: &Structure, experiments: usize) -> Self {
        let nb = if s.unit_dc_gain { 0 } else { s.zeros + 1 };
        let delay = matches!(s.delay, DelayOption::Estimate).then_some(nb + s.poles);
        let offsets = nb + s.poles + usize::from(delay.is_some());
        let per_exp = match s.initial {
            InitialCondition::Zero => 0,
            InitialCondition::Estimate => s.poles,
            _ => 1,
        };
        Self {
            nb,
            na: s.poles,
            delay,
            offsets,
            experiments,
            per_exp,
        }
    }
    fn len(&self) -> usize {
        self.offsets + self.per_exp * self.experiments
    }
}

/// The fitted model and what the optimiser reported.
#[derive(Debug, Clone)]
pub struct Estimate {
    pub model: TransferFunction,
    pub offsets: Vec<f64>,
    /// The final fit on the prediction errors (the output errors when the noise is white):
    /// its Jacobian and SSE give the intervals.
    pub lm: LmReport,
    /// Sum of squares of the output errors (simulated minus measured).
    pub raw_sse: f64,
    pub noise: NoiseModel,
    /// The initial condition used (never `auto`), and why.
    pub initial: InitialCondition,
    pub initial_choice: String,
    /// AIC of the prediction errors, the noise parameters counted.
    pub aic: f64,
    pub fit_percent: f64,
    /// Simulated outputs, one per experiment, on its time grid.
    pub predictions: Vec<Vec<f64>>,
}

struct OutputError<'a> {
    exps: &'a [Experiment],
    structure: Structure,
    layout: Layout,
}

impl OutputError<'_> {
    fn model(&self, th: &[f64]) -> Option<TransferFunction> {
        let l = self.layout;
        let mut den = vec![1.0];
        den.extend_from_slice(&th[l.nb..l.nb + l.na]);
        let num = if self.structure.unit_dc_gain {
            vec![den[l.na]]
        } else {
            th[..l.nb].to_vec()
        };
        let delay = match self.structure.delay {
            DelayOption::Estimate => th[l.delay?],
            DelayOption::None => 0.0,
            DelayOption::Fixed(t) => t,
        };
        let g = TransferFunction::with_delay(num, den, delay).ok()?;
        stable(&g).then_some(g)
    }

    fn simulate(&self, th: &[f64], e: usize, g: &TransferFunction) -> Option<Vec<f64>> {
        let exp = &self.exps[e];
        let l = self.layout;
        let ss = StateSpace::from_tf(g);
        match self.structure.initial {
            InitialCondition::Zero => simulate_ss(&ss, &exp.time, &exp.input, g.delay(), None).ok(),
            InitialCondition::Estimate => {
                let x0 = &th[l.offsets + e * l.per_exp..l.offsets + (e + 1) * l.per_exp];
                simulate_ss(&ss, &exp.time, &exp.input, g.delay(), Some(x0)).ok()
            }
            _ => {
                let u0 = exp.input[0];
                let du: Vec<f64> = exp.input.iter().map(|u| u - u0).collect();
                let y = simulate_ss(&ss, &exp.time, &du, g.delay(), None).ok()?;
                let y0 = th[l.offsets + e];
                Some(y.into_iter().map(|v| v + y0).collect())
            }
        }
    }

    /// The initial states of θ by linear least squares, the rest of θ held: the output is
    /// linear in x0 (the free responses from each unit state). On uniform grids the weighted
    /// errors from x0 = 0 and their x0 columns come from one pass of the fit's own recursion,
    /// each experiment's states solved from its own rows; otherwise from n + 1 general
    /// simulations of each experiment. Either way the rows are weighted as the fit's.
    fn fit_initial_states(&self, th: &mut [f64]) {
        let l = self.layout;
        if self.structure.initial != InitialCondition::Estimate {
            return;
        }
        let at = l.offsets..l.offsets + l.na * self.exps.len();
        let mut zero = th.to_vec();
        zero[at.clone()].iter_mut().for_each(|v| *v = 0.0);
        let mut r = vec![0.0; self.len()];
        let mut cols = Mat::zeros(r.len(), at.len());
        match sens::initial_state_columns(self, &zero, &mut r, &mut cols) {
            Some(true) => {
                // min ‖r + C·x0‖²: the columns of different experiments never share a row, so
                // one solve is each experiment's own.
                let inf = vec![f64::INFINITY; at.len()];
                let ninf = vec![f64::NEG_INFINITY; at.len()];
                let b: Vec<f64> = r.iter().map(|v| -v).collect();
                if let Ok(x) = qp::bounded_least_squares(&cols, &b, &ninf, &inf, &[]) {
                    th[at].copy_from_slice(&x);
                }
                return;
            }
            Some(false) => return,
            None => {}
        }
        let Some(g) = self.model(th) else { return };
        let ss = StateSpace::from_tf(&g);
        for (e, exp) in self.exps.iter().enumerate() {
            let Ok(forced) = simulate_ss(&ss, &exp.time, &exp.input, g.delay(), None) else {
                return;
            };
            let zeros = vec![0.0; exp.time.len()];
            let mut basis = Vec::new();
            for i in 0..l.na {
                let mut x0 = vec![0.0; l.na];
                x0[i] = 1.0;
                match simulate_ss(&ss, &exp.time, &zeros, 0.0, Some(&x0)) {
                    Ok(b) => basis.push(b),
                    Err(_) => return,
                }
            }
            let rows: Vec<usize> = (0..exp.time.len())
                .filter(|&k| exp.weight[k] > 0.0)
                .collect();
            let w = &exp.weight;
            let a = Mat::from_fn(rows.len(), l.na, |r, c| w[rows[r]] * basis[c][rows[r]]);
            let b: Vec<f64> = rows
                .iter()
                .map(|&k| w[k] * (exp.output[k] - forced[k]))
                .collect();
            let inf = vec![f64::INFINITY; l.na];
            let ninf = vec![f64::NEG_INFINITY; l.na];
            if let Ok(x) = qp::bounded_least_squares(&a, &b, &ninf, &inf, &[]) {
                th[l.offsets + e * l.na..l.offsets + (e + 1) * l.na].copy_from_slice(&x);
            }
        }
    }
}

impl Residuals for OutputError<'_> {
    fn len(&self) -> usize {
        self.exps.iter().map(Experiment::used).sum()
    }
    fn blocks(&self) -> Vec<usize> {
        self.exps.iter().map(Experiment::used).collect()
    }
    fn eval(&self, th: &[f64], out: &mut [f64]) -> bool {
        sens::residuals(self, th, out, None).unwrap_or_else(|| self.eval_general(th, out))
    }
    fn eval_jacobian(&self, th: &[f64], out: &mut [f64], jac: &mut Mat<f64>) -> Option<bool> {
        sens::residuals(self, th, out, Some(jac))
    }
}

impl OutputError<'_> {
    /// The residuals through the general simulation (any increasing grid).
    fn eval_general(&self, th: &[f64], out: &mut [f64]) -> bool {
        let Some(g) = self.model(th) else {
            return false;
        };
        let mut k = 0;
        for (e, exp) in self.exps.iter().enumerate() {
            let Some(yhat) = self.simulate(th, e, &g) else {
                return false;
            };
            for i in 0..exp.time.len() {
                if exp.weight[i] > 0.0 {
                    out[k] = exp.weight[i] * (yhat[i] - exp.output[i]);
                    k += 1;
                }
            }
        }
        out.iter().all(|v| v.is_finite())
    }
}

/// All poles strictly in the left half-plane.
pub fn stable(g: &TransferFunction) -> bool {
    let d = g.den();
    match d.len() {
        1 => true,
        2 | 3 => d[1..].iter().all(|&c| c > 0.0),
        _ => g.poles().iter().all(|p| p.re < 0.0),
    }
}

/// Fits the structure to the experiments: first estimate, then output-error refinement and the
/// noise model. With `initial: auto`, each initial condition is fitted and the one with the
/// lowest AIC of the output errors kept (rest, then zero, preferred within 2 units: the
/// simpler account of the start when the data cannot tell them apart).
pub fn estimate(
    exps: &[Experiment],
    s: &Structure,
    settings: &LmSettings,
) -> Result<Estimate, IdentifyError> {
    if s.initial != InitialCondition::Auto {
        let mut e = estimate_nested(exps, s, settings, None)?;
        e.initial_choice = format!("{} as asked", s.initial.as_str());
        return Ok(e);
    }
    let mut fits: Vec<Estimate> = Vec::new();
    let mut skipped = Vec::new();
    for initial in [
        InitialCondition::Rest,
        InitialCondition::Zero,
        InitialCondition::Estimate,
    ] {
        let si = Structure { initial, ..*s };
        if initial == InitialCondition::Zero {
            if let Some(bound) = zero_start_cannot_win(exps, &si, &fits) {
                skipped.push(format!(
                    "zero not fitted (the first samples alone give it AIC >= {bound:.1})"
                ));
                continue;
            }
        }
        // The rest fit's model with the initial states it leaves (by least squares) is a
        // second start for `estimate`: near its optimum when the record starts near rest,
        // where a start of its own can leave the fit crawling along the initial states.
        let hint = match initial {
            InitialCondition::Estimate => fits
                .iter()
                .find(|e| e.initial == InitialCondition::Rest && !failed(e))
                .map(|e| e.lm.theta[..Layout::new(s, exps.len()).offsets].to_vec()),
            _ => None,
        };
        match estimate_nested(exps, &si, settings, hint.as_deref()) {
            Ok(e) => fits.push(e),
            Err(err) if fits.is_empty() && initial == InitialCondition::Estimate => {
                return Err(err)
            }
            Err(_) => {}
        }
    }
    Ok(choose_initial(fits, &skipped))
}

/// A lower bound on the output errors' AIC of the zero initial condition, when it already
/// exceeds a fitted one's by more than 2 (so `choose_initial` could never pick it): from rest
/// at zero a strictly proper model's first output is exactly 0, so each experiment's first
/// sample alone costs (w·y₀)², whatever the model. A record that starts in hover at 1 m is
/// then not fitted from zero at all, which would cost as much as the other two fits together.
fn zero_start_cannot_win(exps: &[Experiment], s: &Structure, fits: &[Estimate]) -> Option<f64> {
    if s.zeros >= s.poles {
        return None;
    }
    let best = fits
        .iter()
        .filter(|e| !failed(e))
        .map(output_error_aic)
        .fold(f64::INFINITY, f64::min);
    let floor: f64 = exps
        .iter()
        .map(|e| (e.weight[0] * e.output[0]).powi(2))
        .sum();
    let n = exps.iter().map(Experiment::used).sum::<usize>().max(1) as f64;
    let bound = n * (floor / n).max(1e-300).ln() + 2.0 * Layout::new(s, exps.len()).len() as f64;
    (best.is_finite() && bound > best + 2.0).then_some(bound)
}

/// The output errors' AIC, n·ln(SSE/n) + 2·parameters.
fn output_error_aic(e: &Estimate) -> f64 {
    let n = e.lm.residuals.len().max(1) as f64;
    n * (e.raw_sse / n).max(1e-300).ln() + 2.0 * e.lm.theta.len() as f64
}

/// The initial condition is part of the deterministic account of the data, so it is chosen
/// on the simulated output (the output errors' AIC), where a noise model cannot stand in for
/// a wrong start: the first fit, in the order rest, zero, estimate, within 2 of the lowest
/// AIC among those that did not fail; the choice says why.
fn choose_initial(mut fits: Vec<Estimate>, skipped: &[String]) -> Estimate {
    let ok = |e: &Estimate| !failed(e);
    let min = fits
        .iter()
        .filter(|e| ok(e))
        .map(output_error_aic)
        .fold(f64::INFINITY, f64::min);
    let pick = fits
        .iter()
        .position(|e| ok(e) && output_error_aic(e) <= min + 2.0)
        .unwrap_or(0);
    let mut summary: Vec<String> = fits
        .iter()
        .map(|e| {
            format!(
                "{} AIC {:.1} fit {:.1} %",
                e.initial.as_str(),
                output_error_aic(e),
                e.fit_percent
            )
        })
        .collect();
    summary.extend_from_slice(skipped);
    let mut chosen = fits.swap_remove(pick);
    chosen.initial_choice = format!(
        "auto: {} ({}; the first within 2 AIC of the lowest, in the order rest, zero, estimate)",
        chosen.initial.as_str(),
        summary.join(", ")
    );
    chosen
}

/// One initial condition, its own fit also started from `model_start` (see [`estimate_from`]).
/// A model with zeros is also started from the fit of the model with one zero fewer (its
/// numerator's leading coefficient 0), so it never fits worse than the smaller model it
/// contains.
fn estimate_nested(
    exps: &[Experiment],
    s: &Structure,
    settings: &LmSettings,
    model_start: Option<&[f64]>,
) -> Result<Estimate, IdentifyError> {
    let own = estimate_from(exps, s, settings, None, model_start)?;
    if s.zeros == 0 || s.unit_dc_gain {
        return Ok(own);
    }
    let smaller = Structure {
        zeros: s.zeros - 1,
        ..*s
    };
    let Ok(nested) = estimate_nested(exps, &smaller, settings, None) else {
        return Ok(own);
    };
    let mut start = vec![0.0];
    start.extend_from_slice(&nested.lm.theta);
    let from_nested = estimate_from(exps, s, settings, Some(start), None)?;
    Ok(
        if !failed(&from_nested) && (failed(&own) || from_nested.raw_sse < own.raw_sse) {
            from_nested
        } else {
            own
        },
    )
}

/// At least `needed` weighted samples across the experiments.
fn enough_samples(exps: &[Experiment], needed: usize) -> Result<(), IdentifyError> {
    let used: usize = exps.iter().map(Experiment::used).sum();
    match used < needed {
        true => Err(IdentifyError::TooFewSamples {
            file: "the selected data".into(),
            found: used,
            needed,
        }),
        false => Ok(()),
    }
}

/// A fit that found no model it could simulate.
fn failed(e: &Estimate) -> bool {
    matches!(e.lm.status, FitStatus::Failed { .. })
}

/// One fit from `start` (else the state-variable-filter estimate). `model_start`, the model
/// part of θ (numerator, denominator, delay) of another fit, is a second start, completed by
/// the initial condition's own least-squares values: the fit starts from whichever of the two
/// has the lower output error.
fn estimate_from(
    exps: &[Experiment],
    s: &Structure,
    settings: &LmSettings,
    start: Option<Vec<f64>>,
    model_start: Option<&[f64]>,
) -> Result<Estimate, IdentifyError> {
    let layout = Layout::new(s, exps.len());
    enough_samples(exps, layout.len() + 2)?;
    let problem = OutputError {
        exps,
        structure: *s,
        layout,
    };
    let start = start.filter(|t| t.len() == layout.len());
    // With the initial states free, the state-variable filters see the record as it is, its
    // start a transient in the estimate; the estimate from the deviations from the first
    // sample (the rest start's) is the second start when no other is given. On a record that
    // starts near rest it is much the better (20 000 samples of a step: 2.4/(s² + 3.1 s + 2.4)
    // against 10.6/(s² + 14 s + 10.6), and 121 iterations from the first).
    let rest_model =
        (s.initial == InitialCondition::Estimate && start.is_none() && model_start.is_none())
            .then(|| rest_start_model(exps, s));
    let model_start = model_start.or(rest_model.as_deref());
    let theta0 = start.unwrap_or_else(|| initial_estimate(&problem));
    let theta0 = match model_start.filter(|m| m.len() == layout.offsets) {
        Some(m) => {
            let mut other = m.to_vec();
            svf::push_initial(&problem, &mut other);
            lower_output_error(&problem, theta0, other)
        }
        None => theta0,
    };
    let (lower, upper) = bounds(&problem);
    let pem = noise::minimize(
        &problem,
        &theta0,
        &lower,
        &upper,
        settings,
        s.noise == NoiseKind::White,
    );
    let mut lm = pem.lm;
    // The optimiser only accepts θ it can simulate, so this is a failed start, never a result.
    let model = problem.model(&lm.theta).unwrap_or_else(|| {
        lm.status = FitStatus::Failed {
            reason: "no stable model was found".into(),
        };
        TransferFunction::gain(0.0).expect("static gain is valid")
    });
    let predictions = predict(&problem, &lm.theta, &model);
    let fit_percent = joint_fit_percent(exps, &predictions);
    let offsets = lm.theta[layout.offsets..].to_vec();
    let n = lm.residuals.len().max(1) as f64;
    let aic =
        n * (lm.sse / n).max(1e-300).ln() + 2.0 * (lm.theta.len() + pem.noise.parameters()) as f64;
    Ok(Estimate {
        model,
        offsets,
        lm,
        raw_sse: pem.raw_sse,
        noise: pem.noise,
        initial: s.initial,
        initial_choice: String::new(),
        aic,
        fit_percent,
        predictions,
    })
}

/// The model part of θ (numerator, denominator, delay) of the start the fit at rest would
/// take: the state-variable filters on the deviations from each experiment's first sample.
fn rest_start_model(exps: &[Experiment], s: &Structure) -> Vec<f64> {
    let structure = Structure {
        initial: InitialCondition::Rest,
        ..*s
    };
    let layout = Layout::new(&structure, exps.len());
    let rest = OutputError {
        exps,
        structure,
        layout,
    };
    let mut theta = initial_estimate(&rest);
    theta.truncate(layout.offsets);
    theta
}

/// Of two starts, the one with the lower output error (the first when the second cannot be
/// simulated).
fn lower_output_error(problem: &OutputError, first: Vec<f64>, second: Vec<f64>) -> Vec<f64> {
    let mut r = vec![0.0; problem.len()];
    let mut sse = |t: &[f64]| {
        problem
            .eval(t, &mut r)
            .then(|| r.iter().map(|v| v * v).sum::<f64>())
    };
    match (sse(&first), sse(&second)) {
        (Some(a), Some(b)) if b < a => second,
        (None, Some(_)) => second,
        _ => first,
    }
}

/// The simulated output of every experiment at θ (NaN where it cannot be simulated).
fn predict(problem: &OutputError, theta: &[f64], model: &TransferFunction) -> Vec<Vec<f64>> {
    (0..problem.exps.len())
        .map(|e| {
            problem
                .simulate(theta, e, model)
                .unwrap_or_else(|| vec![f64::NAN; problem.exps[e].time.len()])
        })
        .collect()
}

/// Fit % over all experiments together (each sample with its weight).
pub fn joint_fit_percent(exps: &[Experiment], predictions: &[Vec<f64>]) -> f64 {
    let (mut y, mut yh, mut w) = (Vec::new(), Vec::new(), Vec::new());
    for (e, p) in exps.iter().zip(predictions) {
        y.extend_from_slice(&e.output);
        yh.extend_from_slice(p);
        w.extend_from_slice(&e.weight);
    }
    stats::fit_percent(&y, &yh, Some(&w))
}

fn bounds(p: &OutputError) -> (Vec<f64>, Vec<f64>) {
    let l = p.layout;
    let inf = f64::INFINITY;
    let mut lower = vec![-inf; l.len()];
    let mut upper = vec![inf; l.len()];
    for v in &mut lower[l.nb..l.nb + l.na] {
        *v = 0.0;
    }
    if p.structure.nonnegative_gain && l.nb > 0 {
        lower[l.nb - 1] = 0.0;
    }
    if let Some(d) = l.delay {
        lower[d] = 0.0;
        upper[d] = max_delay(p.exps);
    }
    (lower, upper)
}

/// Delays up to a quarter of the shortest experiment, and at most 2 s.
fn max_delay(exps: &[Experiment]) -> f64 {
    let shortest = exps
        .iter()
        .map(|e| e.time[e.time.len() - 1] - e.time[0])
        .fold(f64::INFINITY, f64::min);
    (0.25 * shortest).min(2.0)
}

/// Intervals for θ and the names of its entries.
pub fn theta_params(names: &[String], lm: &LmReport) -> Vec<Param> {
    params_with(names, lm, &stats::standard_errors(&lm.jacobian, lm.sse))
}

/// θ's entries by name with the standard errors `se` and 95 % intervals at the fit's t
/// ([`LmReport::t_975`]), each on its quantity's scale ([`Param::of`]).
pub fn params_with(names: &[String], lm: &LmReport, se: &[f64]) -> Vec<Param> {
    let t = lm.t_975();
    names
        .iter()
        .zip(&lm.theta)
        .zip(se)
        .map(|((n, v), s)| Param::of(n, *v, *s, t))
        .collect()
}

/// Names of θ's entries for a structure, in layout order.
fn theta_names(s: &Structure, experiments: usize) -> Vec<String> {
    let l = Layout::new(s, experiments);
    let mut names: Vec<String> = (0..l.nb).map(|j| format!("b{j}")).collect();
    names.extend((1..=l.na).map(|i| format!("a{i}")));
    if l.delay.is_some() {
        names.push("delay_s".into());
    }
    match s.initial {
        InitialCondition::Zero => {}
        InitialCondition::Estimate => {
            for e in 0..experiments {
                names.extend((0..l.na).map(|i| format!("x0[{e}][{i}]")));
            }
        }
        _ => names.extend((0..experiments).map(|e| format!("y0[{e}]"))),
    }
    names
}

/// Options of `quadid fit tf`, with the CLI's names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TfOptions {
    pub input: String,
    pub output: String,
    pub time: String,
    pub poles: usize,
    pub zeros: usize,
    pub delay: DelayOption,
    pub window: Option<[f64; 2]>,
    pub reference: Option<ReferenceSchedule>,
    pub joint: bool,
    /// The noise model behind the intervals: `ar` (default) or `white`.
    pub noise: NoiseKind,
    /// The state at the first sample: rest, zero, estimate or auto (default).
    pub initial: InitialCondition,
    pub max_iterations: usize,
}

impl Default for TfOptions {
    fn default() -> Self {
        Self {
            input: "u".into(),
            output: "y".into(),
            time: "t".into(),
            poles: 2,
            zeros: 0,
            delay: DelayOption::None,
            window: None,
            reference: None,
            joint: false,
            noise: NoiseKind::Ar,
            initial: InitialCondition::Auto,
            max_iterations: LmSettings::default().max_iterations,
        }
    }
}

/// A transfer function fitted to data, with everything needed to judge and replay it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TfFit {
    pub kind: FitKind,
    pub num: Vec<f64>,
    pub den: Vec<f64>,
    pub delay_s: f64,
    pub poles: Vec<[f64; 2]>,
    pub zeros: Vec<[f64; 2]>,
    pub params: Vec<Param>,
    /// The correlations of `params` (in their order), for the uncertainty bands.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub correlation: Vec<Vec<f64>>,
    pub fit_percent: f64,
    pub residual_rms: f64,
    pub sse: f64,
    /// The noise model behind the intervals (see [`crate::identify::noise`]).
    #[serde(default)]
    pub noise_model: String,
    /// a₁..a_p of the noise model of each experiment (absent: white): what turns the output
    /// errors into prediction errors, for validation on other data.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub noise_ar: Vec<Vec<f64>>,
    /// The initial condition used, and why.
    #[serde(default)]
    pub initial: InitialCondition,
    #[serde(default)]
    pub initial_choice: String,
    /// What the user should know before trusting the numbers.
    #[serde(default)]
    pub warnings: Vec<String>,
    pub status: FitStatus,
    pub iterations: usize,
    pub method: String,
    pub settings: TfOptions,
    pub data: Vec<DataRef>,
}

impl TfFit {
    pub fn model(&self) -> TransferFunction {
        TransferFunction::with_delay(self.num.clone(), self.den.clone(), self.delay_s)
            .unwrap_or_else(|_| TransferFunction::gain(0.0).expect("static gain is valid"))
    }

    /// Assembles the report of an estimate.
    pub fn from_estimate(
        kind: FitKind,
        est: &Estimate,
        s: &Structure,
        settings: TfOptions,
        data: Vec<DataRef>,
    ) -> Self {
        let s = &Structure {
            initial: est.initial,
            ..*s
        };
        let names = theta_names(s, data.len());
        let n = est.lm.residuals.len().max(1);
        TfFit {
            kind,
            num: est.model.num().to_vec(),
            den: est.model.den().to_vec(),
            delay_s: est.model.delay(),
            poles: pairs(&est.model.poles()),
            zeros: pairs(&est.model.zeros()),
            params: theta_params(&names, &est.lm),
            correlation: stats::correlation(&est.lm.jacobian, est.lm.sse),
            fit_percent: est.fit_percent,
            residual_rms: (est.raw_sse / n as f64).sqrt(),
            sse: est.raw_sse,
            noise_model: est.noise.describe(),
            noise_ar: est.noise.kept(),
            initial: est.initial,
            initial_choice: est.initial_choice.clone(),
            warnings: super::explains_nothing(
                est.fit_percent,
                est.model.num().iter().any(|b| b.abs() > 1e-12 * est.model.den()[0].abs().max(1e-300)),
            ),
            status: est.lm.status.clone(),
            iterations: est.lm.iterations,
            method: format!(
                "output error, {} poles {} zeros, delay {}: SVF least squares (Clarabel) then bounded Levenberg-Marquardt",
                s.poles, s.zeros, s.delay
            ),
            settings,
            data,
        }
    }
}

/// `quadid fit tf`: each log in turn, or all of them jointly (one model, one offset each).
pub fn fit_tf(logs: &[FlightLog], opts: &TfOptions) -> Result<Vec<TfFit>, IdentifyError> {
    fit_tf_on(logs, opts, 1)
}

/// [`fit_tf`] with the logs fitted each on its own shared among `threads` threads (a joint fit
/// is one problem, on one): the same results in log order. Every log's data is selected
/// before any fit, so a log that cannot be read is reported first, as by [`fit_tf`]; where fits
/// fail, the error is the first failing log's.
pub fn fit_tf_on(
    logs: &[FlightLog],
    opts: &TfOptions,
    threads: usize,
) -> Result<Vec<TfFit>, IdentifyError> {
    if opts.poles == 0 || opts.poles > 8 || opts.zeros > opts.poles {
        return Err(IdentifyError::InvalidOption {
            name: "poles/zeros",
            message: format!(
                "need 1 <= poles <= 8 and zeros <= poles, got {} poles, {} zeros",
                opts.poles, opts.zeros
            ),
        });
    }
    let s = Structure {
        poles: opts.poles,
        zeros: opts.zeros,
        delay: opts.delay,
        unit_dc_gain: false,
        nonnegative_gain: false,
        noise: opts.noise,
        initial: opts.initial,
    };
    let settings = LmSettings {
        max_iterations: opts.max_iterations,
        ..LmSettings::default()
    };
    let mut prepared = Vec::new();
    for log in logs {
        prepared.push(experiment::select(
            log,
            &opts.input,
            &opts.output,
            opts.reference.as_ref(),
            opts.window,
        )?);
    }
    let groups: Vec<Vec<(Experiment, DataRef)>> = if opts.joint {
        vec![prepared]
    } else {
        prepared.into_iter().map(|p| vec![p]).collect()
    };
    let fit = |g: Vec<(Experiment, DataRef)>| {
        let (exps, refs): (Vec<_>, Vec<_>) = g.into_iter().unzip();
        let est = estimate(&exps, &s, &settings)?;
        Ok(TfFit::from_estimate(
            FitKind::Tf,
            &est,
            &s,
            opts.clone(),
            refs,
        ))
    };
    crate::par::map_owned(groups, threads, fit)
        .into_iter()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::time_grid;

    fn step_experiment(g: &TransferFunction, dt: f64) -> Experiment {
        let t = time_grid(10.0, dt);
        let u: Vec<f64> = t.iter().map(|&t| if t > 1.0 { 1.0 } else { 0.0 }).collect();
        let y = forced_response(g, &t, &u, None).expect("sim").output;
        Experiment {
            weight: vec![1.0; t.len()],
            time: t,
            input: u,
            output: y,
        }
    }

    #[test]
    fn noise_free_step_gives_back_its_second_order_model() {
        let g = TransferFunction::new(vec![4.0], vec![1.0, 1.6, 4.0]).expect("valid");
        let exp = step_experiment(&g, 0.02);
        let s = Structure {
            poles: 2,
            zeros: 0,
            delay: DelayOption::None,
            unit_dc_gain: false,
            nonnegative_gain: false,
            noise: NoiseKind::White,
            initial: InitialCondition::Rest,
        };
        let problem = OutputError {
            exps: std::slice::from_ref(&exp),
            structure: s,
            layout: Layout::new(&s, 1),
        };
        // The equation-error start is already close on noise-free data (filtering is exact).
        let theta0 = initial_estimate(&problem);
        assert!(
            (theta0[1] - 1.6).abs() < 0.1 && (theta0[2] - 4.0).abs() < 0.5,
            "{theta0:?}"
        );
        let est = estimate(&[exp], &s, &LmSettings::default()).expect("fits");
        // Noise-free data of the model's own structure: exact up to the LM tolerance.
        for (a, b) in est.model.den().iter().zip(g.den()) {
            assert!((a - b).abs() < 1e-5, "{:?}", est.model);
        }
    }
}
