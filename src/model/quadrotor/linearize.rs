//! The linearisation at hover: analytic (eqs 32, 34) and by central differences.

#[allow(unused_imports)]
use super::*;

// ---------------------------------------------------------------------------------------------
// Linearisation at hover (section 2.6)
// ---------------------------------------------------------------------------------------------

/// A linear model `ẋ̃ = A x̃ + B ũ` in the state ordering of [`STATE_NAMES`] and the input
/// ordering of [`INPUT_NAMES`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linearization {
    /// `A = ∂g/∂x` (12 × 12).
    pub a: [[f64; 12]; 12],
    /// `B = ∂g/∂u` (12 × 4).
    pub b: [[f64; 4]; 12],
}

/// The report's A and B at hover (eqs 29, 32, 34):
/// `A = [[0, I, 0, 0], [0, 0, G, 0], [0, 0, 0, I], [0, 0, 0, 0]]` with
/// `G = [[0, -g, 0], [g, 0, 0], [0, 0, 0]]`; B has `-1/m` in the `ẇ` row for `T` and `J⁻¹` in the
/// `ω̇` rows for `n`. Exact for hover at `p0 = 0` (any yaw); see [`linearize_analytic_at`].
pub fn linearize_analytic(params: &QuadrotorParams) -> Result<Linearization, QuadrotorError> {
    linearize_analytic_at(params, [0.0; 3], 0.0)
}

/// The Jacobians of [`dynamics`] at the hover of [`hover`]`(params, p0, psi0)`.
///
/// They are the report's A and B plus one block: `∂(-S(ω) ᴮp)/∂ω = S(ᴮp0)` in the `ᴮṗ` rows and
/// `ω` columns, with `ᴮp0 = Rz(ψ0)ᵀ p0`. The report drops it (eq 31/32) because its incremental
/// position `p̃ = Rᵀ(p - p0)` (eq 23) is zero at the equilibrium, whereas the state of
/// [`dynamics`] is `ᴮp` itself. G and `Q(λ0) = I` do not depend on `ψ0`.
pub fn linearize_analytic_at(
    params: &QuadrotorParams,
    p0: Vec3,
    psi0: f64,
) -> Result<Linearization, QuadrotorError> {
    params.validate()?;
    if !all_finite(&[p0[0], p0[1], p0[2], psi0]) {
        return Err(QuadrotorError::NonFinite {
            what: "hover position or yaw",
        });
    }
    let g = params.gravity;
    let gmat: Mat3 = [[0.0, -g, 0.0], [g, 0.0, 0.0], [0.0, 0.0, 0.0]];
    let sp = skew(mat_t_vec(&rot_z(psi0), &p0));
    let mut a = [[0.0; 12]; 12];
    for i in 0..3 {
        a[POSITION + i][VELOCITY + i] = 1.0;
        a[ATTITUDE + i][RATES + i] = 1.0;
        for j in 0..3 {
            a[VELOCITY + i][ATTITUDE + j] = gmat[i][j];
            a[POSITION + i][RATES + j] = sp[i][j];
        }
    }
    let mut b = [[0.0; 4]; 12];
    b[VELOCITY + 2][0] = -1.0 / params.mass;
    let j = params.inertia();
    for i in 0..3 {
        b[RATES + i][1 + i] = 1.0 / j[i];
    }
    Ok(Linearization { a, b })
}

/// A and B of [`dynamics`] at any `(x0, u0)` by central finite differences with step `step`
/// (absolute, in each coordinate). The error is `O(step²)` truncation plus `O(ε/step)` rounding;
/// `step ≈ 1e-6` balances them for states of order one.
pub fn linearize_numerical(
    params: &QuadrotorParams,
    x0: &[f64; 12],
    u0: &[f64; 4],
    step: f64,
) -> Result<Linearization, QuadrotorError> {
    params.validate()?;
    check_step("step", step)?;
    if !(all_finite(x0) && all_finite(u0)) {
        return Err(QuadrotorError::NonFinite {
            what: "linearisation point",
        });
    }
    let mut a = [[0.0; 12]; 12];
    for j in 0..12 {
        let column = central_difference(step, |h| {
            let mut x = *x0;
            x[j] += h;
            dynamics(params, &x, u0)
        });
        (0..12).for_each(|i| a[i][j] = column[i]);
    }
    let mut b = [[0.0; 4]; 12];
    for j in 0..4 {
        let column = central_difference(step, |h| {
            let mut u = *u0;
            u[j] += h;
            dynamics(params, x0, &u)
        });
        (0..12).for_each(|i| b[i][j] = column[i]);
    }
    Ok(Linearization { a, b })
}

pub(super) fn central_difference(step: f64, f: impl Fn(f64) -> [f64; 12]) -> [f64; 12] {
    let (plus, minus) = (f(step), f(-step));
    std::array::from_fn(|i| (plus[i] - minus[i]) / (2.0 * step))
}
