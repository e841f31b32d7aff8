//! The closed-loop pitch model of the report's section 4.2:
//! G(s) = k(s + a)/(s² + 2ζωn s + ωn²) (eq 48), with an optional dead time.

use super::{ModelError, TransferFunction};
use serde::{Deserialize, Serialize};

/// Parameters of eq 48. `a` may be negative (a zero in the right half-plane).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PitchModel {
    pub k: f64,
    pub a: f64,
    pub wn: f64,
    pub zeta: f64,
    #[serde(default)]
    pub delay: f64,
}

impl PitchModel {
    /// The report's own fit of Table 3 (section 4.2).
    pub const REPORT: PitchModel = PitchModel {
        k: 1.8838,
        a: 2.8285,
        wn: 3.4057,
        zeta: 0.4872,
        delay: 0.0,
    };

    pub fn transfer_function(&self) -> Result<TransferFunction, ModelError> {
        TransferFunction::with_delay(
            vec![self.k, self.k * self.a],
            vec![1.0, 2.0 * self.zeta * self.wn, self.wn * self.wn],
            self.delay,
        )
    }

    /// k, a, ωn, ζ of eq 48 read off a system with one zero and two complex (or real) poles
    /// of positive ωn², and its delay; none for a system of another form or with k = 0.
    pub fn from_transfer_function(tf: &TransferFunction) -> Option<PitchModel> {
        let (num, den) = (tf.num(), tf.den());
        let (&[k, ka], &[d2, d1, d0]) = (num, den) else {
            return None;
        };
        // The denominator is monic as TransferFunction stores it; normalise anyway.
        let (k, ka, two_zeta_wn, wn2) = (k / d2, ka / d2, d1 / d2, d0 / d2);
        let wn = wn2.sqrt();
        (k != 0.0 && wn2 > 0.0).then(|| PitchModel {
            k,
            a: ka / k,
            wn,
            zeta: two_zeta_wn / (2.0 * wn),
            delay: tf.delay(),
        })
    }

    /// |G(jω)| of eq 49, which cannot tell `a` from `−a`.
    pub fn magnitude(&self, w: f64) -> f64 {
        let num = self.k.abs() * (w * w + self.a * self.a).sqrt();
        let den =
            ((self.wn * self.wn - w * w).powi(2) + (2.0 * self.wn * self.zeta * w).powi(2)).sqrt();
        num / den
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equation_49_is_the_modulus_of_equation_48() {
        let m = PitchModel::REPORT;
        let g = m.transfer_function().expect("valid");
        let fr = g.frequency_response(&[1.0, 3.0, 10.0, 20.0]);
        for (k, w) in fr.omega.iter().enumerate() {
            assert!((fr.magnitude[k] - m.magnitude(*w)).abs() < 1e-12);
            let mirrored = PitchModel { a: -m.a, ..m };
            assert!((mirrored.magnitude(*w) - m.magnitude(*w)).abs() < 1e-15);
        }
    }

    #[test]
    fn the_parameters_read_back_off_the_transfer_function() {
        let m = PitchModel {
            delay: 0.07,
            ..PitchModel::REPORT
        };
        let back = PitchModel::from_transfer_function(&m.transfer_function().expect("valid"))
            .expect("eq 48's form");
        for (a, b) in [
            (back.k, m.k),
            (back.a, m.a),
            (back.wn, m.wn),
            (back.zeta, m.zeta),
        ] {
            assert!((a - b).abs() < 1e-12 * b.abs(), "{a} vs {b}");
        }
        assert_eq!(back.delay, 0.07);
        let first_order = TransferFunction::new(vec![1.0], vec![1.0, 1.0]).expect("valid");
        assert_eq!(PitchModel::from_transfer_function(&first_order), None);
    }

    #[test]
    fn report_parameters_give_the_published_poles() {
        // Section 4.2: poles at −1.66 ± 2.97i, zero at −2.83.
        let g = PitchModel::REPORT.transfer_function().expect("valid");
        for p in g.poles() {
            assert!(
                (p.re + 1.66).abs() < 5e-3 && (p.im.abs() - 2.97).abs() < 5e-3,
                "{p}"
            );
        }
        assert!((g.zeros()[0].re + 2.8285).abs() < 1e-12);
    }
}
