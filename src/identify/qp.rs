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

    /// As [`Self::solve`], for bounds alone (`ineq` empty) and a few variables, as the
    /// Levenberg–Marquardt steps ask dozens of times a fit: a primal active-set method
    /// ([`Self::active_set`]) between the unconstrained minimiser and Clarabel, which takes
    /// the problems that method does not end on. The first estimates' least squares keep
    /// [`Self::solve`].
    pub fn solve_bounds(&self) -> Result<Vec<f64>, QpError> {
        if let Some(x) = self.interior_minimiser() {
            return Ok(x);
        }
        if self.ineq.is_empty() {
            if let Some(x) = self.active_set() {
                return Ok(x);
            }
        }
        self.solve()
    }

    /// The bounds-only QP by a primal active-set method (Nocedal and Wright, *Numerical
    /// Optimization*, 2nd ed., 2006, §16.5): from the point of the box nearest 0, each
    /// iteration minimises over the variables not held at a bound, moves toward that
    /// minimiser as far as the box allows (holding the bound it meets), and at a face's
    /// minimiser frees the held variable whose multiplier has the wrong sign. Finite for a
    /// positive definite H; the answer is returned only where its KKT conditions hold (the
    /// free gradient below 1e-9 of the problem's scale, each held bound's multiplier of the
    /// right sign), else None: H not positive definite on a face, an empty box, or more than
    /// 10(n + 1) iterations.
    fn active_set(&self) -> Option<Vec<f64>> {
        let n = self.gradient.len();
        let inf = f64::INFINITY;
        let lo: Vec<f64> = (0..n)
            .map(|j| self.lower.get(j).copied().unwrap_or(-inf))
            .collect();
        let hi: Vec<f64> = (0..n)
            .map(|j| self.upper.get(j).copied().unwrap_or(inf))
            .collect();
        if lo
            .iter()
            .zip(&hi)
            .any(|(l, h)| l.is_nan() || h.is_nan() || l > h)
        {
            return None;
        }
        let h = |i: usize, j: usize| 0.5 * (self.hessian[(i, j)] + self.hessian[(j, i)]);
        let grad = |x: &[f64]| -> Vec<f64> {
            (0..n)
                .map(|i| self.gradient[i] + (0..n).map(|j| h(i, j) * x[j]).sum::<f64>())
                .collect()
        };
        let mut x: Vec<f64> = (0..n).map(|j| 0.0_f64.clamp(lo[j], hi[j])).collect();
        // Held at a bound: None free, Some(false) the lower, Some(true) the upper.
        let mut held: Vec<Option<bool>> = (0..n)
            .map(|j| {
                if x[j] == lo[j] {
                    Some(false)
                } else if x[j] == hi[j] {
                    Some(true)
                } else {
                    None
                }
            })
            .collect();
        let scale = 1.0
            + self.gradient.iter().map(|g| g.abs()).fold(0.0, f64::max)
            + (0..n).map(|i| h(i, i).abs()).fold(0.0, f64::max);
        let tol = 1e-9 * scale;
        for _ in 0..10 * (n + 1) {
            let free: Vec<usize> = (0..n).filter(|&j| held[j].is_none()).collect();
            // The face's minimiser: H_FF·x_F = −(g_F + H_FW·x_W).
            let target = if free.is_empty() {
                x.clone()
            } else {
                let m = free.len();
                let hff = Mat::from_fn(m, m, |a, b| h(free[a], free[b]));
                let rhs = Mat::from_fn(m, 1, |a, _| {
                    let i = free[a];
                    -(self.gradient[i]
                        + (0..n)
                            .filter(|j| held[*j].is_some())
                            .map(|j| h(i, j) * x[j])
                            .sum::<f64>())
                });
                let xf = hff.llt(faer::Side::Lower).ok()?.solve(&rhs);
                let mut t = x.clone();
                for (a, &i) in free.iter().enumerate() {
                    t[i] = xf[(a, 0)];
                }
                t
            };
            // As far toward it as the box allows.
            let mut alpha = 1.0;
            let mut blocking = None;
            for &i in &free {
                let d = target[i] - x[i];
                let room = if d < 0.0 {
                    (lo[i] - x[i]) / d
                } else if d > 0.0 {
                    (hi[i] - x[i]) / d
                } else {
                    inf
                };
                if room < alpha {
                    alpha = room.max(0.0);
                    blocking = Some((i, d > 0.0));
                }
            }
            for &i in &free {
                x[i] += alpha * (target[i] - x[i]);
            }
            if let Some((i, upper)) = blocking {
                x[i] = if upper { hi[i] } else { lo[i] };
                held[i] = Some(upper);
                continue;
            }
            // At the face's minimiser: a held bound whose multiplier has the wrong sign (the
            // gradient pointing into the box) is freed, the most violated first.
            let g = grad(&x);
            let worst = (0..n)
                .filter_map(|j| match held[j] {
                    Some(false) if g[j] < -tol => Some((j, -g[j])),
                    Some(true) if g[j] > tol => Some((j, g[j])),
                    _ => None,
                })
                .max_by(|a, b| a.1.total_cmp(&b.1));
            match worst {
                Some((j, _)) => held[j] = None,
                None => {
                    let kkt = (0..n).all(|j| {
                        x[j].is_finite()
                            && x[j] >= lo[j]
                            && x[j] <= hi[j]
                            && match held[j] {
                                None => g[j].abs() <= tol,
                                Some(false) => g[j] >= -tol,
                                Some(true) => g[j] <= tol,
                            }
                    });
                    return kkt.then_some(x);
                }
            }
        }
        None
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
    fn the_active_set_method_finds_clarabel_s_optimum_on_random_boxes() {
        // 2 000 random convex QPs of 1 to 8 variables (H = AᵀA + 0.05·I, A 8×n normal), each
        // bound finite or not and the box placed about 0 or off it (0 outside), against
        // Clarabel. Clarabel stops at a duality gap of about 1e-8 relative: the active set's
        // objective must be no worse than Clarabel's by 1e-7 of the objective's scale, and the
        // two points agree within 1e-4 (the problems' condition numbers reach about 10³). Where
        // the minimiser crosses no bound the active set is not needed; at least half of them
        // must hold some bound, and the method must end (KKT checked) on every one.
        let mut rng = crate::synth::Rng::new(0xb0c5);
        let inf = f64::INFINITY;
        let mut bounded = 0;
        for case in 0..2_000 {
            let n = 1 + case % 8;
            let a: Vec<f64> = (0..8 * n).map(|_| rng.normal()).collect();
            let h = Mat::from_fn(n, n, |i, j| {
                (0..8).map(|k| a[k * n + i] * a[k * n + j]).sum::<f64>()
                    + if i == j { 0.05 } else { 0.0 }
            });
            let g: Vec<f64> = (0..n).map(|_| 3.0 * rng.normal()).collect();
            let off = if case % 3 == 0 {
                2.0 * rng.normal()
            } else {
                0.0
            };
            let lower: Vec<f64> = (0..n)
                .map(|_| {
                    if rng.uniform() < 0.8 {
                        off - rng.uniform()
                    } else {
                        -inf
                    }
                })
                .collect();
            let upper: Vec<f64> = (0..n)
                .map(|_| {
                    if rng.uniform() < 0.8 {
                        off + rng.uniform()
                    } else {
                        inf
                    }
                })
                .collect();
            let qp = BoxQp {
                hessian: &h,
                gradient: &g,
                lower: &lower,
                upper: &upper,
                ineq: &[],
            };
            if qp.interior_minimiser().is_some() {
                continue;
            }
            bounded += 1;
            let x = qp
                .active_set()
                .unwrap_or_else(|| panic!("case {case}: no end"));
            let y = qp.solve().expect("Clarabel solves");
            let f = |x: &[f64]| -> f64 {
                (0..n)
                    .map(|i| {
                        g[i] * x[i] + 0.5 * (0..n).map(|j| x[i] * h[(i, j)] * x[j]).sum::<f64>()
                    })
                    .sum()
            };
            let (fx, fy) = (f(&x), f(&y));
            assert!(
                fx <= fy + 1e-7 * (1.0 + fy.abs()),
                "case {case}: {fx} against Clarabel's {fy}"
            );
            for j in 0..n {
                assert!(x[j] >= lower[j] && x[j] <= upper[j], "case {case}: {x:?}");
                assert!(
                    (x[j] - y[j]).abs() < 1e-4,
                    "case {case}: {x:?} against {y:?}"
                );
            }
        }
        assert!(bounded >= 1_000, "only {bounded} of 2 000 held a bound");
    }

    #[test]
    fn an_empty_box_or_an_indefinite_face_goes_to_clarabel() {
        let h = Mat::from_fn(2, 2, |i, j| if i == j { 1.0 } else { 0.0 });
        let empty = BoxQp {
            hessian: &h,
            gradient: &[1.0, 1.0],
            lower: &[1.0, 0.0],
            upper: &[0.0, 1.0],
            ineq: &[],
        };
        assert!(empty.active_set().is_none());
        assert!(empty.solve_bounds().is_err());
        // Negative curvature: no Cholesky of the face, so the method declines it.
        let saddle = Mat::from_fn(2, 2, |i, j| match (i, j) {
            (0, 0) => 1.0,
            (1, 1) => -1.0,
            _ => 0.0,
        });
        let indefinite = BoxQp {
            hessian: &saddle,
            gradient: &[1.0, 0.5],
            lower: &[-1.0, -1.0],
            upper: &[1.0, 1.0],
            ineq: &[],
        };
        assert!(indefinite.active_set().is_none());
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
