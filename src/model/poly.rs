//! Real polynomials in descending powers of s: arithmetic, evaluation and roots.
//!
//! A polynomial is a slice `[c_n, ..., c_1, c_0]` meaning `c_n s^n + ... + c_0`, as MATLAB and
//! python-control write transfer-function coefficients.

use faer::{c64, Mat};

/// Removes leading (highest-power) coefficients that are exactly zero; keeps at least one.
pub fn trim(p: &[f64]) -> Vec<f64> {
    let first = p
        .iter()
        .position(|&c| c != 0.0)
        .unwrap_or(p.len().saturating_sub(1));
    let mut out = p[first.min(p.len())..].to_vec();
    if out.is_empty() {
        out.push(0.0);
    }
    out
}

/// The degree of a trimmed polynomial (the zero polynomial has degree 0 here).
pub fn degree(p: &[f64]) -> usize {
    trim(p).len() - 1
}

/// Product of two polynomials.
pub fn mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    if a.is_empty() || b.is_empty() {
        return vec![0.0];
    }
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, &x) in a.iter().enumerate() {
        for (j, &y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// Sum of two polynomials, aligned on the constant term.
pub fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = a.len().max(b.len());
    let mut out = vec![0.0; n];
    for (k, &x) in a.iter().rev().enumerate() {
        out[n - 1 - k] += x;
    }
    for (k, &y) in b.iter().rev().enumerate() {
        out[n - 1 - k] += y;
    }
    trim(&out)
}

/// `a` scaled by `k`.
pub fn scale(a: &[f64], k: f64) -> Vec<f64> {
    a.iter().map(|&c| c * k).collect()
}

/// Value at a complex point, by Horner's rule.
pub fn eval(p: &[f64], s: c64) -> c64 {
    p.iter().fold(c64::new(0.0, 0.0), |acc, &c| acc * s + c)
}

/// Value at a real point.
pub fn eval_real(p: &[f64], s: f64) -> f64 {
    p.iter().fold(0.0, |acc, &c| acc * s + c)
}

/// Derivative.
pub fn derivative(p: &[f64]) -> Vec<f64> {
    let n = p.len();
    if n <= 1 {
        return vec![0.0];
    }
    p[..n - 1]
        .iter()
        .enumerate()
        .map(|(i, &c)| c * (n - 1 - i) as f64)
        .collect()
}

/// The roots, as the eigenvalues of the companion matrix (what MATLAB's `roots` does).
///
/// Trailing zero coefficients are exact roots at the origin and are split off first, so
/// `s^k` factors give exact zeros rather than the ~eps^(1/k) scatter an eigen-solver would give
/// for a k-fold root.
pub fn roots(p: &[f64]) -> Vec<c64> {
    let p = trim(p);
    let zeros_at_origin = p.iter().rev().take_while(|&&c| c == 0.0).count();
    let core = &p[..p.len() - zeros_at_origin];
    let mut out = vec![c64::new(0.0, 0.0); zeros_at_origin];
    let n = core.len().saturating_sub(1);
    if n == 0 {
        return out;
    }
    let lead = core[0];
    let companion = Mat::<f64>::from_fn(n, n, |i, j| {
        if i == 0 {
            -core[j + 1] / lead
        } else if i == j + 1 {
            1.0
        } else {
            0.0
        }
    });
    match companion.eigenvalues() {
        Ok(ev) => out.extend(ev.into_iter().map(clean_imag)),
        // The QR iteration of a companion matrix does not fail in practice; if it ever did,
        // reporting no roots is safer than inventing some.
        Err(_) => {}
    }
    sort_roots(&mut out);
    out
}

/// Imaginary parts below this relative size are rounding of a real root.
fn clean_imag(z: c64) -> c64 {
    if z.im.abs() <= 1e-12 * z.re.abs().max(1.0) {
        c64::new(z.re, 0.0)
    } else {
        z
    }
}

/// Orders roots by real part, then imaginary part, for stable output.
pub fn sort_roots(r: &mut [c64]) {
    r.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
}

/// The monic real polynomial with the given roots (complex roots must come in conjugate pairs;
/// the imaginary rounding left in the product is dropped).
pub fn from_roots(r: &[c64]) -> Vec<f64> {
    let mut acc = vec![c64::new(1.0, 0.0)];
    for &z in r {
        let mut next = vec![c64::new(0.0, 0.0); acc.len() + 1];
        for (i, &c) in acc.iter().enumerate() {
            next[i] += c;
            next[i + 1] -= c * z;
        }
        acc = next;
    }
    acc.into_iter().map(|c| c.re).collect()
}

/// Characteristic polynomial det(sI − A) by the Faddeev–LeVerrier recursion.
///
/// It is exact for the nilpotent and integer-like matrices of the linearised quadrotor (the
/// traces of their powers are exactly zero), where eigenvalue-based methods scatter repeated
/// roots; for the small (n ≤ 12) well-scaled matrices used here it is accurate enough.
pub fn characteristic(a: &Mat<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut coeffs = vec![1.0];
    let mut m = Mat::<f64>::zeros(n, n);
    let mut c_prev = 1.0;
    for k in 1..=n {
        // M_k = A M_{k-1} + c_{k-1} I ; c_k = -tr(A M_k)/k
        let mut next = a * &m;
        for i in 0..n {
            next[(i, i)] += c_prev;
        }
        m = next;
        let am = a * &m;
        let trace: f64 = (0..n).map(|i| am[(i, i)]).sum();
        c_prev = -trace / k as f64;
        coeffs.push(c_prev);
    }
    coeffs
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + b.abs())
    }

    #[test]
    fn roots_of_a_quadratic_with_complex_pair_match_the_formula() {
        // s^2 + 2s + 5 = (s + 1)^2 + 4 -> -1 ± 2j
        let r = roots(&[1.0, 2.0, 5.0]);
        assert_eq!(r.len(), 2);
        assert!(close(r[0].re, -1.0, 1e-12) && close(r[0].im, -2.0, 1e-12));
        assert!(close(r[1].re, -1.0, 1e-12) && close(r[1].im, 2.0, 1e-12));
    }

    #[test]
    fn from_roots_inverts_roots() {
        let p = [2.0, -3.0, 0.5, 7.0, 1.25];
        let monic: Vec<f64> = p.iter().map(|c| c / 2.0).collect();
        let back = from_roots(&roots(&p));
        for (a, b) in back.iter().zip(&monic) {
            // Companion eigenvalues are backward stable: 1e-10 relative is ~1e5 eps for deg 4.
            assert!(close(*a, *b, 1e-10), "{back:?} vs {monic:?}");
        }
    }

    #[test]
    fn roots_at_the_origin_are_exact() {
        let r = roots(&[1.0, 3.0, 0.0, 0.0]);
        assert_eq!(r.iter().filter(|z| z.re == 0.0 && z.im == 0.0).count(), 2);
        assert!(r.iter().any(|z| close(z.re, -3.0, 1e-14)));
    }

    #[test]
    fn characteristic_polynomial_matches_eigenvalues() {
        let a = Mat::<f64>::from_fn(3, 3, |i, j| {
            [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-6.0, -11.0, -6.0]][i][j]
        });
        let c = characteristic(&a);
        for (x, y) in c.iter().zip([1.0, 6.0, 11.0, 6.0]) {
            assert!(close(*x, y, 1e-12));
        }
    }

    #[test]
    fn mul_add_and_derivative_are_consistent() {
        let p = mul(&[1.0, 1.0], &[1.0, -1.0]);
        assert_eq!(p, vec![1.0, 0.0, -1.0]);
        assert_eq!(add(&p, &[1.0]), vec![1.0, 0.0, 0.0]);
        assert_eq!(derivative(&[3.0, 2.0, 1.0]), vec![6.0, 2.0]);
        assert_eq!(trim(&[0.0, 0.0, 2.0]), vec![2.0]);
    }
}
