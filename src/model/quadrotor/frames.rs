//! Rotation matrices R(λ), the Euler-rate matrix Q(λ) and the skew operator S (eqs 2, 3).

#[allow(unused_imports)]
use super::*;

// ---------------------------------------------------------------------------------------------
// Kinematics (eqs 1-3)
// ---------------------------------------------------------------------------------------------

/// Elementary rotation about x by `phi` (active, right-handed).
pub fn rot_x(phi: f64) -> Mat3 {
    let (s, c) = phi.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

/// Elementary rotation about y by `theta` (active, right-handed).
pub fn rot_y(theta: f64) -> Mat3 {
    let (s, c) = theta.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

/// Elementary rotation about z by `psi` (active, right-handed).
pub fn rot_z(psi: f64) -> Mat3 {
    let (s, c) = psi.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// `R(λ)` of eq 2: the rotation from {B} to {I} for Z-Y-X Euler angles `λ = [φ, θ, ψ]`,
/// equal to `Rz(ψ) Ry(θ) Rx(φ)`.
pub fn rotation(lambda: Vec3) -> Mat3 {
    let (sf, cf) = lambda[0].sin_cos();
    let (st, ct) = lambda[1].sin_cos();
    let (sp, cp) = lambda[2].sin_cos();
    // Expanding Rz(ψ)Ry(θ)Rx(φ) shows three misprints in the report's eq 2 (1-based indices):
    // (1,2) prints `- cos θ sin ψ` for `- cos φ sin ψ`, (1,3) prints `+ sin θ sin ψ` for
    // `+ sin φ sin ψ`, and (2,2) prints `+ cos θ cos ψ` for `+ cos φ cos ψ`. The printed matrix
    // is not orthonormal; the corrected one below is (see the tests).
    [
        [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
        [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
        [-st, sf * ct, cf * ct],
    ]
}

/// `Q(λ)` of eq 3, with `λ̇ = Q(λ) ω`. Singular at `θ = ±π/2`, where its entries are not finite.
pub fn euler_rate_matrix(lambda: Vec3) -> Mat3 {
    let (sf, cf) = lambda[0].sin_cos();
    let (tt, ct) = (lambda[1].tan(), lambda[1].cos());
    [
        [1.0, sf * tt, cf * tt],
        [0.0, cf, -sf],
        [0.0, sf / ct, cf / ct],
    ]
}

/// The skew-symmetric matrix `S(a)` with `S(a) b = a × b` (the report writes `S(a) = a × b`).
pub fn skew(a: Vec3) -> Mat3 {
    [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]
}
