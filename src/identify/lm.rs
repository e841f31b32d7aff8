//! Levenberg–Marquardt with bounds: each step is a bounded QP.
//!
//! At θ with residuals r and Jacobian J (the problem's own where it has one in closed form,
//! else central differences), the step δ solves the QP
//!
//! minimise ‖J δ + r‖² + μ Σⱼ dⱼ δⱼ²  subject to  lower − θ ≤ δ ≤ upper − θ,
//!
//! with dⱼ = (JᵀJ)ⱼⱼ (Marquardt's scaling, so the damping is invariant to parameter units). The
//! step is taken when it lowers the cost ‖r‖², and μ shrinks; otherwise μ grows and the step is
//! solved again. When the unconstrained minimiser of the QP is inside the bounds it is the QP's
//! solution and comes from a Cholesky factorisation; otherwise a primal active-set method solves
//! it (its KKT conditions checked), and Clarabel where that does not end. Convergence is a relative cost decrease below `tolerance` on an accepted step,
//! or a step shorter than √`tolerance` relative to θ; when no damping lowers the cost, it is
//! convergence if the Gauss–Newton step predicts no real decrease, `no_progress` otherwise.
//! Each iteration first asks the thread's [budget](super::budget): once it is spent the loop
//! returns its best point with status `time_limit`.

use super::qp::BoxQp;
use super::FitStatus;
use faer::Mat;

/// A least-squares problem: residuals r(θ) (weighted, one per used sample). `false` means the
/// model cannot be evaluated at θ (unstable, non-physical); the step is then refused.
pub trait Residuals {
    fn len(&self) -> usize;
    fn eval(&self, theta: &[f64], out: &mut [f64]) -> bool;
    /// Lengths of the runs of consecutive samples in the residual vector (one experiment's
    /// output, one measured signal), for a noise model that must not run across them.
    fn blocks(&self) -> Vec<usize> {
        vec![self.len()]
    }
    /// The residuals and their Jacobian together, where the problem has the Jacobian in closed
    /// form (every entry of `jac` written); `None` leaves [`jacobian`] to central differences.
    fn eval_jacobian(&self, _theta: &[f64], _out: &mut [f64], _jac: &mut Mat<f64>) -> Option<bool> {
        None
    }
}

/// Tuning of the loop, as argmin keeps solver settings apart from the problem.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LmSettings {
    pub max_iterations: usize,
    pub tolerance: f64,
    pub initial_damping: f64,
}

impl Default for LmSettings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            tolerance: 1e-10,
            initial_damping: 1e-3,
        }
    }
}

/// Where the loop stopped.
#[derive(Debug, Clone)]
pub struct LmReport {
    pub theta: Vec<f64>,
    pub residuals: Vec<f64>,
    pub sse: f64,
    pub jacobian: Mat<f64>,
    pub iterations: usize,
    pub status: FitStatus,
}

impl LmReport {
    /// The 95 % intervals' multiplier, as `nlparci` takes it: Student's t at the fit's
    /// residual degrees of freedom (residuals less parameters).
    pub fn t_975(&self) -> f64 {
        super::stats::t_quantile_975(self.residuals.len().saturating_sub(self.theta.len()))
    }
}

/// Minimises ‖r(θ)‖² from `theta0` within the bounds.
pub fn minimize(
    problem: &impl Residuals,
    theta0: &[f64],
    lower: &[f64],
    upper: &[f64],
    settings: &LmSettings,
) -> LmReport {
    let theta: Vec<f64> = theta0
        .iter()
        .zip(lower.iter().zip(upper))
        .map(|(t, (l, u))| t.clamp(*l, *u))
        .collect();
    let mut r = vec![0.0; problem.len()];
    let (ok, jac) = eval_with_jacobian(problem, &theta, &mut r, true);
    if !ok {
        // Nothing was evaluated: infinite residuals keep this from ever looking like a good fit.
        r.iter_mut().for_each(|v| *v = f64::INFINITY);
        let failed = FitStatus::Failed {
            reason: "the initial estimate cannot be simulated".into(),
        };
        let at = Point {
            sse: f64::INFINITY,
            theta,
            r,
            jac: None,
            closed_form: false,
            first_trial_taken: false,
        };
        return report(problem, at, 0, failed, lower, upper);
    }
    let mut at = Point {
        sse: sum_sq(&r),
        theta,
        r,
        closed_form: jac.is_some(),
        jac,
        first_trial_taken: true,
    };
    let mut mu = settings.initial_damping;
    let mut trial = vec![0.0; at.r.len()];
    for it in 1..=settings.max_iterations {
        if super::budget::spent() {
            // The fit's time is up: the best point so far, said to be no more than that.
            let status = FitStatus::TimeLimit;
            return report(problem, at, it - 1, status, lower, upper);
        }
        let jac = match at.jac.take() {
            Some(jac) => jac,
            None => jacobian(problem, &at.theta, &at.r, lower, upper),
        };
        let bounds = (lower, upper);
        match damped_search(
            problem, &jac, &mut at, &mut mu, &mut trial, settings, bounds,
        ) {
            Some(false) => {}
            Some(true) => return report(problem, at, it, FitStatus::Converged, lower, upper),
            None => {
                // No damping lowers the cost. That is convergence if even the Gauss–Newton
                // step predicts no real decrease (a bounded stationary point to working
                // accuracy), and a stall otherwise (steps that only lead where the model
                // cannot be simulated).
                let status = match predicted_decrease(&jac, &at.r, &at.theta, lower, upper) {
                    Some(p) if p <= 1e-8 * at.sse.max(f64::MIN_POSITIVE) => FitStatus::Converged,
                    _ => FitStatus::NoProgress,
                };
                at.jac = Some(jac);
                return report(problem, at, it, status, lower, upper);
            }
        }
    }
    let limit = settings.max_iterations;
    report(problem, at, limit, FitStatus::IterationLimit, lower, upper)
}

/// Where the loop stands: the parameters, their residuals and cost, and the Jacobian there
/// when it came with the residuals.
struct Point {
    theta: Vec<f64>,
    r: Vec<f64>,
    sse: f64,
    jac: Option<Mat<f64>>,
    /// Whether the problem gave its Jacobian in closed form at the start (without it, a
    /// Jacobian is central differences and never evaluated on speculation).
    closed_form: bool,
    /// Whether the last search took its first trial (and so whether the next evaluates its
    /// first trial with the Jacobian).
    first_trial_taken: bool,
}

/// The residuals at θ into `out` and, when `with_jacobian` and the problem has its Jacobian
/// in closed form, that Jacobian from the same pass (the residuals are then the ones it
/// computed with it). The Jacobian is `None` where the problem has none in closed form or it
/// could not be had at θ, and [`jacobian`] is left to work it out if it is needed.
fn eval_with_jacobian(
    problem: &impl Residuals,
    theta: &[f64],
    out: &mut [f64],
    with_jacobian: bool,
) -> (bool, Option<Mat<f64>>) {
    if with_jacobian {
        let mut jac = Mat::<f64>::zeros(out.len(), theta.len());
        if problem.eval_jacobian(theta, out, &mut jac) == Some(true) {
            return (true, Some(jac));
        }
    }
    (problem.eval(theta, out), None)
}

/// One iteration's search over the damping μ (raised ×10 when the QP has no step, ×4 when the
/// step does not lower the cost, lowered ÷3 when it does): the first step that lowers the cost
/// is taken. `Some(converged)` once a step is taken (converged when the step or the gain was
/// within the tolerance), `None` when no damping in 12 tries lowers the cost.
///
/// A step is usually taken at its first damping, and then the next iteration needs the
/// Jacobian there: the first trial of each search is evaluated with its Jacobian (one pass of
/// the sensitivities instead of a pass for the residuals and another for the Jacobian) where
/// the last search took its first trial; a search that had to raise the damping evaluates its
/// next first trial alone, so a struggling fit does not pay for Jacobians it throws away.
fn damped_search(
    problem: &impl Residuals,
    jac: &Mat<f64>,
    at: &mut Point,
    mu: &mut f64,
    trial: &mut Vec<f64>,
    settings: &LmSettings,
    (lower, upper): (&[f64], &[f64]),
) -> Option<bool> {
    for attempt in 0..12 {
        let Some(step) = damped_step(jac, &at.r, &at.theta, *mu, lower, upper) else {
            *mu *= 10.0;
            continue;
        };
        let cand: Vec<f64> = at.theta.iter().zip(&step).map(|(t, d)| t + d).collect();
        let speculate = attempt == 0 && at.first_trial_taken && at.closed_form;
        let (ok, cand_jac) = eval_with_jacobian(problem, &cand, trial, speculate);
        if ok && sum_sq(trial) < at.sse {
            let new_sse = sum_sq(trial);
            let small_step = step
                .iter()
                .zip(&at.theta)
                .all(|(d, t)| d.abs() <= settings.tolerance.sqrt() * (t.abs() + 1e-8));
            let small_gain = (at.sse - new_sse) <= settings.tolerance * at.sse;
            at.theta = cand;
            std::mem::swap(&mut at.r, trial);
            at.sse = new_sse;
            at.jac = cand_jac;
            at.first_trial_taken = attempt == 0;
            *mu = (*mu / 3.0).max(1e-12);
            return Some(small_step || small_gain);
        }
        *mu *= 4.0;
    }
    None
}

/// The report at the point reached, with the Jacobian there (the one its residuals came with,
/// when they did).
fn report(
    problem: &impl Residuals,
    at: Point,
    iterations: usize,
    status: FitStatus,
    lower: &[f64],
    upper: &[f64],
) -> LmReport {
    let Point { theta, r, jac, .. } = at;
    let jacobian = jac.unwrap_or_else(|| jacobian(problem, &theta, &r, lower, upper));
    LmReport {
        sse: sum_sq(&r),
        theta,
        residuals: r,
        jacobian,
        iterations,
        status,
    }
}

/// ‖r‖² − ‖r + J δ‖² for the (almost undamped) bounded Gauss–Newton step δ.
fn predicted_decrease(
    jac: &Mat<f64>,
    r: &[f64],
    theta: &[f64],
    lower: &[f64],
    upper: &[f64],
) -> Option<f64> {
    let step = damped_step(jac, r, theta, 1e-12, lower, upper)?;
    let after: f64 = (0..r.len())
        .map(|i| (r[i] + (0..step.len()).map(|j| jac[(i, j)] * step[j]).sum::<f64>()).powi(2))
        .sum();
    Some(sum_sq(r) - after)
}

fn sum_sq(r: &[f64]) -> f64 {
    dot(r, r)
}

/// Σ aᵢbᵢ in four running sums, so that the loop vectorises (the order of the additions, and
/// so the last bits, differ from one running sum's).
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    let mut acc = [0.0; 4];
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// The bounded damped Gauss–Newton step, or None if the QP fails.
fn damped_step(
    jac: &Mat<f64>,
    r: &[f64],
    theta: &[f64],
    mu: f64,
    lower: &[f64],
    upper: &[f64],
) -> Option<Vec<f64>> {
    let p = theta.len();
    // JᵀJ and Jᵀr from the columns (a handful of long dot products).
    let cols: Vec<&[f64]> = (0..p).map(|j| jac.col_as_slice(j)).collect();
    let mut jtj = Mat::<f64>::zeros(p, p);
    for i in 0..p {
        for j in 0..=i {
            let v = dot(cols[i], cols[j]);
            jtj[(i, j)] = v;
            jtj[(j, i)] = v;
        }
    }
    let hessian = Mat::from_fn(p, p, |i, j| {
        let damp = if i == j {
            mu * jtj[(i, i)].max(1e-12)
        } else {
            0.0
        };
        2.0 * (jtj[(i, j)] + damp)
    });
    let gradient: Vec<f64> = cols.iter().map(|c| 2.0 * dot(c, r)).collect();
    let lo: Vec<f64> = lower.iter().zip(theta).map(|(l, t)| l - t).collect();
    let hi: Vec<f64> = upper.iter().zip(theta).map(|(u, t)| u - t).collect();
    // Scaled to unit diagonal, so that each of BoxQp's ways sees a well-conditioned problem:
    // the unconstrained minimiser by Cholesky when it crosses no bound, else the active-set
    // method, else Clarabel.
    let d: Vec<f64> = (0..p).map(|i| 1.0 / hessian[(i, i)].sqrt()).collect();
    let hs = Mat::from_fn(p, p, |i, j| hessian[(i, j)] * d[i] * d[j]);
    let gs: Vec<f64> = gradient.iter().zip(&d).map(|(g, d)| g * d).collect();
    let los: Vec<f64> = lo.iter().zip(&d).map(|(l, d)| l / d).collect();
    let his: Vec<f64> = hi.iter().zip(&d).map(|(h, d)| h / d).collect();
    let z = BoxQp {
        hessian: &hs,
        gradient: &gs,
        lower: &los,
        upper: &his,
        ineq: &[],
    }
    .solve_bounds()
    .ok()?;
    let step: Vec<f64> = z.iter().zip(&d).map(|(z, d)| z * d).collect();
    step.iter().all(|s| s.is_finite()).then_some(step)
}

/// The Jacobian at θ: the problem's own where it has one in closed form, else central
/// differences (one-sided at an active bound). Steps are 1e-6 relative, the balance of O(h²)
/// truncation and O(eps/h) rounding for smooth simulations.
pub fn jacobian(
    problem: &impl Residuals,
    theta: &[f64],
    r: &[f64],
    lower: &[f64],
    upper: &[f64],
) -> Mat<f64> {
    let (n, p) = (r.len(), theta.len());
    let mut jac = Mat::<f64>::zeros(n, p);
    let mut scratch = vec![0.0; n];
    if problem.eval_jacobian(theta, &mut scratch, &mut jac) == Some(true) {
        return jac;
    }
    let (mut plus, mut minus) = (vec![0.0; n], vec![0.0; n]);
    let mut t = theta.to_vec();
    for j in 0..p {
        let h = 1e-6 * theta[j].abs().max(1e-3);
        let (hi, lo) = ((theta[j] + h).min(upper[j]), (theta[j] - h).max(lower[j]));
        t[j] = hi;
        let ok_hi = hi > theta[j] && problem.eval(&t, &mut plus);
        t[j] = lo;
        let ok_lo = lo < theta[j] && problem.eval(&t, &mut minus);
        t[j] = theta[j];
        for i in 0..n {
            jac[(i, j)] = match (ok_hi, ok_lo) {
                (true, true) => (plus[i] - minus[i]) / (hi - lo),
                (true, false) => (plus[i] - r[i]) / (hi - theta[j]),
                (false, true) => (r[i] - minus[i]) / (theta[j] - lo),
                (false, false) => 0.0,
            };
        }
    }
    jac
}

/// Checks a problem's closed-form Jacobian against central differences of `reference` (the
/// residuals computed another way, or the same way), at θ: the residuals to `residual_tol`
/// relative, each column to 10⁻⁶ of its largest entry (the differences' O(h²) truncation)
/// plus their rounding δ/h, with δ = 50·eps·|r| what a few hundred steps of a simulation
/// accumulate in each residual and h = 10⁻⁶·max(|θⱼ|, 10⁻³) their step. `label` names the case
/// in a failure.
#[cfg(test)]
pub(crate) fn assert_jacobian_matches_differences(
    problem: &impl Residuals,
    reference: &dyn Fn(&[f64], &mut [f64]) -> bool,
    th: &[f64],
    residual_tol: f64,
    label: &str,
) {
    struct Reference<'a> {
        len: usize,
        eval: &'a dyn Fn(&[f64], &mut [f64]) -> bool,
    }
    impl Residuals for Reference<'_> {
        fn len(&self) -> usize {
            self.len
        }
        fn eval(&self, th: &[f64], out: &mut [f64]) -> bool {
            (self.eval)(th, out)
        }
    }
    let n = problem.len();
    let mut r = vec![0.0; n];
    let mut jac = Mat::<f64>::zeros(n, th.len());
    assert_eq!(
        problem.eval_jacobian(th, &mut r, &mut jac),
        Some(true),
        "{label}"
    );
    let mut direct = vec![0.0; n];
    assert!(reference(th, &mut direct), "{label}");
    for i in 0..n {
        assert!(
            (r[i] - direct[i]).abs() < residual_tol * (1.0 + direct[i].abs()),
            "{label} row {i}: {} vs {}",
            r[i],
            direct[i]
        );
    }
    let inf = vec![f64::INFINITY; th.len()];
    let ninf = vec![f64::NEG_INFINITY; th.len()];
    let numerical = Reference {
        len: n,
        eval: reference,
    };
    let fd = jacobian(&numerical, th, &direct, &ninf, &inf);
    let rmax = direct.iter().fold(1.0, |m: f64, v| m.max(v.abs()));
    for col in 0..th.len() {
        let h = 1e-6 * th[col].abs().max(1e-3);
        let scale = (0..n).map(|i| fd[(i, col)].abs()).fold(1e-3, f64::max);
        let tol = 1e-6 * scale + 50.0 * f64::EPSILON * rmax / h;
        for i in 0..n {
            let err = (jac[(i, col)] - fd[(i, col)]).abs();
            assert!(
                err < tol,
                "{label} column {col} row {i}: {} vs {}",
                jac[(i, col)],
                fd[(i, col)]
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y = a·exp(−b t) sampled without noise.
    struct Decay {
        t: Vec<f64>,
        y: Vec<f64>,
    }

    impl Residuals for Decay {
        fn len(&self) -> usize {
            self.t.len()
        }
        fn eval(&self, th: &[f64], out: &mut [f64]) -> bool {
            for (k, (t, y)) in self.t.iter().zip(&self.y).enumerate() {
                out[k] = th[0] * (-th[1] * t).exp() - y;
            }
            true
        }
    }

    fn decay() -> Decay {
        let t: Vec<f64> = (0..50).map(|k| k as f64 * 0.1).collect();
        let y = t.iter().map(|t| 2.0 * (-0.7 * t).exp()).collect();
        Decay { t, y }
    }

    #[test]
    fn recovers_an_exponential_decay_from_a_poor_start() {
        let inf = f64::INFINITY;
        let rep = minimize(
            &decay(),
            &[0.5, 3.0],
            &[-inf, 0.0],
            &[inf, inf],
            &LmSettings::default(),
        );
        assert_eq!(rep.status, FitStatus::Converged);
        // Noise-free data: the optimum is exact; 1e-6 covers the QP's interior-point tolerance.
        assert!(
            (rep.theta[0] - 2.0).abs() < 1e-6 && (rep.theta[1] - 0.7).abs() < 1e-6,
            "{:?}",
            rep.theta
        );
    }

    #[test]
    fn stops_at_a_bound_when_the_optimum_lies_beyond_it() {
        let rep = minimize(
            &decay(),
            &[1.0, 0.1],
            &[0.0, 0.0],
            &[10.0, 0.5],
            &LmSettings::default(),
        );
        assert!((rep.theta[1] - 0.5).abs() < 1e-7, "{:?}", rep.theta);
    }

    #[test]
    fn an_iteration_limit_is_a_status_not_a_failure() {
        let settings = LmSettings {
            max_iterations: 1,
            ..LmSettings::default()
        };
        let inf = f64::INFINITY;
        let rep = minimize(&decay(), &[0.5, 3.0], &[-inf, 0.0], &[inf, inf], &settings);
        assert_eq!(rep.status, FitStatus::IterationLimit);
        assert!(rep.theta.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn numerical_jacobian_matches_the_analytic_one() {
        let d = decay();
        let th = [2.0, 0.7];
        let mut r = vec![0.0; d.len()];
        d.eval(&th, &mut r);
        let inf = f64::INFINITY;
        let j = jacobian(&d, &th, &r, &[-inf, -inf], &[inf, inf]);
        for (i, t) in d.t.iter().enumerate() {
            let (da, db) = ((-0.7 * t).exp(), -2.0 * t * (-0.7 * t).exp());
            // Central differences: O(h²) truncation ≈ 1e-12 and O(eps/h) rounding ≈ 1e-10.
            assert!((j[(i, 0)] - da).abs() < 1e-8 && (j[(i, 1)] - db).abs() < 1e-8);
        }
    }
}
