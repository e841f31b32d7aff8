//! The `plant` structure: the drone's own dynamics fitted to the command it was sent, where the
//! log records it. With the vertical-speed reference the outer loop sent (`vz_ref`) and the
//! measured speed the drone's inner loop acts on (`vz`), the thrust is known up to kd,
//! F = vz_ref − kd·vz, and the plant m·ḧ(t) = F(t − T) is an open-loop problem:
//!
//!   h_k = h0 + v0·(t_k − t_0) + (A_k(T) − kd·B_k(T))/m,
//!
//! A and B the exact double integrals of the held, delayed vz_ref and vz from the window's start.
//! Its errors are then the altimeter's own noise (white), not the loop's response to it: the
//! closed-loop output error carries the noise fed back through the loop, whose spectrum vanishes
//! at low frequency (the loop's sensitivity has the double integrator's zeros) and which no
//! finite AR noise model whitens. So plain least squares is efficient here and its classical
//! intervals hold (README: coverage over simulated flights). m, kd and T are the loop's own
//! physics: the model, its bands, validation and planning are the loop's.
//!
//! The start: for each delay on a grid the problem is linear in (1/m, kd/m, h0, v0), solved by
//! least squares; the best is refined by bounded Levenberg–Marquardt over (m, kd, T, h0, v0).

use super::*;
use crate::identify::lm::{self, Residuals};
use faer::linalg::solvers::Solve;
use faer::Mat;

/// One window of the plant problem: its samples and the logged command and speed on them.
#[derive(Clone, Copy)]
struct Window<'a> {
    exp: &'a Experiment,
    command: &'a [f64],
    speed: &'a [f64],
}

/// θ = [m, kd, T?, T_v?, h0 per window, v0 per window].
struct PlantProblem<'a> {
    windows: Vec<Window<'a>>,
    delay: DelayOption,
    /// The speed with a delay T_v of its own (the premise check): T then delays the command
    /// alone.
    speed_delay: bool,
}

impl PlantProblem<'_> {
    fn estimates_delay(&self) -> bool {
        self.delay == DelayOption::Estimate
    }

    fn offset(&self) -> usize {
        2 + usize::from(self.estimates_delay()) + usize::from(self.speed_delay)
    }

    /// The delay of the speed term: T_v where it has its own (just after T), else T.
    fn speed_delay_of(&self, th: &[f64]) -> f64 {
        if self.speed_delay {
            th[2 + usize::from(self.estimates_delay())]
        } else {
            self.delay_of(th)
        }
    }

    fn delay_of(&self, th: &[f64]) -> f64 {
        match self.delay {
            DelayOption::Estimate => th[2],
            DelayOption::None => 0.0,
            DelayOption::Fixed(t) => t,
        }
    }

    fn names(&self) -> Vec<String> {
        let mut n = vec!["mass_kg".to_string(), "kd".to_string()];
        if self.estimates_delay() {
            n.push("delay_s".into());
        }
        if self.speed_delay {
            n.push("speed_delay_s".into());
        }
        let e = self.windows.len();
        n.extend((0..e).map(|i| format!("h0[{i}]")));
        n.extend((0..e).map(|i| format!("v0[{i}]")));
        n
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut lo = vec![1e-3, 0.0];
        let mut hi = vec![1e3, 1e4];
        for _ in 0..usize::from(self.estimates_delay()) + usize::from(self.speed_delay) {
            lo.push(0.0);
            hi.push(1.0);
        }
        let free = 2 * self.windows.len();
        lo.extend(vec![f64::NEG_INFINITY; free]);
        hi.extend(vec![f64::INFINITY; free]);
        (lo, hi)
    }

    /// The heights each window's θ predicts, on all its samples.
    fn predict(&self, th: &[f64]) -> Vec<Vec<f64>> {
        let (m, kd, t, tv) = (th[0], th[1], self.delay_of(th), self.speed_delay_of(th));
        let e = self.windows.len();
        self.windows
            .iter()
            .enumerate()
            .map(|(i, w)| {
                let a = held_double_integral(&w.exp.time, w.command, t);
                let b = held_double_integral(&w.exp.time, w.speed, tv);
                let (h0, v0) = (th[self.offset() + i], th[self.offset() + e + i]);
                let t0 = w.exp.time[0];
                w.exp
                    .time
                    .iter()
                    .zip(a.iter().zip(&b))
                    .map(|(tk, (ak, bk))| h0 + v0 * (tk - t0) + (ak - kd * bk) / m)
                    .collect()
            })
            .collect()
    }

    /// The start: the linear least squares at each delay of a grid, the best of them. The
    /// grid is coarse to fine: every 50 ms to 0.5 s, then every 12.5 ms within 37.5 ms of the
    /// best (17 problems instead of 41 at one spacing; the refinement moves the delay on).
    fn start(&self) -> Option<Vec<f64>> {
        let e = self.windows.len();
        let p = 2 + 2 * e;
        let at = |t: f64| -> Option<(f64, Vec<f64>)> {
            // Columns: A, −B (shared), then 1 and t − t0 per window; the normal equations
            // summed sample by sample, and the SSE from a second pass over the same rows.
            let integrals: Vec<(Vec<f64>, Vec<f64>)> = self
                .windows
                .iter()
                .map(|w| {
                    (
                        held_double_integral(&w.exp.time, w.command, t),
                        held_double_integral(&w.exp.time, w.speed, t),
                    )
                })
                .collect();
            let each_row = |f: &mut dyn FnMut(&[f64], f64)| {
                let mut x = vec![0.0; p];
                for (i, (w, (a, b))) in self.windows.iter().zip(&integrals).enumerate() {
                    let t0 = w.exp.time[0];
                    for k in 0..w.exp.time.len() {
                        if w.exp.weight[k] <= 0.0 {
                            continue;
                        }
                        x.iter_mut().for_each(|v| *v = 0.0);
                        x[0] = a[k];
                        x[1] = -b[k];
                        x[2 + i] = 1.0;
                        x[2 + e + i] = w.exp.time[k] - t0;
                        f(&x, w.exp.output[k]);
                    }
                }
            };
            let mut xtx = Mat::<f64>::zeros(p, p);
            let mut xty = Mat::<f64>::zeros(p, 1);
            each_row(&mut |x, y| {
                for r in 0..p {
                    if x[r] != 0.0 {
                        xty[(r, 0)] += x[r] * y;
                        for c in 0..p {
                            xtx[(r, c)] += x[r] * x[c];
                        }
                    }
                }
            });
            let Ok(llt) = xtx.llt(faer::Side::Lower) else {
                return None;
            };
            let beta = llt.solve(&xty);
            let mut sse = 0.0;
            each_row(&mut |x, y| {
                let fit: f64 = (0..p).map(|j| x[j] * beta[(j, 0)]).sum();
                sse += (y - fit).powi(2);
            });
            let (inv_m, kd_over_m): (f64, f64) = (beta[(0, 0)], beta[(1, 0)]);
            if !(sse.is_finite() && inv_m > 0.0) {
                return None;
            }
            let mut th = vec![1.0 / inv_m, (kd_over_m / inv_m).max(0.0)];
            if self.estimates_delay() {
                th.push(t);
            }
            th.extend((0..2 * e).map(|j| beta[(2 + j, 0)]));
            Some((sse, th))
        };
        let best_of = |delays: &mut dyn Iterator<Item = f64>| {
            delays
                .filter_map(|t| at(t).map(|(sse, th)| (sse, t, th)))
                .min_by(|a, b| a.0.total_cmp(&b.0))
        };
        let best = match self.delay {
            DelayOption::Estimate => {
                let coarse = best_of(&mut (0..=10).map(|i| i as f64 * 0.05));
                let centre = coarse.as_ref().map_or(0.0, |c| c.1);
                let fine = best_of(
                    &mut [-3.0, -2.0, -1.0, 1.0, 2.0, 3.0]
                        .into_iter()
                        .map(|k| centre + k * 0.0125)
                        .filter(|t| (0.0..=0.5).contains(t)),
                );
                match (coarse, fine) {
                    (Some(c), Some(f)) => Some(if f.0 < c.0 { f } else { c }),
                    (c, f) => c.or(f),
                }
            }
            DelayOption::None => best_of(&mut std::iter::once(0.0)),
            DelayOption::Fixed(t) => best_of(&mut std::iter::once(t)),
        };
        best.map(|(_, _, th)| th)
    }
}

impl Residuals for PlantProblem<'_> {
    fn len(&self) -> usize {
        self.windows.iter().map(|w| w.exp.used()).sum()
    }
    fn blocks(&self) -> Vec<usize> {
        self.windows.iter().map(|w| w.exp.used()).collect()
    }
    fn eval(&self, th: &[f64], out: &mut [f64]) -> bool {
        let mut i = 0;
        for (w, pred) in self.windows.iter().zip(self.predict(th)) {
            for k in 0..w.exp.time.len() {
                if w.exp.weight[k] > 0.0 {
                    out[i] = w.exp.weight[k] * (pred[k] - w.exp.output[k]);
                    i += 1;
                }
            }
        }
        out.iter().all(|v| v.is_finite())
    }

    /// The prediction is linear in h0, v0 and 1/m, and the delays enter only through the
    /// double integrals, whose derivative in the delay is minus the single integral of the
    /// delayed input's change from its first value: ∂A/∂T = −(∫u(s − T)ds − u₀·(t − t₀)).
    fn eval_jacobian(&self, th: &[f64], out: &mut [f64], jac: &mut Mat<f64>) -> Option<bool> {
        let (m, kd, t, tv) = (th[0], th[1], self.delay_of(th), self.speed_delay_of(th));
        let e = self.windows.len();
        let off = self.offset();
        let t_col = self.estimates_delay().then_some(2);
        let tv_col = self
            .speed_delay
            .then(|| 2 + usize::from(self.estimates_delay()));
        jac.fill(0.0);
        let mut row = 0;
        for (i, w) in self.windows.iter().enumerate() {
            let (a, va) = held_integrals(&w.exp.time, w.command, t);
            let (b, vb) = held_integrals(&w.exp.time, w.speed, tv);
            let (h0, v0) = (th[off + i], th[off + e + i]);
            let t0 = w.exp.time[0];
            for k in 0..w.exp.time.len() {
                let wk = w.exp.weight[k];
                if wk <= 0.0 {
                    continue;
                }
                let dt = w.exp.time[k] - t0;
                let thrust = a[k] - kd * b[k];
                out[row] = wk * (h0 + v0 * dt + thrust / m - w.exp.output[k]);
                jac[(row, 0)] = -wk * thrust / (m * m);
                jac[(row, 1)] = -wk * b[k] / m;
                let da = -(va[k] - w.command[0] * dt);
                let db = -(vb[k] - w.speed[0] * dt);
                match (t_col, tv_col) {
                    (Some(c), Some(cv)) => {
                        jac[(row, c)] = wk * da / m;
                        jac[(row, cv)] = -wk * kd * db / m;
                    }
                    (Some(c), None) => jac[(row, c)] = wk * (da - kd * db) / m,
                    (None, Some(cv)) => jac[(row, cv)] = -wk * kd * db / m,
                    (None, None) => {}
                }
                jac[(row, off + i)] = wk;
                jac[(row, off + e + i)] = wk * dt;
                row += 1;
            }
        }
        Some(out.iter().all(|v| v.is_finite()))
    }
}

/// The plant problem in φ = [1/m, kd/m, the rest of θ], in which its prediction is linear but
/// for the delays: h0 + v0·(t − t0) + A(T)·φ₀ − B(T)·φ₁. In θ the prediction's curvature in m
/// (∝ 1/m³) slows Levenberg–Marquardt where the data push the mass far: on the benchmarks'
/// record, whose logged speed is not the one the loop acted on, θ alone stopped 6 g short of
/// the mass's bound of 1 000 kg after 54 iterations, where φ reaches it in 12 and θ's polish
/// takes 1.
struct Linear<'a, 'b>(&'b PlantProblem<'a>);

impl Linear<'_, '_> {
    fn theta(phi: &[f64]) -> Vec<f64> {
        let mut th = phi.to_vec();
        th[0] = 1.0 / phi[0];
        th[1] = phi[1] / phi[0];
        th
    }

    fn phi(theta: &[f64]) -> Vec<f64> {
        let mut phi = theta.to_vec();
        phi[0] = 1.0 / theta[0];
        phi[1] = theta[1] / theta[0];
        phi
    }

    /// θ's bounds in φ: 1/m within [1/m_max, 1/m_min], kd/m ≥ 0 (kd's upper bound, not a box
    /// in φ, is θ's polish's to keep).
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let (mut lo, mut hi) = self.0.bounds();
        (lo[0], hi[0]) = (1.0 / hi[0], 1.0 / lo[0]);
        hi[1] = f64::INFINITY;
        lo[1] = 0.0;
        (lo, hi)
    }
}

impl Residuals for Linear<'_, '_> {
    fn len(&self) -> usize {
        self.0.len()
    }
    fn blocks(&self) -> Vec<usize> {
        self.0.blocks()
    }
    fn eval(&self, phi: &[f64], out: &mut [f64]) -> bool {
        self.0.eval(&Self::theta(phi), out)
    }
    /// θ's Jacobian by the chain rule: m = 1/φ₀ and kd = φ₁/φ₀, so ∂r/∂φ₀ = −(∂r/∂m +
    /// φ₁·∂r/∂kd)/φ₀² and ∂r/∂φ₁ = (∂r/∂kd)/φ₀.
    fn eval_jacobian(&self, phi: &[f64], out: &mut [f64], jac: &mut Mat<f64>) -> Option<bool> {
        let ok = self.0.eval_jacobian(&Self::theta(phi), out, jac)?;
        let (p0, p1) = (phi[0], phi[1]);
        for row in 0..jac.nrows() {
            let (dm, dkd) = (jac[(row, 0)], jac[(row, 1)]);
            jac[(row, 0)] = -(dm + p1 * dkd) / (p0 * p0);
            jac[(row, 1)] = dkd / p0;
        }
        Some(ok)
    }
}

/// Levenberg–Marquardt on a plant problem from θ₀: first in φ ([`Linear`]), then from there in
/// θ, whose report (its Jacobian for the intervals, its status) is the fit's; the iterations
/// are both runs'. A run in φ that fails leaves θ's to start from θ₀.
fn minimize(problem: &PlantProblem, theta0: &[f64], settings: &LmSettings) -> LmReport {
    let (lower, upper) = problem.bounds();
    let linear = Linear(problem);
    let (phi_lo, phi_hi) = linear.bounds();
    let first = lm::minimize(&linear, &Linear::phi(theta0), &phi_lo, &phi_hi, settings);
    let start = if matches!(first.status, FitStatus::Failed { .. }) {
        theta0.to_vec()
    } else {
        Linear::theta(&first.theta)
    };
    let mut report = lm::minimize(problem, &start, &lower, &upper, settings);
    report.iterations += first.iterations;
    report
}

/// ∫∫ u from `time[0]`, at every sample time, for `u` held from each sample and reaching the
/// plant `delay` s later (before the first sample arrives, its value: the window starts at
/// rest). Exact: the integrand is piecewise constant between the events.
pub fn held_double_integral(time: &[f64], u: &[f64], delay: f64) -> Vec<f64> {
    held_integrals(time, u, delay).0
}

/// The double integral of [`held_double_integral`] and the single one beside it.
fn held_integrals(time: &[f64], u: &[f64], delay: f64) -> (Vec<f64>, Vec<f64>) {
    let n = time.len();
    let mut out = Vec::with_capacity(n);
    let mut rate = Vec::with_capacity(n);
    let (mut h, mut v, mut tc) = (0.0, 0.0, time[0]);
    let mut value = u[0];
    let (mut k, mut j) = (0, 0);
    while k < n {
        let ts = time[k];
        let tw = if j < n {
            time[j] + delay
        } else {
            f64::INFINITY
        };
        let te = ts.min(tw);
        let dt = te - tc;
        h += v * dt + 0.5 * value * dt * dt;
        v += value * dt;
        tc = te;
        if tw < ts {
            value = u[j];
            j += 1;
        } else {
            out.push(h);
            rate.push(v);
            k += 1;
        }
    }
    (out, rate)
}

/// The plant structure over `group` (see the module's docs): needs the logged command and
/// speed in every window.
pub(super) fn fit_plant(
    group: &[Prepared],
    opts: &HeightOptions,
    settings: &LmSettings,
) -> Result<HeightFit, IdentifyError> {
    fit_checked(group, opts, settings).map(|(fit, _)| fit)
}

/// The plant's premise checked on its own data: the drone computes its thrust from the command
/// and the speed at one moment, so both reach it after one delay. Given a delay each (T for
/// the command, T_v for the speed), they must agree; a logged speed that is filtered or late,
/// or a command logged later or earlier than it was sent, pulls them apart.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct DelayCheck {
    pub command_s: f64,
    pub speed_s: f64,
    /// (T_v − T) over its standard error.
    pub z: f64,
    pub p_value: f64,
}

impl DelayCheck {
    pub fn agrees(&self) -> bool {
        self.p_value >= PREMISE_P
    }

    pub fn describe(&self) -> String {
        format!(
            "the command's and the speed's own delays, {:.3} and {:.3} s (z = {:.1}, p = {:.2e})",
            self.command_s, self.speed_s, self.z, self.p_value
        )
    }
}

/// The refit with the speed's own delay, from the plant's optimum.
fn delay_check(problem: &PlantProblem, lm: &LmReport, settings: &LmSettings) -> Option<DelayCheck> {
    let split = PlantProblem {
        windows: problem.windows.clone(),
        delay: problem.delay,
        speed_delay: true,
    };
    let mut theta0 = lm.theta.clone();
    theta0.insert(3, lm.theta[2]);
    let fit = minimize(&split, &theta0, settings);
    if matches!(fit.status, FitStatus::Failed { .. }) {
        return None;
    }
    // The variance of T_v − T, cᵀΣc with c = e_Tv − e_T, from the classical covariance or the
    // sandwich one, the larger (the two delays are nearly collinear: each from one matrix).
    let var_of = |cov: &faer::Mat<f64>| cov[(2, 2)] + cov[(3, 3)] - 2.0 * cov[(2, 3)];
    let classical = stats::covariance(&fit.jacobian, fit.sse).map(|c| var_of(&c));
    let sandwich = stats::sandwich_covariance(&fit.jacobian, &fit.residuals, &split.blocks())
        .map(|c| var_of(&c));
    let var = classical?.max(sandwich.unwrap_or(0.0));
    let z = (fit.theta[3] - fit.theta[2]) / var.max(0.0).sqrt();
    z.is_finite().then(|| DelayCheck {
        command_s: fit.theta[2],
        speed_s: fit.theta[3],
        z,
        p_value: stats::chi2_sf(z * z, 1),
    })
}

/// The plant fit and, where it estimates the delay, its premise's check (a failed check is
/// also a warning on the fit).
pub(super) fn fit_checked(
    group: &[Prepared],
    opts: &HeightOptions,
    settings: &LmSettings,
) -> Result<(HeightFit, Option<DelayCheck>), IdentifyError> {
    let share = opts.share();
    if group.len() > 1 && !(share.kd && (share.delay || opts.delay != DelayOption::Estimate)) {
        return Err(IdentifyError::InvalidOption {
            name: "share",
            message: format!(
                "a joint plant fit shares the mass, kd and the delay across flights, and this one asks to share {share}: use --share m,kd,delay, or the loop structure"
            ),
        });
    }
    let mut windows = Vec::new();
    for p in group {
        let (Some(command), Some(speed)) = (p.command.as_deref(), p.speed.as_deref()) else {
            return Err(IdentifyError::InvalidOption {
                name: "structure",
                message: format!(
                    "{}: the plant structure needs the logged vertical-speed reference and measured speed (vz_ref and vz, or --vz-ref and --vz); use loop",
                    p.data.name
                ),
            });
        };
        windows.push(Window {
            exp: &p.exp,
            command,
            speed,
        });
    }
    let problem = PlantProblem {
        windows,
        delay: opts.delay,
        speed_delay: false,
    };
    let theta0 = problem.start().ok_or_else(|| IdentifyError::InvalidOption {
        name: "structure",
        message: "the plant structure found no positive mass at any delay: the logged command does not explain the height (it needs vz to be the speed the drone's own loop acted on, as vz_ref is the command it was sent); use loop".into(),
    })?;
    let lm = minimize(&problem, &theta0, settings);
    // The classical errors, or the sandwich (Newey–West) ones where they are larger: what the
    // plant leaves in the residuals (the window's first commands, before it, are taken at
    // rest) cannot narrow the intervals.
    let white = NoiseModel::white(problem.blocks());
    let se = structures::interval_errors(&lm, &white, NoiseKind::Ar);
    let params = tf_fit::params_with(&problem.names(), &lm, &se);
    let (mass, kd, delay) = (lm.theta[0], lm.theta[1], problem.delay_of(&lm.theta));
    // What the model does on the logs: the closed loop run on each window's reference, as the
    // loop structure simulates it (so fit % compares with the other structures').
    let simulation: Vec<Vec<f64>> = group
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let r0 = p.exp.input[0];
            let r: Vec<f64> = p.exp.input.iter().map(|v| v - r0).collect();
            let h0 = lm.theta[problem.offset() + i];
            loop_sim::LoopPhysics::new(mass, kd, delay)
                .simulate(&p.exp.time, &r, p.kp)
                .0
                .into_iter()
                .map(|h| h + h0)
                .collect()
        })
        .collect();
    let exps: Vec<Experiment> = group.iter().map(|p| p.exp.clone()).collect();
    let fit_percent = tf_fit::joint_fit_percent(&exps, &simulation);
    let kp = group[0].kp;
    let errors = structures::white_errors(&lm);
    let mut fit = structures::assemble(
        group,
        HeightStructure::Plant,
        opts,
        &lm,
        &errors,
        fit_percent,
        (vec![kp / mass], vec![1.0, kd / mass, kp / mass]),
        structures::Physical {
            kp_over_m: kp / mass,
            kd_over_m: kd / mass,
            mass,
            kd,
            delay,
        },
        params,
        simulation,
        DelayPlacement::InLoop,
    );
    fit.initial = InitialCondition::Estimate;
    fit.initial_choice = "estimate: the plant is fitted on the logged command and speed, from each window's fitted height and speed at its first sample (h0[e], v0[e]), whatever was asked".into();
    // Validation runs the closed loop on other logs, whose output errors carry the noise fed
    // back through the loop: the model keeps the AR model of its own closed-loop output errors
    // to turn them into prediction errors there (its intervals are the plant's).
    let mut closed_loop_errors = Vec::new();
    let mut blocks = Vec::new();
    for (p, sim) in group.iter().zip(&fit.simulation) {
        let before = closed_loop_errors.len();
        for k in 0..p.exp.time.len() {
            if p.exp.weight[k] > 0.0 {
                closed_loop_errors.push(sim[k] - p.exp.output[k]);
            }
        }
        blocks.push(closed_loop_errors.len() - before);
    }
    fit.noise_ar = NoiseModel::fit(&closed_loop_errors, &blocks).kept();
    fit.noise_model = "white: the plant's residuals are the altimeter's own noise (the command is logged); noise_ar is the AR model of the closed loop's output errors, for validation on other logs".into();
    fit.correlation = stats::correlation(&lm.jacobian, lm.sse);
    let check = problem
        .estimates_delay()
        .then(|| delay_check(&problem, &lm, settings))
        .flatten();
    if let Some(c) = check.as_ref().filter(|c| !c.agrees()) {
        fit.warnings.push(format!(
            "the plant's premise fails: {} differ, so the logged vz or vz_ref is not what the drone's loop acted on when it did; the mass and kd are not to be trusted, fit the loop structure",
            c.describe()
        ));
    }
    Ok((fit, check))
}

/// Below this p-value the plant's physics and the closed loop's are taken to disagree.
pub const PREMISE_P: f64 = 0.001;

/// How the plant's physics and the closed loop's, fitted to the same windows, compare.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Agreement {
    /// dᵀΣ_loop⁻¹d over the compared parameters, d the difference of the estimates.
    pub statistic: f64,
    pub dof: usize,
    pub p_value: f64,
    /// The compared values, as "name plant vs loop".
    pub detail: String,
}

impl Agreement {
    pub fn agrees(&self) -> bool {
        self.p_value >= PREMISE_P
    }
}

/// Whether the plant's premise holds on these windows, judged by the data: if the logged
/// command and speed are what the drone's loop acted on, the plant and the closed loop estimate
/// the same m, kd and T, the plant efficiently and the loop consistently, so their difference
/// d is noise of covariance Σ_loop − Σ_plant (Hausman's test). Σ_loop alone is used: it is
/// larger, which errs towards agreement and offsets in part the loop's own intervals being too
/// narrow (README); and unlike Σ_loop + Σ_plant it does not let an imprecise plant, itself a
/// sign of a broken premise, agree with anything. If the log's speed is not the one the loop
/// acted on, or its command not the one the drone flew, the plant's estimates move; the closed
/// loop's move little (it reads the logged speed only beside the heights, weighted by its
/// noise). None when the closed loop's fit kept no covariance of these parameters.
pub(super) fn agreement(
    plant: &HeightFit,
    closed: &HeightFit,
    names: &[&str],
) -> Option<Agreement> {
    let v = closed.covariance_of(names)?;
    let d: Vec<f64> = names
        .iter()
        .map(|n| Some(plant.value_of(n)? - closed.value_of(n)?))
        .collect::<Option<_>>()?;
    let (statistic, p_value) = stats::wald(&d, &v)?;
    let detail = names
        .iter()
        .map(|n| {
            format!(
                "{n} {:.4} vs {:.4}",
                plant.value_of(n).unwrap_or(f64::NAN),
                closed.value_of(n).unwrap_or(f64::NAN)
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    Some(Agreement {
        statistic,
        dof: names.len(),
        p_value,
        detail,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plant_jacobian_matches_central_differences() {
        // Two windows of an irregular command and speed on a 65 ms grid with held samples
        // (weight 0), the delays off the grid.
        let windows: Vec<(Experiment, Vec<f64>, Vec<f64>)> = (0..2)
            .map(|i| {
                let time: Vec<f64> = (0..150)
                    .map(|k| 3.0 * i as f64 + k as f64 * 0.065)
                    .collect();
                let command: Vec<f64> = time.iter().map(|t| (1.7 * t).sin() + 0.3).collect();
                let speed: Vec<f64> = time.iter().map(|t| 0.4 * (0.9 * t).cos()).collect();
                let output = time.iter().map(|t| 1.0 + 0.1 * t).collect();
                let weight = (0..time.len())
                    .map(|k| f64::from(u8::from(k % 5 != 2)))
                    .collect();
                let input = vec![0.0; time.len()];
                (
                    Experiment {
                        time,
                        input,
                        output,
                        weight,
                    },
                    command,
                    speed,
                )
            })
            .collect();
        for (delay, speed_delay) in [
            (DelayOption::Estimate, false),
            (DelayOption::Estimate, true),
            (DelayOption::Fixed(0.1), true),
            (DelayOption::None, false),
        ] {
            let problem = PlantProblem {
                windows: windows
                    .iter()
                    .map(|(exp, command, speed)| Window {
                        exp,
                        command,
                        speed,
                    })
                    .collect(),
                delay,
                speed_delay,
            };
            let mut th = vec![0.42, 1.3];
            if problem.estimates_delay() {
                th.push(0.113);
            }
            if speed_delay {
                th.push(0.071);
            }
            th.extend([1.0, 1.1, 0.02, -0.03]);
            let direct = |th: &[f64], out: &mut [f64]| problem.eval(th, out);
            let label = format!("{delay:?} speed delay {speed_delay}");
            lm::assert_jacobian_matches_differences(&problem, &direct, &th, 1e-12, &label);
            // The same in φ = [1/m, kd/m, …], by the chain rule.
            let linear = Linear(&problem);
            let phi = Linear::phi(&th);
            let direct = |phi: &[f64], out: &mut [f64]| problem.eval(&Linear::theta(phi), out);
            let label = format!("{label}, in 1/m and kd/m");
            lm::assert_jacobian_matches_differences(&linear, &direct, &phi, 1e-12, &label);
        }
    }

    #[test]
    fn the_fit_by_way_of_1_over_m_ends_where_the_fit_in_m_does_or_lower() {
        // Against Levenberg–Marquardt in θ alone from the same start: on lab flights at kp
        // 0.5 to 3 (the logged speed the one the loop acted on, an interior optimum) the same
        // point, each parameter within 1 % of its standard error; on the benchmarks' record,
        // whose logged speed is a second reading and whose optimum is at the mass's bound, in
        // fewer iterations. The
        // cost is everywhere within 1e-6 of θ's alone, relative: each run stops where a step
        // lowers it by under 1e-10, which a slowly converging path can meet well above its
        // minimum (the kp 1 flight's costs differ by 1.6e-8). A cost δ above the minimum,
        // relative, leaves a parameter up to √(2δ·(n − p)) standard errors off it: 5e-3 of
        // one there, on about 800 samples, in the valley along which the mass and the delay
        // trade.
        let settings = LmSettings::default();
        let check = |log: &FlightLog, kp: f64, interior: bool| {
            let opts = HeightOptions {
                kp: vec![kp],
                structure: HeightStructure::Plant,
                ..Default::default()
            };
            let (group, _) = super::super::prepare(log, &opts, kp).expect("a step");
            let p = &group[0];
            let problem = PlantProblem {
                windows: vec![Window {
                    exp: &p.exp,
                    command: p.command.as_deref().expect("vz_ref"),
                    speed: p.speed.as_deref().expect("vz"),
                }],
                delay: DelayOption::Estimate,
                speed_delay: false,
            };
            let theta0 = problem.start().expect("a start");
            let (lower, upper) = problem.bounds();
            let alone = lm::minimize(&problem, &theta0, &lower, &upper, &settings);
            let both = minimize(&problem, &theta0, &settings);
            assert!(
                both.sse <= alone.sse * (1.0 + 1e-6),
                "kp {kp}: {} against {}",
                both.sse,
                alone.sse
            );
            if interior {
                let cov = stats::covariance(&alone.jacobian, alone.sse).expect("a covariance");
                for j in 0..alone.theta.len() {
                    let se = cov[(j, j)].sqrt();
                    assert!(
                        (both.theta[j] - alone.theta[j]).abs() < 1e-2 * se,
                        "kp {kp}, θ[{j}]: {} against {} (se {se:e})",
                        both.theta[j],
                        alone.theta[j]
                    );
                }
            } else {
                assert!(
                    both.iterations < alone.iterations,
                    "{} against {} iterations",
                    both.iterations,
                    alone.iterations
                );
            }
        };
        for (i, kp) in [0.5, 1.0, 2.0, 3.0].into_iter().enumerate() {
            let truth =
                crate::synth::FlightTruth::lab(kp, crate::montecarlo::step_for(kp), 70 + i as u64);
            let csv = crate::synth::flight_log(&truth).to_csv();
            let log = FlightLog::from_csv("flight.csv", csv.as_bytes(), "t").expect("valid");
            check(&log, kp, true);
        }
        let truth = crate::synth::HeightTruth {
            dt: 25.0 / 866.0,
            ..crate::synth::sample_height_truth()
        };
        let csv = crate::synth::height_log(&truth).to_csv();
        let log = FlightLog::from_csv("height.csv", csv.as_bytes(), "t").expect("valid");
        check(&log, 1.0, false);
    }

    #[test]
    fn the_double_integral_of_a_delayed_held_step_is_its_parabola() {
        // u = 1 from t = 0.2 on, delayed 0.13 s: h = (t − 0.33)²/2 after 0.33 s, 0 before.
        let time: Vec<f64> = (0..40).map(|k| k as f64 * 0.05).collect();
        let u: Vec<f64> = time
            .iter()
            .map(|&t| f64::from(u8::from(t >= 0.2 - 1e-12)))
            .collect();
        let h = held_double_integral(&time, &u, 0.13);
        for (t, hk) in time.iter().zip(&h) {
            let want = if *t > 0.33 {
                0.5 * (t - 0.33).powi(2)
            } else {
                0.0
            };
            assert!((hk - want).abs() < 1e-12, "t {t}: {hk} vs {want}");
        }
    }
}
