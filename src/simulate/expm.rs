//! The matrix exponential, and the exact zero-order-hold discretisation built on it.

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
    let rows: Vec<f64> = (0..n * n).map(|k| a[(k / n, k % n)]).collect();
    let e = expm_rows(n, &rows);
    Mat::from_fn(n, n, |i, j| e[i * n + j])
}

/// [`expm`] of an n×n matrix stored by rows, on plain slices: the fits discretise small
/// systems thousands of times, where a general matrix library's per-product set-up and
/// allocations cost more than the arithmetic.
pub fn expm_rows(n: usize, a: &[f64]) -> Vec<f64> {
    let norm = (0..n)
        .map(|j| (0..n).map(|i| a[i * n + j].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    if !norm.is_finite() {
        // An infinite or NaN entry has no exponential; squaring 2^31 times would not find one.
        return vec![f64::NAN; n * n];
    }
    if let Some((_, b)) = LOW_DEGREE.iter().find(|(theta, _)| norm <= *theta) {
        let (u, v) = pade_low(n, a, b);
        return solve_pade(n, u, v);
    }
    let s = if norm > THETA13 {
        (norm / THETA13).log2().ceil() as i32
    } else {
        0
    };
    let scale = 0.5_f64.powi(s);
    let scaled: Vec<f64> = a.iter().map(|v| v * scale).collect();
    let (u, v) = pade13(n, &scaled);
    let mut r = solve_pade(n, u, v);
    let mut square = vec![0.0; n * n];
    for _ in 0..s {
        matmul(n, &r, &r, &mut square);
        std::mem::swap(&mut r, &mut square);
    }
    r
}

/// out = a·b for n×n matrices by rows.
fn matmul(n: usize, a: &[f64], b: &[f64], out: &mut [f64]) {
    out.iter_mut().for_each(|v| *v = 0.0);
    for i in 0..n {
        for k in 0..n {
            let aik = a[i * n + k];
            if aik != 0.0 {
                for j in 0..n {
                    out[i * n + j] += aik * b[k * n + j];
                }
            }
        }
    }
}

fn product(n: usize, a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; n * n];
    matmul(n, a, b, &mut out);
    out
}

/// U = A·Σ b_{2j+1} A^{2j} and V = Σ b_{2j} A^{2j} for a degree-m approximant (m ≤ 9).
fn pade_low(n: usize, a: &[f64], b: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let a2 = product(n, a, a);
    let mut power = identity(n);
    let mut next = vec![0.0; n * n];
    let (mut u_inner, mut v) = (vec![0.0; n * n], vec![0.0; n * n]);
    for j in 0..b.len() / 2 {
        if j > 0 {
            matmul(n, &power, &a2, &mut next);
            std::mem::swap(&mut power, &mut next);
        }
        for k in 0..n * n {
            u_inner[k] += b[2 * j + 1] * power[k];
            v[k] += b[2 * j] * power[k];
        }
    }
    (product(n, a, &u_inner), v)
}

fn identity(n: usize) -> Vec<f64> {
    let mut m = vec![0.0; n * n];
    (0..n).for_each(|i| m[i * n + i] = 1.0);
    m
}

/// U and V of the [13/13] approximant, with Higham's grouping of the powers.
fn pade13(n: usize, a: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let id = identity(n);
    let a2 = product(n, a, a);
    let a4 = product(n, &a2, &a2);
    let a6 = product(n, &a4, &a2);
    let b = &B13;
    let combine = |c6: f64, c4: f64, c2: f64, c0: f64| -> Vec<f64> {
        (0..n * n)
            .map(|k| c6 * a6[k] + c4 * a4[k] + c2 * a2[k] + c0 * id[k])
            .collect()
    };
    let high_u = combine(b[13], b[11], b[9], 0.0);
    let low_u = combine(b[7], b[5], b[3], b[1]);
    let high_v = combine(b[12], b[10], b[8], 0.0);
    let low_v = combine(b[6], b[4], b[2], b[0]);
    let mut u_inner = product(n, &a6, &high_u);
    u_inner.iter_mut().zip(&low_u).for_each(|(u, l)| *u += l);
    let mut v = product(n, &a6, &high_v);
    v.iter_mut().zip(&low_v).for_each(|(v, l)| *v += l);
    (product(n, a, &u_inner), v)
}

/// r = (V − U)⁻¹ (V + U), by LU with partial pivoting.
fn solve_pade(n: usize, u: Vec<f64>, v: Vec<f64>) -> Vec<f64> {
    let mut q: Vec<f64> = v.iter().zip(&u).map(|(v, u)| v - u).collect();
    let mut p: Vec<f64> = v.iter().zip(&u).map(|(v, u)| v + u).collect();
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&i, &j| q[i * n + col].abs().total_cmp(&q[j * n + col].abs()))
            .unwrap_or(col);
        if pivot != col {
            for j in 0..n {
                q.swap(col * n + j, pivot * n + j);
                p.swap(col * n + j, pivot * n + j);
            }
        }
        let d = q[col * n + col];
        for i in col + 1..n {
            let f = q[i * n + col] / d;
            if f != 0.0 {
                for j in col..n {
                    q[i * n + j] -= f * q[col * n + j];
                }
                for j in 0..n {
                    p[i * n + j] -= f * p[col * n + j];
                }
            }
        }
    }
    // Back substitution, every column of the right-hand side at once.
    for i in (0..n).rev() {
        let d = q[i * n + i];
        for j in 0..n {
            let mut s = p[i * n + j];
            for k in i + 1..n {
                s -= q[i * n + k] * p[k * n + j];
            }
            p[i * n + j] = s / d;
        }
    }
    p
}

/// `(e^(A h), ∫₀ʰ e^(A σ) dσ · B)`: the exact ZOH step over `h` seconds, from the exponential of
/// the block matrix [[A, B], [0, 0]]·h (Van Loan, 1978).
pub fn zoh(a: &Mat<f64>, b: &Mat<f64>, h: f64) -> (Mat<f64>, Mat<f64>) {
    let n = a.nrows();
    let m = b.ncols();
    let a_rows: Vec<f64> = (0..n * n).map(|k| a[(k / n, k % n)]).collect();
    let b_rows: Vec<f64> = (0..n * m).map(|k| b[(k / m, k % m)]).collect();
    let (ad, bd) = zoh_rows(n, m, &a_rows, &b_rows, h);
    (
        Mat::from_fn(n, n, |i, j| ad[i * n + j]),
        Mat::from_fn(n, m, |i, j| bd[i * m + j]),
    )
}

/// [`zoh`] on matrices stored by rows (A n×n, B n×m): (Ad by rows, Bd by rows).
pub fn zoh_rows(n: usize, m: usize, a: &[f64], b: &[f64], h: f64) -> (Vec<f64>, Vec<f64>) {
    let w = n + m;
    let mut block = vec![0.0; w * w];
    for i in 0..n {
        for j in 0..n {
            block[i * w + j] = a[i * n + j] * h;
        }
        for j in 0..m {
            block[i * w + n + j] = b[i * m + j] * h;
        }
    }
    let e = expm_rows(w, &block);
    let ad = (0..n * n).map(|k| e[(k / n) * w + k % n]).collect();
    let bd = (0..n * m).map(|k| e[(k / m) * w + n + k % m]).collect();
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
