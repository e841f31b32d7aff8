//! The nonlinear state models g(x, u) and g1(x1, u) of section 2.4.

#[allow(unused_imports)]
use super::*;

// ---------------------------------------------------------------------------------------------
// Nonlinear state models (section 2.4)
// ---------------------------------------------------------------------------------------------

pub(super) fn block(x: &[f64; 12], offset: usize) -> Vec3 {
    [x[offset], x[offset + 1], x[offset + 2]]
}

pub(super) fn set_block(x: &mut [f64; 12], offset: usize, v: Vec3) {
    x[offset..offset + 3].copy_from_slice(&v);
}

/// Rotational dynamics shared by both models: `ω̇ = -J⁻¹ S(ω) J ω + J⁻¹ n`, J diagonal.
pub(super) fn angular_acceleration(params: &QuadrotorParams, omega: &Vec3, n: &Vec3) -> Vec3 {
    let j = params.inertia();
    let gyro = cross(omega, &[0, 1, 2].map(|i| j[i] * omega[i]));
    [0, 1, 2].map(|i| (n[i] - gyro[i]) / j[i])
}

/// `g(x, u)` of eq 15 for `x = [ᴮp, v, λ, ω]`:
/// `ᴮṗ = -S(ω) ᴮp + v`, `v̇ = -S(ω) v + g R(λ)ᵀ e3 - (T/m) e3`, `λ̇ = Q(λ) ω`,
/// `ω̇ = -J⁻¹ S(ω) J ω + J⁻¹ n`.
///
/// It does not validate (it is the integrator's inner loop): invalid parameters or `θ = ±π/2`
/// give non-finite entries, never a panic. [`simulate`] checks both.
pub fn dynamics(params: &QuadrotorParams, x: &[f64; 12], u: &[f64; 4]) -> [f64; 12] {
    let (bp, v) = (block(x, POSITION), block(x, VELOCITY));
    let (lambda, omega) = (block(x, ATTITUDE), block(x, RATES));
    let n = [u[1], u[2], u[3]];
    // m v̇ = -m S(ω) v + f (eq 4): the force is summed before dividing by m, so that at hover
    // m g - T is exactly zero (g - (m g)/m is not, in floating point, for m = 0.42).
    let f = body_force_from_total(params, lambda, u[0]);
    let mut dx = [0.0; 12];
    set_block(&mut dx, POSITION, sub3(&v, &cross(&omega, &bp)));
    let dv = sub3(&f.map(|fi| fi / params.mass), &cross(&omega, &v));
    set_block(&mut dx, VELOCITY, dv);
    set_block(
        &mut dx,
        ATTITUDE,
        mat_vec(&euler_rate_matrix(lambda), &omega),
    );
    set_block(&mut dx, RATES, angular_acceleration(params, &omega, &n));
    dx
}

/// `f = R(λ)ᵀ m g e3 - T e3`: eq 6 with the thrusts summed into `T`.
pub(super) fn body_force_from_total(params: &QuadrotorParams, lambda: Vec3, thrust: f64) -> Vec3 {
    let mut f = mat_t_vec(&rotation(lambda), &[0.0, 0.0, params.weight()]);
    f[2] -= thrust;
    f
}

/// `g1(x1, u)` for `x1 = [p, ṗ, λ, ω]`: `p̈ = g e3 - (T/m) R(λ) e3` (eq 12), `λ̇ = Q(λ) ω`, and
/// the same `ω̇` as [`dynamics`]. The report prints g1 truncated to its first and last rows; the
/// `p̈` and `λ̇` rows here complete it.
pub fn dynamics_inertial(params: &QuadrotorParams, x1: &[f64; 12], u: &[f64; 4]) -> [f64; 12] {
    let (pdot, lambda, omega) = (block(x1, VELOCITY), block(x1, ATTITUDE), block(x1, RATES));
    let r = rotation(lambda);
    // m p̈ = m g e3 - T R e3, summed before dividing by m for an exact hover (see `dynamics`).
    let mut force = [r[0][2], r[1][2], r[2][2]].map(|d| -u[0] * d);
    force[2] += params.weight();
    let n = [u[1], u[2], u[3]];
    let mut dx = [0.0; 12];
    set_block(&mut dx, POSITION, pdot);
    set_block(&mut dx, VELOCITY, force.map(|fi| fi / params.mass));
    set_block(
        &mut dx,
        ATTITUDE,
        mat_vec(&euler_rate_matrix(lambda), &omega),
    );
    set_block(&mut dx, RATES, angular_acceleration(params, &omega, &n));
    dx
}

/// Maps `x = [ᴮp, v, λ, ω]` to `x1 = [p, ṗ, λ, ω]` with `p = R ᴮp` and `ṗ = R v` (eq 1).
pub fn inertial_state(x: &[f64; 12]) -> [f64; 12] {
    let r = rotation(block(x, 6));
    let mut x1 = *x;
    set_block(&mut x1, 0, mat_vec(&r, &block(x, 0)));
    set_block(&mut x1, 3, mat_vec(&r, &block(x, 3)));
    x1
}

/// Maps `x1 = [p, ṗ, λ, ω]` to `x = [ᴮp, v, λ, ω]` with `ᴮp = Rᵀ p` and `v = Rᵀ ṗ`.
pub fn body_state(x1: &[f64; 12]) -> [f64; 12] {
    let r = rotation(block(x1, 6));
    let mut x = *x1;
    set_block(&mut x, 0, mat_t_vec(&r, &block(x1, 0)));
    set_block(&mut x, 3, mat_t_vec(&r, &block(x1, 3)));
    x
}

/// The height above the ground, `h = -z`, of the body-frame state `x`.
pub fn height(x: &[f64; 12]) -> f64 {
    -inertial_state(x)[2]
}
