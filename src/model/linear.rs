//! The transfer functions of the report's eq 37 and the relations 38–39, computed from the
//! linearised quadrotor (A, B of eqs 32 and 34) rather than typed in.

use super::quadrotor::{self, QuadrotorParams};
use super::{ModelError, StateSpace, TransferFunction};
use faer::Mat;
use serde::Serialize;

/// G_φ = Φ/N_x, G_θ = Θ/N_y, G_ψ = Ψ/N_z, G_x = X/N_y, G_y = Y/N_x, G_z = Z/T (eq 37), and
/// X/Θ, Y/Φ (eqs 38–39).
#[derive(Debug, Clone, Serialize)]
pub struct HoverTransferFunctions {
    pub g_phi: TransferFunction,
    pub g_theta: TransferFunction,
    pub g_psi: TransferFunction,
    pub g_x: TransferFunction,
    pub g_y: TransferFunction,
    pub g_z: TransferFunction,
    pub x_over_theta: TransferFunction,
    pub y_over_phi: TransferFunction,
}

/// The linearised model at hover as a state-space system whose outputs are all 12 states.
pub fn hover_state_space(params: &QuadrotorParams) -> Result<StateSpace, ModelError> {
    let lin = quadrotor::linearize_analytic(params)
        .map_err(|e| ModelError::Dimension(format!("linearisation failed: {e}")))?;
    let a = Mat::from_fn(12, 12, |i, j| lin.a[i][j]);
    let b = Mat::from_fn(12, 4, |i, j| lin.b[i][j]);
    StateSpace::new(a, b, Mat::identity(12, 12), Mat::zeros(12, 4))
}

/// Index of a state or input by its name in [`quadrotor::STATE_NAMES`] / `INPUT_NAMES`.
fn index(names: &[&str], name: &str) -> usize {
    names.iter().position(|n| *n == name).unwrap_or(usize::MAX)
}

impl HoverTransferFunctions {
    pub fn new(params: &QuadrotorParams) -> Result<Self, ModelError> {
        let ss = hover_state_space(params)?;
        let g = |input: &str, output: &str| {
            ss.tf(
                index(&quadrotor::INPUT_NAMES, input),
                index(&quadrotor::STATE_NAMES, output),
            )
        };
        let g_phi = g("nx", "phi")?;
        let g_theta = g("ny", "theta")?;
        let g_x = g("ny", "x")?;
        let g_y = g("nx", "y")?;
        // X/Θ = G_x/G_θ (eq 38): both share the input n_y, so the ratio is the product of
        // G_x with the inverse of G_θ, whose numerator is a constant.
        let x_over_theta = ratio(&g_x, &g_theta)?;
        let y_over_phi = ratio(&g_y, &g_phi)?;
        Ok(Self {
            g_psi: g("nz", "psi")?,
            g_z: g("T", "z")?,
            g_phi,
            g_theta,
            g_x,
            g_y,
            x_over_theta,
            y_over_phi,
        })
    }
}

/// a/b for two systems, with common factors cancelled.
fn ratio(a: &TransferFunction, b: &TransferFunction) -> Result<TransferFunction, ModelError> {
    let num = super::poly::mul(a.num(), b.den());
    let den = super::poly::mul(a.den(), b.num());
    let tz = |p: &[f64]| p.iter().rev().take_while(|&&c| c == 0.0).count();
    let k = tz(&num).min(tz(&den));
    TransferFunction::new(num[..num.len() - k].to_vec(), den[..den.len() - k].to_vec())?
        .minreal(1e-8)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Checks G = k / s^n exactly up to rounding of the Faddeev–LeVerrier products (1e-12
    /// relative: the entries are g, 1/m and 1/J, at most 12 products deep).
    fn assert_pure_integrator(g: &TransferFunction, k: f64, n: usize) {
        assert_eq!(g.num().len(), 1, "{g:?}");
        assert_eq!(g.order(), n, "{g:?}");
        assert!(g.den()[1..].iter().all(|&c| c == 0.0), "{g:?}");
        assert!((g.num()[0] - k).abs() <= 1e-12 * k.abs(), "{g:?} vs {k}");
    }

    #[test]
    fn equation_37_follows_from_the_linear_model() {
        let p = QuadrotorParams::default();
        let t = HoverTransferFunctions::new(&p).expect("valid params");
        assert_pure_integrator(&t.g_phi, 1.0 / p.jxx, 2);
        assert_pure_integrator(&t.g_theta, 1.0 / p.jyy, 2);
        assert_pure_integrator(&t.g_psi, 1.0 / p.jzz, 2);
        assert_pure_integrator(&t.g_x, -p.gravity / p.jyy, 4);
        assert_pure_integrator(&t.g_y, p.gravity / p.jxx, 4);
        assert_pure_integrator(&t.g_z, -1.0 / p.mass, 2);
    }

    #[test]
    fn equations_38_and_39_relate_position_to_attitude() {
        let p = QuadrotorParams::default();
        let t = HoverTransferFunctions::new(&p).expect("valid params");
        assert_pure_integrator(&t.x_over_theta, -p.gravity, 2);
        assert_pure_integrator(&t.y_over_phi, p.gravity, 2);
    }
}
