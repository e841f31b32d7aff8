//! Goodness of fit and parameter uncertainty: fit % as MATLAB's `compare` computes it, and 95 %
//! intervals from the Jacobian at the optimum as `nlparci` computes them.

use faer::{Mat, Side};

/// 100·(1 − ‖y − ŷ‖/‖y − mean(y)‖): MATLAB's NRMSE fit, over the samples with non-zero weight.
pub fn fit_percent(y: &[f64], yhat: &[f64], weight: Option<&[f64]>) -> f64 {
    let w = |k: usize| weight.map_or(1.0, |w| w[k]);
    let (mut sw, mut sy) = (0.0, 0.0);
    for k in 0..y.len() {
        sw += w(k);
        sy += w(k) * y[k];
    }
    let mean = sy / sw;
    let (mut err, mut dev) = (0.0, 0.0);
    for k in 0..y.len() {
        err += w(k) * (y[k] - yhat[k]).powi(2);
        dev += w(k) * (y[k] - mean).powi(2);
    }
    100.0 * (1.0 - (err / dev).sqrt())
}

/// Fit % of a simulation against a measured log signal, leaving out the samples that repeat
/// the previous value exactly (held, not measured), as the fits do.
pub fn fit_percent_measured(y: &[f64], yhat: &[f64]) -> f64 {
    let w: Vec<f64> = (0..y.len())
        .map(|k| if k > 0 && y[k] == y[k - 1] { 0.0 } else { 1.0 })
        .collect();
    fit_percent(y, yhat, Some(&w))
}

/// The 0.975 quantile of Student's t with `dof` degrees of freedom: tabulated values up to 10
/// degrees of freedom, beyond that the Cornish–Fisher expansion of Abramowitz & Stegun 26.7.5
/// around the normal quantile, whose error there is below 1e-5.
pub fn t_quantile_975(dof: usize) -> f64 {
    const TABLE: [f64; 11] = [
        f64::INFINITY,
        12.706204736174698,
        4.302652729749464,
        3.182446305284263,
        2.776445105197793,
        2.570581835636314,
        2.446911851144969,
        2.364624251592785,
        2.306004135204166,
        2.262157162798205,
        2.228138851986274,
    ];
    match dof {
        0..=10 => TABLE[dof],
        _ => {
            let z: f64 = 1.959963984540054;
            let n = dof as f64;
            let (z3, z5, z7, z9) = (z.powi(3), z.powi(5), z.powi(7), z.powi(9));
            z + (z3 + z) / (4.0 * n)
                + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * n * n)
                + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * n.powi(3))
                + (79.0 * z9 + 776.0 * z7 + 1482.0 * z5 - 1920.0 * z3 - 945.0 * z)
                    / (92160.0 * n.powi(4))
        }
    }
}

/// Standard errors sqrt(diag(s² (JᵀJ)⁻¹)) with s² = SSE/(n − p), from the eigen-decomposition
/// of JᵀJ. A direction the data do not determine (eigenvalue below 1e-12 of the largest) gives
/// infinite errors for the parameters in it, rather than a confident-looking number.
pub fn standard_errors(jacobian: &Mat<f64>, sse: f64) -> Vec<f64> {
    let (n, p) = (jacobian.nrows(), jacobian.ncols());
    if n <= p {
        return vec![f64::INFINITY; p];
    }
    let s2 = sse / (n - p) as f64;
    let jtj = jacobian.transpose() * jacobian;
    let Ok(eig) = jtj.self_adjoint_eigen(Side::Lower) else {
        return vec![f64::INFINITY; p];
    };
    let (u, s) = (eig.U(), eig.S().column_vector());
    let largest = (0..p).map(|k| s[k].abs()).fold(0.0, f64::max);
    (0..p)
        .map(|i| {
            let mut var = 0.0;
            for k in 0..p {
                if s[k] <= 1e-12 * largest {
                    if u[(i, k)].abs() > 1e-8 {
                        return f64::INFINITY;
                    }
                    continue;
                }
                var += u[(i, k)].powi(2) / s[k];
            }
            (s2 * var).sqrt()
        })
        .collect()
}

/// The covariance s²(JᵀJ)⁻¹, for intervals of derived quantities (mass = kp/(kp/m), ...).
pub fn covariance(jacobian: &Mat<f64>, sse: f64) -> Option<Mat<f64>> {
    let (n, p) = (jacobian.nrows(), jacobian.ncols());
    if n <= p {
        return None;
    }
    let s2 = sse / (n - p) as f64;
    Some(jtj_inverse(jacobian)? * faer::Scale(s2))
}

/// (JᵀJ)⁻¹ from the eigen-decomposition of JᵀJ; None where an eigenvalue is below 1e-12 of
/// the largest (a direction the data do not determine).
pub(crate) fn jtj_inverse(jacobian: &Mat<f64>) -> Option<Mat<f64>> {
    let p = jacobian.ncols();
    let jtj = jacobian.transpose() * jacobian;
    let eig = jtj.self_adjoint_eigen(Side::Lower).ok()?;
    let (u, s) = (eig.U(), eig.S().column_vector());
    let largest = (0..p).map(|k| s[k].abs()).fold(0.0, f64::max);
    if (0..p).any(|k| s[k] <= 1e-12 * largest) {
        return None;
    }
    Some(Mat::from_fn(p, p, |i, j| {
        (0..p).map(|k| u[(i, k)] * u[(j, k)] / s[k]).sum::<f64>()
    }))
}

/// The standard error of a derived quantity f(θ) with gradient `grad` (the delta method).
pub fn derived_std_error(cov: Option<&Mat<f64>>, grad: &[f64]) -> f64 {
    let Some(c) = cov else { return f64::INFINITY };
    let p = grad.len();
    let var: f64 = (0..p)
        .flat_map(|i| (0..p).map(move |j| (i, j)))
        .map(|(i, j)| grad[i] * c[(i, j)] * grad[j])
        .sum();
    var.max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_match_the_tables() {
        // Tabulated t(0.975, ν).
        for (dof, t) in [
            (3, 3.182446),
            (5, 2.570582),
            (10, 2.228139),
            (30, 2.042272),
            (1000, 1.962339),
        ] {
            assert!(
                (t_quantile_975(dof) - t).abs() < 1e-3 * t,
                "{dof}: {}",
                t_quantile_975(dof)
            );
        }
        for (dof, t) in [(11, 2.200985), (30, 2.042272), (1000, 1.962339)] {
            assert!(
                (t_quantile_975(dof) - t).abs() < 1e-5,
                "{dof}: {}",
                t_quantile_975(dof)
            );
        }
    }

    #[test]
    fn fit_percent_is_100_for_a_perfect_model_and_0_for_the_mean() {
        let y = [1.0, 2.0, 4.0, 3.0];
        assert_eq!(fit_percent(&y, &y, None), 100.0);
        assert!(fit_percent(&y, &[2.5; 4], None).abs() < 1e-12);
        // Zero weights leave samples out.
        let w = [1.0, 1.0, 1.0, 0.0];
        assert_eq!(fit_percent(&y, &[1.0, 2.0, 4.0, 100.0], Some(&w)), 100.0);
    }

    #[test]
    fn straight_line_errors_match_the_textbook_formula() {
        // y = a + b t + noise: se(b) = s/sqrt(Σ(t − t̄)²).
        let t: Vec<f64> = (0..10).map(|k| k as f64).collect();
        let jac = Mat::from_fn(10, 2, |i, j| if j == 0 { 1.0 } else { t[i] });
        let sse = 8.0;
        let se = standard_errors(&jac, sse);
        let s = (sse / 8.0_f64).sqrt();
        let sxx: f64 = t.iter().map(|t| (t - 4.5).powi(2)).sum();
        assert!((se[1] - s / sxx.sqrt()).abs() < 1e-12);
        let cov = covariance(&jac, sse).expect("full rank");
        assert!((cov[(1, 1)].sqrt() - se[1]).abs() < 1e-12);
    }

    #[test]
    fn an_undetermined_parameter_gets_an_infinite_error() {
        let jac = Mat::from_fn(10, 2, |i, _| i as f64);
        assert!(standard_errors(&jac, 1.0).iter().all(|s| s.is_infinite()));
    }
}

/// The heteroscedasticity- and autocorrelation-consistent (sandwich) covariance of a
/// least-squares estimate, (JᵀJ)⁻¹·S·(JᵀJ)⁻¹ with S = Σ_l w_l Σ_k (g_k g_{k−l}ᵀ + g_{k−l} g_kᵀ)
/// over the scores g_k = J_k·r_k within each block, Bartlett weights w_l = 1 − l/(L + 1) and
/// L = ⌊4 (N/100)^(2/9)⌋ (Newey & West 1987, 1994), scaled by N/(N − p). It guards the
/// prediction-error intervals against what the noise model leaves in the residuals (the noise
/// inside a closed loop, the nonstationary transient of a step). None where JᵀJ is singular.
pub fn sandwich_covariance(
    jacobian: &Mat<f64>,
    residuals: &[f64],
    blocks: &[usize],
) -> Option<Mat<f64>> {
    let (n, p) = (jacobian.nrows(), jacobian.ncols());
    if n <= p || residuals.len() != n {
        return None;
    }
    let inv = jtj_inverse(jacobian)?;
    let lags = (4.0 * (n as f64 / 100.0).powf(2.0 / 9.0)).floor() as usize;
    let g = Mat::from_fn(n, p, |k, j| jacobian[(k, j)] * residuals[k]);
    let mut meat = Mat::<f64>::zeros(p, p);
    let mut start = 0;
    for &len in blocks {
        for l in 0..=lags.min(len.saturating_sub(1)) {
            let w = if l == 0 {
                1.0
            } else {
                1.0 - l as f64 / (lags + 1) as f64
            };
            for k in start + l..start + len {
                for a in 0..p {
                    for b in 0..p {
                        let v = g[(k, a)] * g[(k - l, b)];
                        meat[(a, b)] += if l == 0 {
                            w * v
                        } else {
                            w * (v + g[(k - l, a)] * g[(k, b)])
                        };
                    }
                }
            }
        }
        start += len;
    }
    let scale = n as f64 / (n - p) as f64;
    Some(&inv * &meat * &inv * faer::Scale(scale))
}

/// Standard errors from a covariance (infinite where it is missing).
pub fn std_errors_of(cov: Option<&Mat<f64>>, p: usize) -> Vec<f64> {
    match cov {
        Some(c) => (0..p).map(|i| c[(i, i)].max(0.0).sqrt()).collect(),
        None => vec![f64::INFINITY; p],
    }
}

/// The correlations of the parameters, from the covariance s²(JᵀJ)⁻¹ at the optimum; empty
/// when JᵀJ is singular (a direction the data do not determine).
pub fn correlation(jacobian: &Mat<f64>, sse: f64) -> Vec<Vec<f64>> {
    match covariance(jacobian, sse) {
        Some(cov) => correlation_of(&cov),
        None => Vec::new(),
    }
}

/// The covariance of θ extended by derived quantities gₖ(θ) with gradients `grads` (the delta
/// method): [Σ, ΣGᵀ; GΣ, GΣGᵀ].
pub fn with_derived(cov: &Mat<f64>, grads: &[Vec<f64>]) -> Mat<f64> {
    let p = cov.nrows();
    let n = p + grads.len();
    // Row i of the extension map: eᵢ for θ, the gradient for a derived quantity.
    let row = |i: usize, k: usize| -> f64 {
        if i < p {
            f64::from(u8::from(i == k))
        } else {
            grads[i - p][k]
        }
    };
    Mat::from_fn(n, n, |i, j| {
        (0..p)
            .flat_map(|k| (0..p).map(move |l| (k, l)))
            .map(|(k, l)| row(i, k) * cov[(k, l)] * row(j, l))
            .sum()
    })
}

/// The correlations of a covariance; empty when a variance is not finite and positive.
pub fn correlation_of(cov: &Mat<f64>) -> Vec<Vec<f64>> {
    let n = cov.nrows();
    let sd: Vec<f64> = (0..n).map(|i| cov[(i, i)].max(0.0).sqrt()).collect();
    if sd.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return Vec::new();
    }
    (0..n)
        .map(|r| {
            (0..n)
                .map(|c| (cov[(r, c)] / (sd[r] * sd[c])).clamp(-1.0, 1.0))
                .collect()
        })
        .collect()
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; relative error below 1e-15 over x ≥ 0.5, and
/// the reflection formula below it).
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let sum = G[1..]
        .iter()
        .enumerate()
        .fold(G[0], |s, (i, g)| s + g / (x + i as f64 + 1.0));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// The upper regularised incomplete gamma function Q(a, x) = Γ(a, x)/Γ(a): its series below
/// x = a + 1, its continued fraction (modified Lentz) above (Numerical Recipes, 3rd ed., §6.2).
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if !(a > 0.0) || x.is_nan() {
        return f64::NAN;
    }
    if x <= 0.0 {
        return 1.0;
    }
    let front = (-x + a * x.ln() - ln_gamma(a)).exp();
    if x < a + 1.0 {
        let (mut term, mut sum, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        return (1.0 - sum * front).clamp(0.0, 1.0);
    }
    let tiny = 1e-300;
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / tiny;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..10_000 {
        let an = -(i as f64) * (i as f64 - a);
        b += 2.0;
        d = an * d + b;
        if d.abs() < tiny {
            d = tiny;
        }
        c = b + an / c;
        if c.abs() < tiny {
            c = tiny;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-16 {
            break;
        }
    }
    (front * h).clamp(0.0, 1.0)
}

/// P(χ²_k > x): the p-value of a chi-square statistic with k degrees of freedom.
pub fn chi2_sf(x: f64, k: usize) -> f64 {
    if k == 0 {
        return f64::NAN;
    }
    gamma_q(0.5 * k as f64, 0.5 * x)
}

/// Wald's statistic dᵀΣ⁻¹d of a difference `d` with covariance `cov`, and its p-value on
/// `d.len()` degrees of freedom; none where Σ is not positive definite.
pub fn wald(d: &[f64], cov: &Mat<f64>) -> Option<(f64, f64)> {
    use faer::linalg::solvers::Solve;
    let k = d.len();
    let llt = cov.llt(Side::Lower).ok()?;
    let x = llt.solve(Mat::from_fn(k, 1, |r, _| d[r]));
    let w: f64 = (0..k).map(|r| d[r] * x[(r, 0)]).sum();
    w.is_finite().then(|| (w, chi2_sf(w, k)))
}

#[cfg(test)]
mod distribution_tests {
    use super::*;

    #[test]
    fn wald_of_a_diagonal_covariance_is_the_sum_of_squared_z() {
        // d = (1, 2), Σ = diag(1, 4): W = 1 + 1 = 2, and P(χ²₂ > 2) = e^(−1).
        let cov = Mat::from_fn(2, 2, |r, c| if r == c { [1.0, 4.0][r] } else { 0.0 });
        let (w, p) = wald(&[1.0, 2.0], &cov).expect("positive definite");
        assert!((w - 2.0).abs() < 1e-12, "{w}");
        assert!((p - (-1.0f64).exp()).abs() < 1e-9, "{p}");
        let singular = Mat::from_fn(2, 2, |_, _| 1.0);
        assert!(wald(&[1.0, 2.0], &singular).is_none());
    }

    #[test]
    fn ln_gamma_matches_factorials_and_half_integers() {
        // Γ(n) = (n − 1)!, Γ(1/2) = √π: exact values, so 1e-13 is the arithmetic's own error.
        let mut f = 1.0f64;
        for n in 1..20 {
            assert!((ln_gamma(n as f64) - f.ln()).abs() < 1e-13, "n = {n}");
            f *= n as f64;
        }
        let half = 0.5 * std::f64::consts::PI.ln();
        assert!((ln_gamma(0.5) - half).abs() < 1e-14);
        assert!((ln_gamma(0.25) - 3.625_609_908_221_908_f64.ln()).abs() < 1e-13);
    }

    #[test]
    fn chi_square_tails_match_closed_forms_and_tables() {
        // k = 2: P(χ² > x) = e^(−x/2) exactly.
        for x in [0.1, 1.0, 5.0, 20.0, 60.0] {
            assert!(
                (chi2_sf(x, 2) - (-x / 2.0f64).exp()).abs() < 1e-14,
                "x = {x}"
            );
        }
        // k = 1: P = erfc(√(x/2)); at the tabulated 95 % and 99 % points.
        assert!((chi2_sf(3.841_458_820_694_124, 1) - 0.05).abs() < 1e-12);
        assert!((chi2_sf(6.634_896_601_021_214, 1) - 0.01).abs() < 1e-12);
        // k = 25 at its tabulated 95 % and 99 % quantiles (scipy.stats.chi2.ppf).
        assert!((chi2_sf(37.652_484_133_482_77, 25) - 0.05).abs() < 1e-12);
        assert!((chi2_sf(44.314_104_896_219_15, 25) - 0.01).abs() < 1e-12);
        // Both branches of Q(a, x) meet at x = a + 1.
        let a = 12.5;
        let below = gamma_q(a, a + 1.0 - 1e-9);
        let above = gamma_q(a, a + 1.0 + 1e-9);
        assert!((below - above).abs() < 1e-9);
    }
}
