//! The noise model of the time-domain fits: output error with an autoregressive noise model,
//! a prediction-error fit (Ljung, *System Identification*, 2nd ed., 1999, §7.2 and §9.2).
//!
//! On the drone the noise is inside the loop: the controller acts on the measured height and
//! speed, so what the simulated model cannot explain, e = y − ŷ(θ), is coloured (the altimeter
//! noise shaped by the loop's sensitivity, plus what the loop does with the noise of the speed
//! measurement). Plain output error stays unbiased on such data, but it is not efficient, and
//! s²(JᵀJ)⁻¹ (what `nlparci` reports) then claims about twice the certainty the estimates have.
//!
//! The model here is y = G(θ)·u + e, A(q)·e = w with w white and A(q) = 1 + a₁q⁻¹ + … + a_p q⁻ᵖ:
//! a Box–Jenkins structure with an all-pole noise model, fitted in turn:
//! 1. output error gives θ₀ and its residuals e;
//! 2. A is fitted to e by least squares in each block of consecutive samples (an experiment's
//!    heights, its speeds), its order 0..=10 chosen by BIC, so white residuals give p = 0 and
//!    the fit stays plain output error;
//! 3. θ is refitted on the whitened residuals A(q)·(y − ŷ(θ)) (the one-step prediction errors),
//!    and steps 2–3 are repeated once.
//!
//! The intervals then come from the whitened problem, s_w²(J_wᵀJ_w)⁻¹ with J_w the Jacobian of
//! the prediction errors: the asymptotic covariance of the prediction-error estimate, which with
//! the right noise model is the Cramér–Rao bound. Samples the log repeats (held) are left out
//! and the rest are treated as consecutive, an approximation (15–28 % are held on the kit).

use super::lm::{self, LmReport, LmSettings, Residuals};
use faer::linalg::solvers::Solve;
use faer::Mat;
use serde::{Deserialize, Serialize};

/// The largest AR order tried.
pub const MAX_ORDER: usize = 10;

/// An all-pole noise model per block of residuals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct NoiseModel {
    /// Lengths of the blocks, in the order of the residual vector.
    pub blocks: Vec<usize>,
    /// a₁..a_p of each block (empty: white).
    pub ar: Vec<Vec<f64>>,
}

impl NoiseModel {
    /// White noise over the blocks.
    pub fn white(blocks: Vec<usize>) -> Self {
        let ar = vec![Vec::new(); blocks.len()];
        Self { blocks, ar }
    }

    pub fn is_white(&self) -> bool {
        self.ar.iter().all(Vec::is_empty)
    }

    /// a₁..a_p of each block as a result keeps them: empty when every block is white.
    pub fn kept(&self) -> Vec<Vec<f64>> {
        if self.is_white() {
            Vec::new()
        } else {
            self.ar.clone()
        }
    }

    /// Number of noise parameters.
    pub fn parameters(&self) -> usize {
        self.ar.iter().map(Vec::len).sum()
    }

    /// A(q)·e in place, block by block (zero before each block's first sample).
    pub fn whiten(&self, e: &mut [f64]) {
        self.filter(e, false);
    }

    /// The transpose of [`Self::whiten`] in place: ⟨x, A·e⟩ = ⟨Aᵀ·x, e⟩, each block's
    /// x[k] + Σᵢ aᵢ·x[k + i] (zero past the block's last sample). A linear function of the
    /// whitened residuals, c·(A·e), is then (Aᵀ·c)·e.
    pub fn whiten_transpose(&self, x: &mut [f64]) {
        self.filter(x, true);
    }

    /// [`Self::whiten`], or with `transpose` its transpose: each block's x[k] plus
    /// Σᵢ aᵢ·x[k − i] (the past, zero before the block), or Σᵢ aᵢ·x[k + i] (what follows,
    /// zero after it).
    fn filter(&self, x: &mut [f64], transpose: bool) {
        let mut start = 0;
        let mut sum = Vec::new();
        for (len, a) in self.blocks.iter().zip(&self.ar) {
            let block = &mut x[start..start + len];
            start += len;
            if a.is_empty() {
                continue;
            }
            // Lag by lag over the whole block (a loop the compiler vectorises), the terms added
            // in the order of i; the first (or last) p samples see only what the block has.
            sum.clear();
            sum.resize(block.len(), 0.0);
            let n = block.len();
            for (i, &ai) in a.iter().enumerate() {
                let lag = i + 1;
                if lag >= n {
                    break;
                }
                let (to, from) = if transpose {
                    (&mut sum[..n - lag], &block[lag..])
                } else {
                    (&mut sum[lag..], &block[..n - lag])
                };
                for (s, x) in to.iter_mut().zip(from) {
                    *s += ai * x;
                }
            }
            for (x, s) in block.iter_mut().zip(&sum) {
                *x += s;
            }
        }
    }

    /// Fits A to residuals block by block, the order chosen by BIC.
    pub fn fit(residuals: &[f64], blocks: &[usize]) -> Self {
        let mut start = 0;
        let mut ar = Vec::new();
        for &len in blocks {
            ar.push(fit_ar(&residuals[start..start + len]));
            start += len;
        }
        Self {
            blocks: blocks.to_vec(),
            ar,
        }
    }

    /// A one-line description for the result.
    pub fn describe(&self) -> String {
        if self.is_white() {
            return "white (no noise model needed: the residuals show no correlation the AR orders up to 10 explain)".into();
        }
        let orders: Vec<String> = self.ar.iter().map(|a| a.len().to_string()).collect();
        format!(
            "autoregressive, orders {} (by BIC), fitted to the output-error residuals: the intervals are those of the prediction errors",
            orders.join(", ")
        )
    }
}

/// The least-squares AR fit of one residual sequence, order 0..=MAX_ORDER by BIC.
///
/// Every order regresses e_k on e_{k−1} … e_{k−p} over the same samples k ≥ max, so all the
/// normal equations are corners of one Gram matrix G[i][j] = Σ_k e_{k−i}·e_{k−j}
/// (i, j = 0 … max): built once, with each diagonal from its first entry by adding and
/// removing one product at a time (O(n·max) in all), and each order then costs a p×p solve,
/// with SSE = G[0][0] − aᵀ·G[1..=p][0].
fn fit_ar(e: &[f64]) -> Vec<f64> {
    let n = e.len();
    let max = MAX_ORDER.min(n / 10);
    // Every order is compared over the same samples (from MAX_ORDER on).
    let k0 = max;
    let m = n.saturating_sub(k0);
    if m < 20 {
        return Vec::new();
    }
    let w = max + 1;
    let mut g = vec![0.0; w * w];
    for j in 0..w {
        // G[0][j] directly, then down its diagonal: G[i+1][j+1] − G[i][j] trades the product
        // at k = n − 1 for the one at k = k0 − 1.
        let mut v: f64 = (k0..n).map(|k| e[k] * e[k - j]).sum();
        for i in 0..w - j {
            g[i * w + i + j] = v;
            g[(i + j) * w + i] = v;
            if i + j + 1 < w {
                v += e[k0 - 1 - i] * e[k0 - 1 - i - j] - e[n - 1 - i] * e[n - 1 - i - j];
            }
        }
    }
    let sse0 = g[0];
    let bic = |sse: f64, p: usize| {
        m as f64 * (sse / m as f64).max(1e-300).ln() + p as f64 * (m as f64).ln()
    };
    let mut best = (bic(sse0, 0), Vec::new());
    for p in 1..=max {
        // e_k = −Σ a_i e_{k−i} + w_k: XᵀX = G[1..=p][1..=p], Xᵀy = −G[1..=p][0].
        let xtx = Mat::from_fn(p, p, |r, c| g[(r + 1) * w + c + 1]);
        let xty = Mat::from_fn(p, 1, |r, _| -g[(r + 1) * w]);
        let Ok(llt) = xtx.llt(faer::Side::Lower) else {
            break;
        };
        let a = llt.solve(&xty);
        let explained: f64 = (0..p).map(|r| a[(r, 0)] * xty[(r, 0)]).sum();
        let c = bic((sse0 - explained).max(0.0), p);
        if c < best.0 {
            best = (c, (0..p).map(|i| a[(i, 0)]).collect());
        }
    }
    best.1
}

/// A problem's residuals seen through a noise model: the prediction errors.
pub struct Whitened<'a, P: Residuals> {
    pub inner: &'a P,
    pub noise: &'a NoiseModel,
}

impl<P: Residuals> Residuals for Whitened<'_, P> {
    fn len(&self) -> usize {
        self.inner.len()
    }
    fn blocks(&self) -> Vec<usize> {
        self.inner.blocks()
    }
    fn eval(&self, theta: &[f64], out: &mut [f64]) -> bool {
        if !self.inner.eval(theta, out) {
            return false;
        }
        self.noise.whiten(out);
        true
    }
    /// A(q) is linear and does not depend on θ: the prediction errors' Jacobian is the output
    /// errors' with each column whitened.
    fn eval_jacobian(&self, theta: &[f64], out: &mut [f64], jac: &mut Mat<f64>) -> Option<bool> {
        let ok = self.inner.eval_jacobian(theta, out, jac)?;
        if ok {
            self.noise.whiten(out);
            for c in 0..jac.ncols() {
                self.noise.whiten(jac.col_as_slice_mut(c));
            }
        }
        Some(ok)
    }
}

/// The outcome of a prediction-error fit.
#[derive(Debug, Clone)]
pub struct PemReport {
    /// The final fit on the prediction errors (its Jacobian and SSE give the intervals).
    pub lm: LmReport,
    /// The output-error residuals at the final θ and their sum of squares.
    pub raw_residuals: Vec<f64>,
    pub raw_sse: f64,
    pub noise: NoiseModel,
}

/// Output error, then the noise model and the prediction-error refit (module docs). With
/// `white`, the output-error fit alone (its noise model white).
pub fn minimize(
    problem: &impl Residuals,
    theta0: &[f64],
    lower: &[f64],
    upper: &[f64],
    settings: &LmSettings,
    white: bool,
) -> PemReport {
    let oe = lm::minimize(problem, theta0, lower, upper, settings);
    refine(problem, oe, lower, upper, settings, white)
}

/// The noise model and the prediction-error refit from an output-error fit.
pub fn refine(
    problem: &impl Residuals,
    oe: LmReport,
    lower: &[f64],
    upper: &[f64],
    settings: &LmSettings,
    white: bool,
) -> PemReport {
    let blocks = problem.blocks();
    let failed = matches!(oe.status, super::FitStatus::Failed { .. });
    let mut noise = NoiseModel::white(blocks.clone());
    // The output errors at the kept θ: the output-error fit's own residuals until a refit
    // (whose residuals are whitened) replaces it.
    let mut raw = (!failed).then(|| oe.residuals.clone());
    let mut lm = oe;
    if !white && !failed {
        for _ in 0..2 {
            if raw.is_none() {
                let mut r = vec![0.0; problem.len()];
                if !problem.eval(&lm.theta, &mut r) {
                    break;
                }
                raw = Some(r);
            }
            let next = NoiseModel::fit(raw.as_deref().unwrap_or_default(), &blocks);
            if next.is_white() && noise.is_white() {
                break;
            }
            let w = Whitened {
                inner: problem,
                noise: &next,
            };
            let refit = lm::minimize(&w, &lm.theta, lower, upper, settings);
            if matches!(refit.status, super::FitStatus::Failed { .. }) {
                // The noise model stays the one the kept fit (and its Jacobian) was whitened by.
                break;
            }
            noise = next;
            lm = refit;
            raw = None;
        }
    }
    let raw = raw.unwrap_or_else(|| {
        let mut r = vec![0.0; problem.len()];
        if !problem.eval(&lm.theta, &mut r) {
            r.iter_mut().for_each(|v| *v = f64::INFINITY);
        }
        r
    });
    let raw_sse = raw.iter().map(|v| v * v).sum();
    PemReport {
        lm,
        raw_residuals: raw,
        raw_sse,
        noise,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::Rng;

    #[test]
    fn an_ar2_process_is_recovered_and_white_noise_gets_no_model() {
        let mut rng = Rng::new(11);
        let (a1, a2) = (-1.2, 0.5);
        let mut e = vec![0.0; 4000];
        for k in 2..e.len() {
            e[k] = -a1 * e[k - 1] - a2 * e[k - 2] + rng.normal();
        }
        let m = NoiseModel::fit(&e, &[e.len()]);
        assert_eq!(m.ar[0].len(), 2, "{:?}", m.ar);
        // 4000 samples: the LS estimates' standard errors are about 1/sqrt(4000) ≈ 0.016.
        assert!((m.ar[0][0] - a1).abs() < 0.06 && (m.ar[0][1] - a2).abs() < 0.06);
        // Whitening gives back the driving noise (to the estimation error of A).
        let mut w = e.clone();
        m.whiten(&mut w);
        let var: f64 = w[2..].iter().map(|v| v * v).sum::<f64>() / (w.len() - 2) as f64;
        assert!((var - 1.0).abs() < 0.08, "{var}");
        let white: Vec<f64> = (0..2000).map(|_| rng.normal()).collect();
        assert!(NoiseModel::fit(&white, &[2000]).is_white());
    }

    #[test]
    fn the_whitening_s_transpose_keeps_every_inner_product() {
        // ⟨x, A·e⟩ = ⟨Aᵀ·x, e⟩ for random x and e over blocks of several orders, a white one,
        // and one shorter than its order: the identity holds to rounding (1e-12 relative).
        let mut rng = Rng::new(23);
        let model = NoiseModel {
            blocks: vec![40, 3, 25, 17],
            ar: vec![
                vec![-1.1, 0.4, 0.05],
                vec![0.3, -0.2, 0.1, 0.2],
                vec![],
                vec![0.7],
            ],
        };
        let n: usize = model.blocks.iter().sum();
        for _ in 0..20 {
            let x: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
            let e: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
            let (mut ae, mut atx) = (e.clone(), x.clone());
            model.whiten(&mut ae);
            model.whiten_transpose(&mut atx);
            let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| a * b).sum::<f64>();
            let (left, right) = (dot(&x, &ae), dot(&atx, &e));
            let scale = x.iter().map(|v| v.abs()).sum::<f64>() * 3.0;
            assert!(
                (left - right).abs() < 1e-12 * scale,
                "{left} against {right}"
            );
        }
    }

    #[test]
    fn the_gram_matrix_fit_is_the_explicit_least_squares_fit() {
        // An AR(3) sequence: the order and coefficients from the Gram matrix against the
        // regression written out, to rounding (1e-9 on coefficients of order 1).
        let mut rng = Rng::new(5);
        let mut e = vec![0.0; 3000];
        for k in 3..e.len() {
            e[k] = 0.9 * e[k - 1] - 0.4 * e[k - 2] + 0.2 * e[k - 3] + rng.normal();
        }
        let a = fit_ar(&e);
        assert_eq!(a.len(), 3, "{a:?}");
        let (k0, m) = (MAX_ORDER, e.len() - MAX_ORDER);
        let x = Mat::from_fn(m, 3, |r, c| -e[k0 + r - c - 1]);
        let y = Mat::from_fn(m, 1, |r, _| e[k0 + r]);
        let explicit = (x.transpose() * &x)
            .llt(faer::Side::Lower)
            .expect("positive definite")
            .solve(x.transpose() * &y);
        for i in 0..3 {
            assert!(
                (a[i] - explicit[(i, 0)]).abs() < 1e-9,
                "{a:?} vs {explicit:?}"
            );
        }
    }

    #[test]
    fn whitening_is_the_filter_written_out_even_where_the_order_passes_the_block() {
        let m = NoiseModel {
            blocks: vec![9, 3, 1, 5],
            ar: vec![
                vec![-0.9, 0.3, 0.11, -0.05],
                vec![0.5, -0.25, 0.2, 0.1],
                vec![0.7],
                vec![],
            ],
        };
        let e: Vec<f64> = (0..18)
            .map(|k| (1.3 * k as f64).sin() + 0.1 * k as f64)
            .collect();
        let mut got = e.clone();
        m.whiten(&mut got);
        // e'[k] = e[k] + Σᵢ aᵢ·e[k − i] over the lags inside the block, summed in the order of i.
        let mut want = Vec::new();
        let mut start = 0;
        for (len, a) in m.blocks.iter().zip(&m.ar) {
            let block = &e[start..start + len];
            for k in 0..*len {
                let mut past = 0.0;
                for (i, ai) in a.iter().enumerate().take(k) {
                    past += ai * block[k - 1 - i];
                }
                want.push(block[k] + past);
            }
            start += len;
        }
        assert_eq!(got, want);
    }

    #[test]
    fn whitening_stays_inside_each_block() {
        let m = NoiseModel {
            blocks: vec![3, 2],
            ar: vec![vec![0.5], vec![-1.0]],
        };
        let mut e = vec![1.0, 2.0, 3.0, 10.0, 20.0];
        m.whiten(&mut e);
        assert_eq!(e, vec![1.0, 2.5, 4.0, 10.0, 10.0]);
    }
}
