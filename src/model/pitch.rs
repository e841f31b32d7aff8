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
