//! Small dense quadratic programs with box bounds and linear inequalities, solved by Clarabel
//! (or, when the unconstrained minimiser already satisfies them, by one Cholesky solve).
//!
//! minimise ½ xᵀ H x + gᵀ x  subject to  lower ≤ x ≤ upper,  G x ≤ h
//!
//! Clarabel takes `A x + s = b, s ∈ K`: each finite bound and each row of G becomes one row of A
//! in the non-negative cone. H must be symmetric positive semidefinite; only its upper triangle
//! is passed, as Clarabel expects.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use faer::linalg::solvers::Solve;
use faer::Mat;

/// A QP's data. `ineq` rows are `(coefficients, bound)` meaning `coefficients · x ≤ bound`.
pub struct BoxQp<'a> {
    pub hessian: &'a Mat<f64>,
    pub gradient: &'a [f64],
    pub lower: &'a [f64],
    pub upper: &'a [f64],
    pub ineq: &'a [(Vec<f64>, f64)],
}

/// Why a QP gave no usable solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    #[error("the QP solver could not be set up: {0}")]
    Setup(String),
    #[error("the QP solver stopped with status {0}")]
    Status(String),
}

impl BoxQp<'_> {
    /// Solves the QP; an "almost solved" status is accepted (reduced accuracy is still a
    /// descent step for the Levenberg–Marquardt loop, which checks the cost itself).
    pub fn solve(&self) -> Result<Vec<f64>, QpError> {
        let n = self.gradient.len();
        if let Some(x) = self.interior_minimiser() {
            return Ok(x);
        }
        let p = upper_triangle(self.hessian);
        let (a, b) = self.constraints(n);
        let m = b.len();
        let cones = if m > 0 {
            vec![NonnegativeConeT(m)]
        } else {
            Vec::new()
        };
        let settings = DefaultSettings {
            verbose: false,
            max_iter: 200,
            ..DefaultSettings::default()
        };
        let mut solver = DefaultSolver::new(&p, self.gradient, &a, &b, &cones, settings)
            .map_err(|e| QpError::Setup(format!("{e:?}")))?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(solver.solution.x.clone()),
            s => Err(QpError::Status(format!("{s:?}"))),
        }
    }

    /// The unconstrained minimiser −H⁻¹g (Cholesky), when H is positive definite and the point
    /// satisfies every bound and inequality: a convex QP's solution then, exactly, without the
    /// interior-point iterations. Most first estimates and damped steps are of this kind.
    fn interior_minimiser(&self) -> Option<Vec<f64>> {
        let n = self.gradient.len();
        let h = Mat::from_fn(n, n, |i, j| {
            0.5 * (self.hessian[(i, j)] + self.hessian[(j, i)])
        });
        let llt = h.llt(faer::Side::Lower).ok()?;
        let rhs = Mat::from_fn(n, 1, |i, _| -self.gradient[i]);
        let x = llt.solve(&rhs);
        let x: Vec<f64> = (0..n).map(|i| x[(i, 0)]).collect();
        let inside = x.iter().enumerate().all(|(j, v)| {
            v.is_finite()
                && self.lower.get(j).is_none_or(|l| *v >= *l)
                && self.upper.get(j).is_none_or(|u| *v <= *u)
        });
        let feasible = self
            .ineq
            .iter()
            .all(|(c, b)| c.iter().zip(&x).map(|(c, x)| c * x).sum::<f64>() <= *b);
        (inside && feasible).then_some(x)
    }

    fn constraints(&self, n: usize) -> (CscMatrix<f64>, Vec<f64>) {
        let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
        for j in 0..n {
            if self.upper.get(j).is_some_and(|u| u.is_finite()) {
                rows.push((vec![(j, 1.0)], self.upper[j]));
            }
            if self.lower.get(j).is_some_and(|l| l.is_finite()) {
                rows.push((vec![(j, -1.0)], -self.lower[j]));
            }
        }
        for (coef, bound) in self.ineq {
            rows.push((
                coef.iter()
                    .copied()
                    .enumerate()
                    .filter(|(_, c)| *c != 0.0)
                    .collect(),
                *bound,
            ));
        }
        let (mut ii, mut jj, mut vv) = (Vec::new(), Vec::new(), Vec::new());
        for (i, (entries, _)) in rows.iter().enumerate() {
            for &(j, v) in entries {
                ii.push(i);
                jj.push(j);
                vv.push(v);
            }
        }
        let b = rows.iter().map(|(_, b)| *b).collect::<Vec<_>>();
        (CscMatrix::new_from_triplets(b.len(), n, ii, jj, vv), b)
    }
}

fn upper_triangle(h: &Mat<f64>) -> CscMatrix<f64> {
    let n = h.nrows();
    let (mut ii, mut jj, mut vv) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..=j {
            // Symmetrise: the callers build JᵀJ, whose rounding can differ in the two halves.
            let v = 0.5 * (h[(i, j)] + h[(j, i)]);
            if v != 0.0 {
                ii.push(i);
                jj.push(j);
                vv.push(v);
            }
        }
    }
    CscMatrix::new_from_triplets(n, n, ii, jj, vv)
}

/// Bounded linear least squares: minimise ‖A x − b‖² subject to the bounds and inequalities.
/// Columns are scaled to unit norm before solving, so parameters of very different sizes (kp/m
/// next to a dead time) are equally well conditioned.
pub fn bounded_least_squares(
    a: &Mat<f64>,
    b: &[f64],
    lower: &[f64],
    upper: &[f64],
    ineq: &[(Vec<f64>, f64)],
) -> Result<Vec<f64>, QpError> {
    let gram = a.transpose() * a;
    let atb: Vec<f64> = (0..a.ncols())
        .map(|j| (0..a.nrows()).map(|i| a[(i, j)] * b[i]).sum::<f64>())
        .collect();
    bounded_least_squares_gram(&gram, &atb, lower, upper, ineq)
}

/// [`bounded_least_squares`] from the normal equations: `gram` = AᵀA and `atb` = Aᵀb, for a
/// caller that accumulates them as it makes the rows rather than storing A. Column j's norm is
/// √(AᵀA)ⱼⱼ, so the scaling is the same.
pub fn bounded_least_squares_gram(
    gram: &Mat<f64>,
    atb: &[f64],
    lower: &[f64],
    upper: &[f64],
    ineq: &[(Vec<f64>, f64)],
) -> Result<Vec<f64>, QpError> {
    let n = gram.ncols();
    let scale: Vec<f64> = (0..n)
        .map(|j| {
            let norm = gram[(j, j)].max(0.0).sqrt();
            if norm > 0.0 {
                1.0 / norm
            } else {
                1.0
            }
        })
        .collect();
    // ‖A S z − b‖² = zᵀ(SᵀAᵀA S)z − 2 bᵀ A S z + const: H = 2 SᵀAᵀAS, g = −2 SᵀAᵀb.
    let hessian = Mat::from_fn(n, n, |i, j| 2.0 * gram[(i, j)] * scale[i] * scale[j]);
    let gradient: Vec<f64> = (0..n).map(|j| -2.0 * atb[j] * scale[j]).collect();
    let lo: Vec<f64> = lower.iter().zip(&scale).map(|(l, s)| l / s).collect();
    let hi: Vec<f64> = upper.iter().zip(&scale).map(|(u, s)| u / s).collect();
    let ineq_z: Vec<(Vec<f64>, f64)> = ineq
        .iter()
        .map(|(c, h)| (c.iter().zip(&scale).map(|(c, s)| c * s).collect(), *h))
        .collect();
    let z = BoxQp {
        hessian: &hessian,
        gradient: &gradient,
        lower: &lo,
        upper: &hi,
        ineq: &ineq_z,
    }
    .solve()?;
    Ok(z.iter().zip(&scale).map(|(z, s)| z * s).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unconstrained_least_squares_matches_the_normal_equations() {
        // y = 2 + 3 t exactly: the solution is (2, 3).
        let t: Vec<f64> = (0..20).map(|k| k as f64 * 0.1).collect();
        let a = Mat::from_fn(t.len(), 2, |i, j| if j == 0 { 1.0 } else { t[i] });
        let b: Vec<f64> = t.iter().map(|t| 2.0 + 3.0 * t).collect();
        let inf = f64::INFINITY;
        let x = bounded_least_squares(&a, &b, &[-inf, -inf], &[inf, inf], &[]).expect("solves");
        // Interior-point tolerance 1e-8 on the gap: 1e-6 on x is comfortably above it.
        assert!(
            (x[0] - 2.0).abs() < 1e-6 && (x[1] - 3.0).abs() < 1e-6,
            "{x:?}"
        );
    }

    #[test]
    fn an_active_bound_clips_the_solution_and_the_rest_adjusts() {
        // Fit y = 2 + 3 t with slope ≤ 1: the optimum has slope 1 and the LS intercept
        // mean(y) − mean(t) = 2 + 2 mean(t).
        let t: Vec<f64> = (0..20).map(|k| k as f64 * 0.1).collect();
        let a = Mat::from_fn(t.len(), 2, |i, j| if j == 0 { 1.0 } else { t[i] });
        let b: Vec<f64> = t.iter().map(|t| 2.0 + 3.0 * t).collect();
        let mean_t = t.iter().sum::<f64>() / t.len() as f64;
        let x = bounded_least_squares(
            &a,
            &b,
            &[f64::NEG_INFINITY, 0.0],
            &[f64::INFINITY, 1.0],
            &[],
        )
        .expect("solves");
        assert!(
            (x[1] - 1.0).abs() < 1e-6 && (x[0] - (2.0 + 2.0 * mean_t)).abs() < 1e-5,
            "{x:?}"
        );
    }

    #[test]
    fn a_general_inequality_is_respected() {
        // minimise (x0 − 1)² + (x1 − 1)² with x0 + x1 ≤ 1: the answer is (½, ½).
        let h = Mat::from_fn(2, 2, |i, j| if i == j { 2.0 } else { 0.0 });
        let qp = BoxQp {
            hessian: &h,
            gradient: &[-2.0, -2.0],
            lower: &[],
            upper: &[],
            ineq: &[(vec![1.0, 1.0], 1.0)],
        };
        let x = qp.solve().expect("solves");
        assert!(
            (x[0] - 0.5).abs() < 1e-6 && (x[1] - 0.5).abs() < 1e-6,
            "{x:?}"
        );
    }
}
