//! The height loops of the report's section 2.9, built by block algebra from the plant
//! 1/(m s²) and the gains, and the saturation check of section 3.1.
//!
//! Heights are h = −z (up positive). The inner-outer scheme (figure 2a) closes a vertical-speed
//! loop with gain kd around 1/(m s), then a height loop with gain kp around it:
//! H/Href = (kp/m)/(s² + (kd/m)s + kp/m) (eq 41). The PD scheme (figure 2b) puts kp + kd·s in
//! front of 1/(m s²): H/Href = ((kd/m)s + kp/m)/(s² + (kd/m)s + kp/m) (eq 42).

use super::rlocus::{root_locus, RootLocus};
use super::{poly, positive, ModelError, TransferFunction};
use serde::{Deserialize, Serialize};

/// Which height controller closes the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum HeightScheme {
    /// Figure 2(a): outer P on height giving a vertical-speed reference, inner P on speed.
    #[default]
    InnerOuter,
    /// Figure 2(b): one PD controller on the height error.
    Pd,
}

/// Mass (kg) and gains of a height loop. kp in (m/s)/m for the inner-outer scheme, N/m for PD;
/// kd in N/(m/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeightLoop {
    pub mass: f64,
    pub kp: f64,
    pub kd: f64,
    pub scheme: HeightScheme,
}

impl HeightLoop {
    pub fn new(mass: f64, kp: f64, kd: f64, scheme: HeightScheme) -> Result<Self, ModelError> {
        Ok(Self {
            mass: positive("mass", mass)?,
            kp: positive("kp", kp)?,
            kd: positive("kd", kd)?,
            scheme,
        })
    }

    /// H/Href by block algebra on the plant, never typed in.
    pub fn closed_loop(&self) -> Result<TransferFunction, ModelError> {
        let integrator = TransferFunction::new(vec![1.0], vec![1.0, 0.0])?;
        let inv_mass = TransferFunction::gain(1.0 / self.mass)?;
        match self.scheme {
            HeightScheme::InnerOuter => {
                // Inner: (1/(m s)) / (1 + kd/(m s)) = (1/m)/(s + kd/m)   (eq 40)
                let speed_plant = inv_mass.series(&integrator)?;
                let inner = speed_plant.feedback(&TransferFunction::gain(self.kd)?)?;
                let forward = TransferFunction::gain(self.kp)?
                    .series(&inner)?
                    .series(&integrator)?;
                forward.feedback_unity()
            }
            HeightScheme::Pd => {
                // The PD controller kd·s + kp alone is improper, so it is applied to the
                // plant's numerator rather than built as a system of its own.
                let plant = inv_mass.series(&integrator)?.series(&integrator)?;
                let open = TransferFunction::new(
                    poly::mul(&[self.kd, self.kp], plant.num()),
                    plant.den().to_vec(),
                )?;
                open.feedback_unity()
            }
        }
    }

    /// Natural frequency sqrt(kp/m) (rad/s) and damping ratio kd/(2 sqrt(kp m)) of the
    /// characteristic polynomial shared by both schemes.
    pub fn wn_zeta(&self) -> (f64, f64) {
        let wn = (self.kp / self.mass).sqrt();
        (wn, self.kd / self.mass / (2.0 * wn))
    }
}

/// The open loop in kp whose root locus is the report's figure 3: the closed-loop poles solve
/// s² + (kd/m)s + kp/m = 0, i.e. 1 + kp·(1/m)/(s(s + kd/m)) = 0, for either scheme.
pub fn kp_open_loop(mass: f64, kd: f64) -> Result<TransferFunction, ModelError> {
    positive("mass", mass)?;
    positive("kd", kd)?;
    TransferFunction::new(vec![1.0 / mass], vec![1.0, kd / mass, 0.0])
}

/// The closed-loop poles over `kps` for fixed m and kd; the branches meet at −kd/(2m).
pub fn kp_root_locus(mass: f64, kd: f64, kps: &[f64]) -> Result<RootLocus, ModelError> {
    Ok(root_locus(&kp_open_loop(mass, kd)?, kps))
}

/// The largest height step a gain kp allows before the vertical-speed reference kp·Δh passes
/// `vz_max` (section 3.1, eq 43: the largest error is the step itself, at the instant it is
/// applied).
pub fn max_height_step(kp: f64, vz_max: f64) -> Result<f64, ModelError> {
    Ok(positive("vz_max", vz_max)? / positive("kp", kp)?)
}

/// The peak vertical-speed reference kp·Δh of a step Δh (Table 1's third column).
pub fn peak_speed_reference(kp: f64, step: f64) -> f64 {
    kp * step.abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + b.abs())
    }

    #[test]
    fn inner_outer_loop_is_equation_41() {
        let (m, kp, kd) = (0.42, 1.3, 0.9);
        let g = HeightLoop::new(m, kp, kd, HeightScheme::InnerOuter)
            .expect("valid")
            .closed_loop()
            .expect("tf");
        assert_eq!(g.num().len(), 1);
        assert!(close(g.num()[0], kp / m));
        assert!(
            close(g.den()[1], kd / m) && close(g.den()[2], kp / m),
            "{g:?}"
        );
    }

    #[test]
    fn pd_loop_is_equation_42() {
        let (m, kp, kd) = (0.42, 1.3, 0.9);
        let g = HeightLoop::new(m, kp, kd, HeightScheme::Pd)
            .expect("valid")
            .closed_loop()
            .expect("tf");
        assert!(close(g.num()[0], kd / m) && close(g.num()[1], kp / m));
        assert!(close(g.den()[1], kd / m) && close(g.den()[2], kp / m));
        // Same poles as the inner-outer loop (section 2.9).
        let io = HeightLoop {
            scheme: HeightScheme::InnerOuter,
            ..HeightLoop::new(m, kp, kd, HeightScheme::Pd).expect("v")
        };
        assert_eq!(io.closed_loop().expect("tf").den(), g.den());
    }

    #[test]
    fn root_locus_poles_meet_at_minus_kd_over_2m() {
        let m = 0.42;
        for kd_over_m in [1.0, 2.0, 3.5] {
            let b = kp_root_locus(m, kd_over_m * m, &[0.1, 1.0])
                .expect("valid")
                .breakaway;
            assert_eq!(b.len(), 1);
            assert!(close(b[0].s, -kd_over_m / 2.0));
            // kp at the meeting point: m (kd/2m)^2
            assert!(close(b[0].gain, m * (kd_over_m / 2.0).powi(2)));
        }
    }

    #[test]
    fn table_1_steps_stay_below_the_speed_limit() {
        // Gain, cumulative step (m), max vertical-speed reference (m/s): the report's Table 1.
        for (kp, step, vz) in [
            (0.5, 1.0, 0.5),
            (1.0, 0.8, 0.8),
            (2.0, 0.3, 0.6),
            (3.0, 0.2, 0.6),
        ] {
            assert!(close(peak_speed_reference(kp, step), vz));
            assert!(step <= max_height_step(kp, 1.0).expect("valid"));
        }
        assert!(close(max_height_step(2.0, 1.0).expect("valid"), 0.5));
        assert!(max_height_step(0.0, 1.0).is_err());
    }

    #[test]
    fn natural_frequency_and_damping_follow_the_gains() {
        let l = HeightLoop::new(0.4, 1.6, 0.8, HeightScheme::InnerOuter).expect("valid");
        let (wn, zeta) = l.wn_zeta();
        assert!(close(wn, 2.0) && close(zeta, 0.5));
        for d in l.closed_loop().expect("tf").damping() {
            assert!((d.wn - wn).abs() < 1e-12 && (d.zeta - zeta).abs() < 1e-12);
        }
    }
}
