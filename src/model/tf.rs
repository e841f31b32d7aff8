//! Continuous-time SISO transfer functions with an optional pure time delay.

use super::poly;
use super::ModelError;
use faer::c64;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// `G(s) = e^(−s·delay) · num(s) / den(s)`, coefficients in descending powers of s.
///
/// The denominator is stored monic (leading coefficient 1), as MATLAB's `tfest` reports it, so
/// two equal systems have equal coefficients. The delay is in seconds; in a SISO loop-free
/// system an input and an output delay are the same thing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransferFunction {
    num: Vec<f64>,
    den: Vec<f64>,
    #[serde(default)]
    delay: f64,
}

/// Magnitude and phase over a grid of angular frequencies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrequencyResponse {
    /// rad/s
    pub omega: Vec<f64>,
    /// |G(jω)|, absolute
    pub magnitude: Vec<f64>,
    /// 20·log10 |G(jω)|
    pub magnitude_db: Vec<f64>,
    /// arg G(jω) in radians, unwrapped along ω (the delay's −ωT included continuously)
    pub phase: Vec<f64>,
}

impl TransferFunction {
    /// A delay-free transfer function; the denominator is normalised to be monic.
    pub fn new(num: Vec<f64>, den: Vec<f64>) -> Result<Self, ModelError> {
        Self::with_delay(num, den, 0.0)
    }

    /// A transfer function with an input/output delay of `delay` seconds.
    pub fn with_delay(num: Vec<f64>, den: Vec<f64>, delay: f64) -> Result<Self, ModelError> {
        for (which, p) in [("numerator", &num), ("denominator", &den)] {
            if let Some(&v) = p.iter().find(|v| !v.is_finite()) {
                return Err(ModelError::NonFinite { which, value: v });
            }
        }
        if !(delay.is_finite() && delay >= 0.0) {
            return Err(ModelError::InvalidParameter {
                name: "delay",
                requirement: "finite and >= 0 s",
                value: delay,
            });
        }
        let den = poly::trim(&den);
        let lead = den[0];
        if lead == 0.0 {
            return Err(ModelError::ZeroDenominator);
        }
        let num = poly::trim(&num);
        if num.len() > den.len() {
            return Err(ModelError::Improper {
                num: num.len() - 1,
                den: den.len() - 1,
            });
        }
        Ok(Self {
            num: poly::scale(&num, 1.0 / lead),
            den: poly::scale(&den, 1.0 / lead),
            delay,
        })
    }

    /// A static gain.
    pub fn gain(k: f64) -> Result<Self, ModelError> {
        Self::new(vec![k], vec![1.0])
    }

    pub fn num(&self) -> &[f64] {
        &self.num
    }
    pub fn den(&self) -> &[f64] {
        &self.den
    }
    pub fn delay(&self) -> f64 {
        self.delay
    }
    /// The number of poles.
    pub fn order(&self) -> usize {
        self.den.len() - 1
    }

    /// The same rational part with another delay.
    pub fn delayed(&self, delay: f64) -> Result<Self, ModelError> {
        Self::with_delay(self.num.clone(), self.den.clone(), delay)
    }

    /// The same system without its delay.
    pub fn rational(&self) -> Self {
        Self {
            delay: 0.0,
            ..self.clone()
        }
    }

    pub fn poles(&self) -> Vec<c64> {
        poly::roots(&self.den)
    }

    /// The finite zeros (roots of the numerator); a zero numerator has none.
    pub fn zeros(&self) -> Vec<c64> {
        if self.num.iter().all(|&c| c == 0.0) {
            return Vec::new();
        }
        poly::roots(&self.num)
    }

    /// G(0). Infinite for a system with a pole at the origin (and a non-zero numerator there).
    pub fn dc_gain(&self) -> f64 {
        let n0 = poly::eval_real(&self.num, 0.0);
        let d0 = poly::eval_real(&self.den, 0.0);
        if d0 == 0.0 {
            if n0 == 0.0 {
                f64::NAN
            } else {
                f64::INFINITY * n0.signum()
            }
        } else {
            n0 / d0
        }
    }

    /// G(s) at a complex point, delay included.
    pub fn eval(&self, s: c64) -> c64 {
        let rational = poly::eval(&self.num, s) / poly::eval(&self.den, s);
        rational * (-s * self.delay).exp()
    }

    /// Magnitude (absolute and dB) and unwrapped phase at each ω (rad/s).
    pub fn frequency_response(&self, omega: &[f64]) -> FrequencyResponse {
        let values: Vec<c64> = omega
            .iter()
            .map(|&w| self.rational().eval(c64::new(0.0, w)))
            .collect();
        let magnitude: Vec<f64> = values.iter().map(|z| z.norm()).collect();
        let wrapped: Vec<f64> = values.iter().map(|z| z.arg()).collect();
        let phase = unwrap(&wrapped)
            .into_iter()
            .zip(omega)
            .map(|(p, &w)| p - w * self.delay)
            .collect();
        FrequencyResponse {
            omega: omega.to_vec(),
            magnitude_db: magnitude.iter().map(|m| 20.0 * m.log10()).collect(),
            magnitude,
            phase,
        }
    }

    /// `self` then `other`: G2·G1. Delays add.
    pub fn series(&self, other: &Self) -> Result<Self, ModelError> {
        Self::with_delay(
            poly::mul(&self.num, &other.num),
            poly::mul(&self.den, &other.den),
            self.delay + other.delay,
        )
    }

    /// G1 + G2. Both must have the same delay (a sum of differently delayed paths is not a
    /// rational function times one delay).
    pub fn parallel(&self, other: &Self) -> Result<Self, ModelError> {
        if (self.delay - other.delay).abs() > 0.0 {
            return Err(ModelError::DelayMismatch {
                left: self.delay,
                right: other.delay,
            });
        }
        let num = poly::add(
            &poly::mul(&self.num, &other.den),
            &poly::mul(&other.num, &self.den),
        );
        Self::with_delay(num, poly::mul(&self.den, &other.den), self.delay)
    }

    /// The negative-feedback loop G/(1 + G·H) of `self` (forward) and `h` (return path).
    /// A delay inside the loop has no rational form: approximate it first with [`Self::pade`].
    pub fn feedback(&self, h: &Self) -> Result<Self, ModelError> {
        if self.delay != 0.0 || h.delay != 0.0 {
            return Err(ModelError::DelayInLoop);
        }
        let num = poly::mul(&self.num, &h.den);
        let den = poly::add(&poly::mul(&self.den, &h.den), &poly::mul(&self.num, &h.num));
        Self::new(num, den)
    }

    /// Unity negative feedback, G/(1 + G).
    pub fn feedback_unity(&self) -> Result<Self, ModelError> {
        self.feedback(&Self::gain(1.0)?)
    }

    /// The delay replaced by its order-`n` Padé approximant (as MATLAB's `pade(sys, n)`).
    pub fn pade(&self, n: usize) -> Result<Self, ModelError> {
        let (pn, pd) = super::pade(self.delay, n)?;
        Self::new(poly::mul(&self.num, &pn), poly::mul(&self.den, &pd))
    }

    /// Cancels pole-zero pairs closer than `tol` (relative to their size), as `minreal` does.
    pub fn minreal(&self, tol: f64) -> Result<Self, ModelError> {
        if self.num.iter().all(|&c| c == 0.0) {
            return Self::with_delay(vec![0.0], vec![1.0], self.delay);
        }
        let mut zeros = self.zeros();
        let mut kept_poles = Vec::new();
        for p in self.poles() {
            let scale = 1.0 + p.norm();
            match zeros.iter().position(|z| (z - p).norm() <= tol * scale) {
                Some(i) => {
                    zeros.swap_remove(i);
                }
                None => kept_poles.push(p),
            }
        }
        let gain = self.num.iter().find(|&&c| c != 0.0).copied().unwrap_or(0.0);
        let num = poly::scale(&poly::from_roots(&zeros), gain);
        Self::with_delay(num, poly::from_roots(&kept_poles), self.delay)
    }

    /// Natural frequency and damping ratio of each pole, as MATLAB's `damp`.
    pub fn damping(&self) -> Vec<PoleDamping> {
        self.poles()
            .into_iter()
            .map(|p| {
                let wn = p.norm();
                let zeta = if wn == 0.0 {
                    -1.0_f64.copysign(p.re)
                } else {
                    -p.re / wn
                };
                PoleDamping {
                    pole: [p.re, p.im],
                    wn,
                    zeta,
                }
            })
            .collect()
    }

    /// A MATLAB expression that rebuilds this system.
    pub fn to_matlab(&self) -> String {
        let list = |p: &[f64]| {
            p.iter()
                .map(|c| format!("{c}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let mut s = format!("tf([{}], [{}]", list(&self.num), list(&self.den));
        if self.delay > 0.0 {
            s.push_str(&format!(", 'InputDelay', {}", self.delay));
        }
        s.push(')');
        s
    }
}

/// A pole with its natural frequency (rad/s) and damping ratio.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoleDamping {
    pub pole: [f64; 2],
    pub wn: f64,
    pub zeta: f64,
}

/// Removes the 2π jumps of a sampled phase curve.
pub fn unwrap(phase: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(phase.len());
    let mut offset: f64 = 0.0;
    for (k, &p) in phase.iter().enumerate() {
        if k > 0 {
            let d = p + offset - out[k - 1];
            if d > PI {
                offset -= 2.0 * PI * ((d + PI) / (2.0 * PI)).floor();
            } else if d < -PI {
                offset += 2.0 * PI * ((-d + PI) / (2.0 * PI)).floor();
            }
        }
        out.push(p + offset);
    }
    out
}

/// Complex numbers as `[re, im]` pairs, the JSON shape of poles and zeros.
pub fn pairs(z: &[c64]) -> Vec<[f64; 2]> {
    z.iter().map(|z| [z.re, z.im]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tf(n: &[f64], d: &[f64]) -> TransferFunction {
        TransferFunction::new(n.to_vec(), d.to_vec()).expect("valid test system")
    }

    #[test]
    fn denominator_is_normalised_to_monic() {
        let g = tf(&[2.0], &[2.0, 4.0]);
        assert_eq!(g.num(), &[1.0]);
        assert_eq!(g.den(), &[1.0, 2.0]);
    }

    #[test]
    fn improper_and_zero_denominators_are_refused() {
        assert!(matches!(
            TransferFunction::new(vec![1.0, 0.0, 0.0], vec![1.0, 1.0]),
            Err(ModelError::Improper { .. })
        ));
        assert!(matches!(
            TransferFunction::new(vec![1.0], vec![0.0]),
            Err(ModelError::ZeroDenominator)
        ));
        assert!(TransferFunction::new(vec![f64::NAN], vec![1.0]).is_err());
    }

    #[test]
    fn feedback_of_an_integrator_is_a_first_order_lag() {
        // k/s in unity feedback -> k/(s + k)
        let g = tf(&[3.0], &[1.0, 0.0]).feedback_unity().expect("no delay");
        assert_eq!(g.num(), &[3.0]);
        assert_eq!(g.den(), &[1.0, 3.0]);
        assert!((g.dc_gain() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn series_and_parallel_compose_coefficients() {
        let a = tf(&[1.0], &[1.0, 1.0]);
        let b = tf(&[2.0], &[1.0, 2.0]);
        assert_eq!(a.series(&b).expect("series").den(), &[1.0, 3.0, 2.0]);
        let p = a.parallel(&b).expect("same delay");
        // 1/(s+1) + 2/(s+2) = (3s + 4)/(s^2 + 3s + 2)
        assert_eq!(p.num(), &[3.0, 4.0]);
        assert!(a.delayed(0.1).expect("delay").parallel(&b).is_err());
    }

    #[test]
    fn frequency_response_of_a_first_order_lag_at_its_corner() {
        let g = tf(&[1.0], &[1.0, 1.0]);
        let fr = g.frequency_response(&[1.0]);
        assert!((fr.magnitude[0] - 0.5_f64.sqrt()).abs() < 1e-15);
        assert!((fr.magnitude_db[0] + 3.0103).abs() < 1e-4);
        assert!((fr.phase[0] + PI / 4.0).abs() < 1e-15);
    }

    #[test]
    fn phase_of_a_delay_is_unwrapped_past_minus_pi() {
        let g = tf(&[1.0], &[1.0]).delayed(0.5).expect("delay");
        let omega: Vec<f64> = (0..50).map(|k| k as f64).collect();
        let fr = g.frequency_response(&omega);
        for (p, w) in fr.phase.iter().zip(&omega) {
            assert!((p + 0.5 * w).abs() < 1e-12);
        }
        let third_order =
            tf(&[1.0], &[1.0, 3.0, 3.0, 1.0]).frequency_response(&[0.1, 1.0, 10.0, 100.0]);
        // (s+1)^-3 -> phase -3·atan(ω), continuous down to -3π/2.
        for (p, w) in third_order.phase.iter().zip(&third_order.omega) {
            assert!((p + 3.0 * w.atan()).abs() < 1e-12, "{p} at {w}");
        }
    }

    #[test]
    fn minreal_cancels_common_roots() {
        let g = tf(&[1.0, 1.0], &[1.0, 3.0, 2.0])
            .minreal(1e-9)
            .expect("valid");
        assert_eq!(g.order(), 1);
        assert!((g.den()[1] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn damping_of_a_second_order_pair() {
        // s^2 + 2·0.3·2 s + 4
        let d = tf(&[4.0], &[1.0, 1.2, 4.0]).damping();
        for p in d {
            assert!((p.wn - 2.0).abs() < 1e-12 && (p.zeta - 0.3).abs() < 1e-12);
        }
    }
}
