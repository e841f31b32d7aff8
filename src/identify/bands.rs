//! Uncertainty bands on a model's responses: what the parameters' confidence region, with its
//! correlations, means for the step response, a response to any input, and the Bode plot.
//!
//! A simultaneous band (Scheffé's construction), drawn by sampling rather than linearising:
//! with Σ the covariance of the parameters the model depends on (the reported standard errors
//! with the correlations of (JᵀJ)⁻¹ at the optimum, so the band agrees with the intervals
//! beside it; rest levels and initial states left out), the level-% confidence region is the
//! ellipsoid (θ − θ̂)ᵀΣ⁻¹(θ − θ̂) ≤ χ²ₚ(level). [`DRAWS`] parameter values spread over its surface
//! (θ̂ + r·L·u, u uniform on the unit sphere, r² the χ² quantile, L·Lᵀ = Σ) and the estimate
//! itself each give a model (a height loop from m, kd, T at its kp; a transfer function from
//! its coefficients and delay; eq 48 from k, a, ωn, ζ, T), and the band is the envelope of
//! their responses, sample by sample. Whenever the true parameters lie in the region, the whole
//! true response then lies in the band (up to the sampling of the surface), not only each
//! sample on its own: a pointwise band of the same level held the true step of a simulated
//! flight over 90 % of its samples in only 21 of 30 flights, since one parameter error moves
//! the whole curve. The delay is a parameter like the rest, so its uncertainty widens the band
//! where the response moves. A value whose model is unstable or cannot be built is left out
//! and counted. The draws are seeded: the same model gives the same band.

use super::fit::Fit;
use super::height::{loop_sim, HeightStructure};
use super::DelayPlacement;
use crate::model::pitch::PitchModel;
use crate::model::TransferFunction;
use crate::simulate::forced_response;
use crate::synth::Rng;
use faer::Mat;
use serde::Serialize;

/// Draws per band.
pub const DRAWS: usize = 400;
const SEED: u64 = 0x5eed_ba4d;

/// Why a band cannot be drawn.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BandError {
    #[error("this model has no parameter covariance to draw a band from ({0})")]
    NoCovariance(&'static str),
    #[error("level must be between 50 and 99.9 %, got {0}")]
    Level(f64),
}

/// Lower and upper bounds of one response, sample by sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Band {
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    /// Parameter values whose model could not be built or simulated (unstable, invalid).
    pub failed_draws: usize,
    pub draws: usize,
    pub method: &'static str,
}

const METHOD: &str = "simultaneous: the envelope of the responses of 400 parameter values on the surface of the confidence ellipsoid of the dynamic parameters, and of the estimate";

/// The physical parameters a fit's model is rebuilt from, with their covariance.
struct Sampler<'a> {
    fit: &'a Fit,
    names: Vec<String>,
    mean: Vec<f64>,
    /// Lower-triangular factor of the covariance (eigen-clipped when not positive definite).
    factor: Mat<f64>,
}

impl<'a> Sampler<'a> {
    fn new(fit: &'a Fit) -> Result<Self, BandError> {
        let params = fit.params();
        let corr = fit.correlation();
        if params.is_empty() {
            return Err(BandError::NoCovariance("no fitted parameters"));
        }
        if corr.len() != params.len() {
            return Err(BandError::NoCovariance(
                "its fit kept no parameter correlations (a model stored before they were kept)",
            ));
        }
        // A rational height model's m and kd are functions of its coefficients, not
        // parameters of their own: the region is drawn in the coefficients'.
        let derived = |name: &str| {
            matches!(fit, Fit::Height(f) if f.delay_placement != DelayPlacement::InLoop)
                && matches!(name, "mass_kg" | "kd")
        };
        let idx: Vec<usize> = (0..params.len())
            .filter(|&i| !params[i].is_nuisance() && !derived(&params[i].name))
            .collect();
        let n = idx.len();
        let se: Vec<f64> = idx.iter().map(|&i| params[i].std_error).collect();
        if se.iter().any(|s| !s.is_finite()) {
            return Err(BandError::NoCovariance(
                "a parameter's interval is not finite",
            ));
        }
        let cov = Mat::from_fn(n, n, |r, c| se[r] * se[c] * corr[idx[r]][idx[c]]);
        Ok(Self {
            fit,
            names: idx.iter().map(|&i| params[i].name.clone()).collect(),
            mean: idx.iter().map(|&i| params[i].value).collect(),
            factor: psd_factor(&cov),
        })
    }

    /// A point of the region's surface: θ̂ + radius·L·u, u uniform on the unit sphere.
    fn draw(&self, rng: &mut Rng, radius: f64) -> Vec<f64> {
        let n = self.mean.len();
        let z: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let norm = z.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
        (0..n)
            .map(|r| {
                let lz: f64 = (0..n).map(|c| self.factor[(r, c)] * z[c]).sum();
                self.mean[r] + radius * lz / norm
            })
            .collect()
    }

    /// The value of parameter `name` in `theta`; a loop fitted per flight names the first
    /// flight's `name[0]`, which is the model's.
    fn value(&self, theta: &[f64], name: &str) -> Option<f64> {
        let first = format!("{name}[0]");
        self.names
            .iter()
            .position(|n| n == name || *n == first)
            .map(|i| theta[i])
    }

    /// The model at parameter values `theta` (in `names` order).
    fn model(&self, theta: &[f64]) -> Option<TransferFunction> {
        let get = |name: &str, default: f64| self.value(theta, name).unwrap_or(default);
        match self.fit {
            Fit::Height(f) if f.delay_placement == DelayPlacement::InLoop => {
                let (m, kd, t, lag) = (
                    get("mass_kg", f.mass_kg),
                    get("kd", f.kd),
                    get("delay_s", f.delay_s),
                    get("lag_s", f.lag_s),
                );
                if !(m > 0.0 && kd >= 0.0 && t >= 0.0 && lag >= 0.0) {
                    return None;
                }
                let kp = f.kp.first().copied()?;
                let physics = loop_sim::LoopPhysics {
                    mass: m,
                    kd,
                    delay: t + 0.5 * f.sample_time_s,
                    lag,
                };
                physics.closed_loop(kp).ok()
            }
            Fit::Height(f) => {
                // free: b0/(s² + a1 s + a0); theory: a0/(s² + a1 s + a0), a0 = kp/m.
                let b0 = get("kp_over_m", f.kp_over_m);
                let a1 = get("kd_over_m", f.kd_over_m);
                let a0 = match f.structure {
                    HeightStructure::Free => get("a0", f.den.get(2).copied()?),
                    _ => b0,
                };
                let t = get("delay_s", f.delay_s);
                (t >= 0.0).then_some(())?;
                TransferFunction::with_delay(vec![b0], vec![1.0, a1, a0], t).ok()
            }
            Fit::Tf(f) | Fit::PitchTime(f) => {
                let num: Vec<f64> = (0..f.num.len())
                    .map(|j| get(&format!("b{j}"), f.num[j]))
                    .collect();
                let mut den = vec![1.0];
                den.extend((1..f.den.len()).map(|i| get(&format!("a{i}"), f.den[i])));
                let t = get("delay_s", f.delay_s);
                (t >= 0.0).then_some(())?;
                TransferFunction::with_delay(num, den, t).ok()
            }
            Fit::PitchSine(f) | Fit::PitchTable(f) => {
                let p = PitchModel {
                    k: get("k", f.k),
                    a: get("a", f.a),
                    wn: get("wn", f.wn),
                    zeta: get("zeta", f.zeta),
                    delay: get("delay_s", f.delay_s).max(0.0),
                };
                (p.wn > 0.0).then_some(())?;
                p.transfer_function().ok()
            }
            _ => None,
        }
    }

    /// The rational part the pole-zero map draws: a height loop without its delay (the
    /// 2-pole loop of m and kd at its kp, 3 poles with the speed loop's lag), any other model without its delay.
    fn rational(&self, theta: &[f64]) -> Option<TransferFunction> {
        match self.fit {
            Fit::Height(f) if f.delay_placement == DelayPlacement::InLoop => {
                let (m, kd, lag) = (
                    self.value(theta, "mass_kg").unwrap_or(f.mass_kg),
                    self.value(theta, "kd").unwrap_or(f.kd),
                    self.value(theta, "lag_s").unwrap_or(f.lag_s),
                );
                let kp = f.kp.first().copied()?;
                (m > 0.0).then_some(())?;
                // m s² (τ s + 1) H = kp (Href − H) − kd s H, without the delay.
                let den = if lag > 0.0 {
                    vec![1.0, 1.0 / lag, kd / (m * lag), kp / (m * lag)]
                } else {
                    vec![1.0, kd / m, kp / m]
                };
                TransferFunction::new(vec![den[den.len() - 1]], den).ok()
            }
            _ => self.model(theta).map(|g| g.rational()),
        }
    }

    /// A draw from N(θ̂, Σ).
    fn gaussian(&self, rng: &mut Rng) -> Vec<f64> {
        let n = self.mean.len();
        let z: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        (0..n)
            .map(|r| self.mean[r] + (0..n).map(|c| self.factor[(r, c)] * z[c]).sum::<f64>())
            .collect()
    }

    /// `response` of the estimate's model and of each surface point's stable model, with the
    /// number of points that failed.
    fn responses(
        &self,
        level: f64,
        response: impl Fn(&TransferFunction) -> Option<Vec<f64>>,
    ) -> (Vec<Vec<f64>>, usize) {
        let radius = chi2_quantile(level / 100.0, self.mean.len()).sqrt();
        let mut rng = Rng::new(SEED);
        let mut out = Vec::with_capacity(DRAWS + 1);
        let mut failed = 0;
        for i in 0..=DRAWS {
            let theta = if i == 0 {
                self.mean.clone()
            } else {
                self.draw(&mut rng, radius)
            };
            let r = self
                .model(&theta)
                .filter(|g| g.poles().iter().all(|p| p.re < 0.0))
                .and_then(|g| response(&g))
                .filter(|r| r.iter().all(|v| v.is_finite()));
            match r {
                Some(r) => out.push(r),
                None => failed += 1,
            }
        }
        (out, failed)
    }
}

/// The p-quantile of χ² with k degrees of freedom, by bisection on its tail.
fn chi2_quantile(p: f64, k: usize) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    while super::stats::chi2_sf(hi, k) > 1.0 - p {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if super::stats::chi2_sf(mid, k) > 1.0 - p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// A symmetric positive semi-definite matrix's square root L (L·Lᵀ = A), its negative
/// eigenvalues (rounding) clipped to 0.
fn psd_factor(a: &Mat<f64>) -> Mat<f64> {
    let n = a.nrows();
    match a.llt(faer::Side::Lower) {
        Ok(l) => l.L().to_owned(),
        Err(_) => {
            let Ok(eig) = a.self_adjoint_eigen(faer::Side::Lower) else {
                return Mat::zeros(n, n);
            };
            let (u, s) = (eig.U(), eig.S());
            Mat::from_fn(n, n, |r, c| u[(r, c)] * s[c].max(0.0).sqrt())
        }
    }
}

fn check_level(level: f64) -> Result<(), BandError> {
    if !(level.is_finite() && (50.0..=99.9).contains(&level)) {
        return Err(BandError::Level(level));
    }
    Ok(())
}

/// The envelope of the responses, sample by sample.
fn envelope(draws: &[Vec<f64>], len: usize) -> (Vec<f64>, Vec<f64>) {
    let lower = (0..len)
        .map(|k| draws.iter().map(|d| d[k]).fold(f64::NAN, f64::min))
        .collect();
    let upper = (0..len)
        .map(|k| draws.iter().map(|d| d[k]).fold(f64::NAN, f64::max))
        .collect();
    (lower, upper)
}

/// The band of the model's response to `input` at `time` (from the zero state).
pub fn response_band(
    fit: &Fit,
    time: &[f64],
    input: &[f64],
    level: f64,
) -> Result<Band, BandError> {
    check_level(level)?;
    let s = Sampler::new(fit)?;
    let (draws, failed) = s.responses(level, |g| {
        forced_response(g, time, input, None).ok().map(|r| r.output)
    });
    let (lower, upper) = envelope(&draws, time.len());
    Ok(Band {
        lower,
        upper,
        failed_draws: failed,
        draws: DRAWS,
        method: METHOD,
    })
}

/// Bands of the magnitude (absolute) and the unwrapped phase (rad) over `omega`.
pub struct BodeBand {
    pub magnitude: Band,
    pub phase: Band,
}

pub fn bode_band(fit: &Fit, omega: &[f64], level: f64) -> Result<BodeBand, BandError> {
    check_level(level)?;
    let s = Sampler::new(fit)?;
    let nominal = fit.model();
    let nominal_phase = nominal.frequency_response(omega).phase;
    // One frequency response per parameter value: its magnitudes, then its phases, each
    // moved by whole turns to lie nearest the model's own at each ω, so that unwrapping
    // differences do not spread the band by 2π.
    let turn = 2.0 * std::f64::consts::PI;
    let (draws, failed) = s.responses(level, |g| {
        let r = g.frequency_response(omega);
        let phase = r
            .phase
            .iter()
            .zip(&nominal_phase)
            .map(|(p, n)| p - turn * ((p - n) / turn).round());
        Some(r.magnitude.iter().copied().chain(phase).collect())
    });
    let n = omega.len();
    let (mut lower, mut upper) = envelope(&draws, 2 * n);
    let (pl, pu) = (lower.split_off(n), upper.split_off(n));
    let (ml, mu) = (lower, upper);
    Ok(BodeBand {
        magnitude: Band {
            lower: ml,
            upper: mu,
            failed_draws: failed,
            draws: DRAWS,
            method: METHOD,
        },
        phase: Band {
            lower: pl,
            upper: pu,
            failed_draws: failed,
            draws: DRAWS,
            method: METHOD,
        },
    })
}

/// The confidence region of one pole of the rational part, as a closed curve in the plane.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoleRegion {
    /// The estimate's pole, [re, im].
    pub pole: [f64; 2],
    /// The region's outline, [re, im] points.
    pub outline: Vec<[f64; 2]>,
}

/// The level-% confidence ellipse of each pole of the rational part: [`DRAWS`] parameter
/// values from N(θ̂, Σ), each draw's pole nearest each estimated one, and the ellipse of
/// their mean and covariance at the χ²₂ quantile (the linearised region of a pole's position).
pub fn pole_regions(fit: &Fit, level: f64) -> Result<Vec<PoleRegion>, BandError> {
    check_level(level)?;
    let s = Sampler::new(fit)?;
    let Some(nominal) = s.rational(&s.mean) else {
        return Ok(Vec::new());
    };
    // Each complex pair once (its upper pole; the lower one is its mirror).
    let poles: Vec<_> = nominal
        .poles()
        .into_iter()
        .filter(|p| p.im >= 0.0)
        .collect();
    let mut rng = Rng::new(SEED);
    let mut hits: Vec<Vec<[f64; 2]>> = vec![Vec::new(); poles.len()];
    for _ in 0..DRAWS {
        let theta = s.gaussian(&mut rng);
        let Some(g) = s.rational(&theta) else {
            continue;
        };
        let drawn = g.poles();
        for (j, p) in poles.iter().enumerate() {
            let nearest = drawn
                .iter()
                .map(|q| {
                    if p.im >= 0.0 && q.im < 0.0 {
                        q.conj()
                    } else {
                        *q
                    }
                })
                .min_by(|a, b| (a - p).norm().total_cmp(&(b - p).norm()));
            if let Some(q) = nearest.filter(|q| q.re.is_finite() && q.im.is_finite()) {
                hits[j].push([q.re, q.im]);
            }
        }
    }
    let r = chi2_quantile(level / 100.0, 2).sqrt();
    let mut out = Vec::new();
    for (p, h) in poles.iter().zip(&hits) {
        if h.len() < 10 {
            continue;
        }
        let n = h.len() as f64;
        let mean = [
            h.iter().map(|q| q[0]).sum::<f64>() / n,
            h.iter().map(|q| q[1]).sum::<f64>() / n,
        ];
        let cov = Mat::from_fn(2, 2, |a, b| {
            h.iter()
                .map(|q| (q[a] - mean[a]) * (q[b] - mean[b]))
                .sum::<f64>()
                / (n - 1.0)
        });
        let l = psd_factor(&cov);
        let outline: Vec<[f64; 2]> = (0..=72)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / 72.0;
                let (c, sn) = (t.cos(), t.sin());
                [
                    mean[0] + r * (l[(0, 0)] * c + l[(0, 1)] * sn),
                    mean[1] + r * (l[(1, 0)] * c + l[(1, 1)] * sn),
                ]
            })
            .collect();
        let pole = [p.re, p.im];
        if p.im > 0.0 {
            out.push(PoleRegion {
                pole: [p.re, -p.im],
                outline: outline.iter().map(|q| [q[0], -q[1]]).collect(),
            });
        }
        out.push(PoleRegion { pole, outline });
    }
    Ok(out)
}
