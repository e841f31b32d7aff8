//! The matrix exponential, and the exact zero-order-hold discretisation built on it.

use faer::linalg::solvers::Solve;
use faer::Mat;

/// Padé [13/13] coefficients of Higham (2005), "The scaling and squaring method for the matrix
/// exponential revisited", SIAM J. Matrix Anal. Appl. 26(4), table 2.3; MATLAB's `expm`.
const B13: [f64; 14] = [
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
];
/// Largest 1-norm for which the [13/13] approximant is accurate to unit roundoff (Higham).
const THETA13: f64 = 5.371920351148152;

/// The lower-degree approximants of Higham's table 2.3 with the largest 1-norm each is accurate
/// to unit roundoff for: small steps (most ZOH discretisations) need far fewer products.
const LOW_DEGREE: [(f64, &[f64]); 4] = [
    (1.495585217958292e-2, &[120.0, 60.0, 12.0, 1.0]),
    (
        2.539398330063230e-1,
        &[30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0],
    ),
    (
        9.504178996162932e-1,
        &[
            17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0,
        ],
    ),
    (
        2.097847961257068e0,
        &[
            17643225600.0,
            8821612800.0,
            2075673600.0,
            302702400.0,
            30270240.0,
            2162160.0,
            110880.0,
            3960.0,
            90.0,
            1.0,
        ],
    ),
];

/// e^A by scaling and squaring with Padé approximants, the degree chosen from the 1-norm as in
/// Higham (2005) algorithm 2.3 (MATLAB's `expm`).
pub fn expm(a: &Mat<f64>) -> Mat<f64> {
    let n = a.nrows();
    let norm = a.norm_l1();
    if !norm.is_finite() {
        // An infinite or NaN entry has no exponential; squaring 2^31 times would not find one.
        return Mat::from_fn(n, n, |_, _| f64::NAN);
    }
    if let Some((_, b)) = LOW_DEGREE.iter().find(|(theta, _)| norm <= *theta) {
        let (u, v) = pade_low(a, b);
        return solve_pade(&u, &v);
    }
    let s = if norm > THETA13 {
        (norm / THETA13).log2().ceil() as i32
    } else {
        0
    };
    let a = a * faer::Scale(0.5_f64.powi(s));
    let (u, v) = pade13(&a);
    let mut r = solve_pade(&u, &v);
    for _ in 0..s {
        r = &r * &r;
    }
    r
}

/// U = A·Σ b_{2j+1} A^{2j} and V = Σ b_{2j} A^{2j} for a degree-m approximant (m ≤ 9).
fn pade_low(a: &Mat<f64>, b: &[f64]) -> (Mat<f64>, Mat<f64>) {
    let n = a.nrows();
    let a2 = a * a;
    let mut power = Mat::<f64>::identity(n, n);
    let (mut u_inner, mut v) = (Mat::<f64>::zeros(n, n), Mat::<f64>::zeros(n, n));
    for j in 0..b.len() / 2 {
        if j > 0 {
            power = &power * &a2;
        }
        for c in 0..n {
            for r in 0..n {
                u_inner[(r, c)] += b[2 * j + 1] * power[(r, c)];
                v[(r, c)] += b[2 * j] * power[(r, c)];
            }
        }
    }
    (a * &u_inner, v)
}

/// U and V of the [13/13] approximant, with Higham's grouping of the powers.
fn pade13(a: &Mat<f64>) -> (Mat<f64>, Mat<f64>) {
    let n = a.nrows();
    let id = Mat::<f64>::identity(n, n);
    let a2 = a * a;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let b = &B13;
    let u_inner = &a6
        * (&a6 * faer::Scale(b[13]) + &a4 * faer::Scale(b[11]) + &a2 * faer::Scale(b[9]))
        + &a6 * faer::Scale(b[7])
        + &a4 * faer::Scale(b[5])
        + &a2 * faer::Scale(b[3])
        + &id * faer::Scale(b[1]);
    let v = &a6 * (&a6 * faer::Scale(b[12]) + &a4 * faer::Scale(b[10]) + &a2 * faer::Scale(b[8]))
        + &a6 * faer::Scale(b[6])
        + &a4 * faer::Scale(b[4])
        + &a2 * faer::Scale(b[2])
        + &id * faer::Scale(b[0]);
    (a * &u_inner, v)
}

/// r = (V − U)⁻¹ (V + U).
fn solve_pade(u: &Mat<f64>, v: &Mat<f64>) -> Mat<f64> {
    let p = v + u;
    let q = v - u;
    q.partial_piv_lu().solve(&p)
}

/// `(e^(A h), ∫₀ʰ e^(A σ) dσ · B)`: the exact ZOH step over `h` seconds, from the exponential of
/// the block matrix [[A, B], [0, 0]]·h (Van Loan, 1978).
pub fn zoh(a: &Mat<f64>, b: &Mat<f64>, h: f64) -> (Mat<f64>, Mat<f64>) {
    let n = a.nrows();
    let m = b.ncols();
    let block = Mat::<f64>::from_fn(n + m, n + m, |i, j| match (i < n, j < n) {
        (true, true) => a[(i, j)] * h,
        (true, false) => b[(i, j - n)] * h,
        _ => 0.0,
    });
    let e = expm(&block);
    let ad = Mat::from_fn(n, n, |i, j| e[(i, j)]);
    let bd = Mat::from_fn(n, m, |i, j| e[(i, n + j)]);
    (ad, bd)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_approximant_degree_matches_the_taylor_series() {
        // One 3x3 matrix scaled into each degree's range (3, 5, 7, 9 and 13 with squaring):
        // against a 60-term Taylor series (exact to rounding for norms this small), 1e-13.
        let base = [[0.3, -1.1, 0.4], [0.7, -0.2, 0.9], [-0.5, 0.6, -0.8]];
        for scale in [0.005, 0.1, 0.4, 1.0, 2.5, 9.0] {
            let a = Mat::<f64>::from_fn(3, 3, |i, j| base[i][j] * scale);
            let e = expm(&a);
            let mut term = Mat::<f64>::identity(3, 3);
            let mut sum = term.clone();
            for k in 1..60 {
                term = &term * &a * faer::Scale(1.0 / k as f64);
                sum = &sum + &term;
            }
            for i in 0..3 {
                for j in 0..3 {
                    let tol = 1e-13 * (1.0 + sum[(i, j)].abs()) * (1.0 + scale);
                    assert!(
                        (e[(i, j)] - sum[(i, j)]).abs() < tol,
                        "scale {scale}: {e:?} vs {sum:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn exponential_of_a_rotation_generator_is_a_rotation() {
        let t = 2.5_f64;
        let a = Mat::<f64>::from_fn(2, 2, |i, j| [[0.0, -t], [t, 0.0]][i][j]);
        let e = expm(&a);
        let expect = [[t.cos(), -t.sin()], [t.sin(), t.cos()]];
        for i in 0..2 {
            for j in 0..2 {
                // Higham's method is backward stable: a few eps times the scaled norm.
                assert!((e[(i, j)] - expect[i][j]).abs() < 1e-14, "{e:?}");
            }
        }
    }

    #[test]
    fn exponential_of_a_large_diagonal_uses_squaring_correctly() {
        let a = Mat::<f64>::from_fn(2, 2, |i, j| if i == j { [-20.0, 3.0][i] } else { 0.0 });
        let e = expm(&a);
        assert!((e[(0, 0)] / (-20.0_f64).exp() - 1.0).abs() < 1e-12);
        assert!((e[(1, 1)] / 3.0_f64.exp() - 1.0).abs() < 1e-13);
    }

    #[test]
    fn exponential_of_a_nilpotent_matrix_is_its_finite_series() {
        // [[0,1],[0,0]] -> I + A exactly
        let a = Mat::<f64>::from_fn(2, 2, |i, j| if i == 0 && j == 1 { 1.0 } else { 0.0 });
        let e = expm(&a);
        assert!((e[(0, 1)] - 1.0).abs() < 1e-15 && (e[(0, 0)] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn zoh_of_a_first_order_lag_matches_its_closed_form() {
        // ẋ = −a x + u: Ad = e^(−a h), Bd = (1 − e^(−a h))/a
        let (a, h) = (3.0_f64, 0.07_f64);
        let (ad, bd) = zoh(
            &Mat::from_fn(1, 1, |_, _| -a),
            &Mat::from_fn(1, 1, |_, _| 1.0),
            h,
        );
        assert!((ad[(0, 0)] - (-a * h).exp()).abs() < 1e-15);
        assert!((bd[(0, 0)] - (1.0 - (-a * h).exp()) / a).abs() < 1e-15);
    }
}
