//! The hover equilibrium (eqs 20-21) and the trim of eqs 16-19.

#[allow(unused_imports)]
use super::*;

// ---------------------------------------------------------------------------------------------
// Hover and trim (section 2.5)
// ---------------------------------------------------------------------------------------------

/// The hover equilibrium `(x0, u0)` of eqs 20-21 at position `p0` (NED) and yaw `psi0`:
/// `x0 = [Rz(ψ0)ᵀ p0, 0, [0, 0, ψ0], 0]`, `u0 = [m g, 0, 0, 0]`.
///
/// Eq 20 prints `ᴮp0 = Rz(ψ0) p0`, but `ᴮp = R(λ)ᵀ p` and `R([0, 0, ψ0]) = Rz(ψ0)`, so the
/// transpose is right; the printed form agrees only when `ψ0 = 0` or `p0` is vertical. Section
/// 2.5 also writes "θ0 = ψ0 = 0" and "a constant yaw ϕ0" where it means `θ0 = φ0 = 0` and `ψ0`:
/// eqs 17-19 with zero acceleration give zero roll and pitch, and the yaw stays free.
pub fn hover(params: &QuadrotorParams, p0: Vec3, psi0: f64) -> ([f64; 12], [f64; 4]) {
    let mut x0 = [0.0; 12];
    set_block(&mut x0, 0, mat_t_vec(&rot_z(psi0), &p0));
    x0[ATTITUDE + 2] = psi0;
    (x0, [params.weight(), 0.0, 0.0, 0.0])
}

/// Thrust and attitude that hold a constant acceleration (eqs 17-19).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Trim {
    /// Total thrust `T` (N), positive.
    pub thrust: f64,
    /// Roll `φ` (rad), in `]-π/2, π/2[`.
    pub roll: f64,
    /// Pitch `θ` (rad), in `]-π/2, π/2[`.
    pub pitch: f64,
}

/// The thrust, roll and pitch giving the NED acceleration `accel = [ẍ, ÿ, z̈]` at yaw `yaw`
/// (eqs 17-19), from `m Rz(ψ)ᵀ (g e3 - p̈) = T Ry(θ) Rx(φ) e3` (eq 16, which follows from eq 12).
///
/// Rotors only push (`T > 0`) and the formulas take the upright branch (`|φ|, |θ| < π/2`), so
/// `T cos φ cos θ = m (g - z̈)` needs `z̈ < g`: an acceleration downwards of `g` or more would
/// need zero or negative thrust (or flying inverted) and is refused. No thrust limit is modelled:
/// large horizontal accelerations give tilts near 90° and large thrusts.
pub fn trim(params: &QuadrotorParams, accel: Vec3, yaw: f64) -> Result<Trim, QuadrotorError> {
    params.validate()?;
    if !all_finite(&[accel[0], accel[1], accel[2], yaw]) {
        return Err(QuadrotorError::NonFinite {
            what: "trim acceleration or yaw",
        });
    }
    let denom = accel[2] - params.gravity;
    if denom >= 0.0 {
        return Err(QuadrotorError::InfeasibleTrim {
            vertical_accel: accel[2],
            gravity: params.gravity,
        });
    }
    let (s, c) = yaw.sin_cos();
    // Eq 16 checks out against eq 12: m Rz(ψ)ᵀ (g e3 - p̈) = T [sin θ cos φ, -sin φ, cos θ cos φ].
    // Row 1 over row 3 gives eq 17, row 2 over row 3 times cos θ gives eq 18, row 3 gives eq 19.
    // (Eqs 17-18 print `z̈ - q`: the OCR of `z̈ - g`.)
    let pitch = ((c * accel[0] + s * accel[1]) / denom).atan();
    let roll = ((s * accel[0] - c * accel[1]) / denom * pitch.cos()).atan();
    let thrust = -params.mass * denom / (pitch.cos() * roll.cos());
    Ok(Trim {
        thrust,
        roll,
        pitch,
    })
}
