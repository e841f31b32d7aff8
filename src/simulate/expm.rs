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

/// e^A by scaling and squaring with the [13/13] Padé approximant.
pub fn expm(a: &Mat<f64>) -> Mat<f64> {
    let n = a.nrows();
    let norm = a.norm_l1();
    let s = if norm > THETA13 {
        (norm / THETA13).log2().ceil() as i32
    } else {
        0
    };
    let a = a * faer::Scale(0.5_f64.powi(s));
    let id = Mat::<f64>::identity(n, n);
    let a2 = &a * &a;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let b = &B13;
    let u_inner = &a6
        * (&a6 * faer::Scale(b[13]) + &a4 * faer::Scale(b[11]) + &a2 * faer::Scale(b[9]))
        + &a6 * faer::Scale(b[7])
        + &a4 * faer::Scale(b[5])
        + &a2 * faer::Scale(b[3])
        + &id * faer::Scale(b[1]);
    let u = &a * &u_inner;
    let v = &a6 * (&a6 * faer::Scale(b[12]) + &a4 * faer::Scale(b[10]) + &a2 * faer::Scale(b[8]))
        + &a6 * faer::Scale(b[6])
        + &a4 * faer::Scale(b[4])
        + &a2 * faer::Scale(b[2])
        + &id * faer::Scale(b[0]);
    // r = (V − U)⁻¹ (V + U)
    let p = &v + &u;
    let q = &v - &u;
    let mut r = q.partial_piv_lu().solve(&p);
    for _ in 0..s {
        r = &r * &r;
    }
    r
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
