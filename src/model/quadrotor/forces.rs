//! Forces and moments (eqs 6, 7), the 45° body frame B' (eqs 8-10) and the mixer L.

#[allow(unused_imports)]
use super::*;

// ---------------------------------------------------------------------------------------------
// Forces and moments (sections 2.1-2.3)
// ---------------------------------------------------------------------------------------------

/// `N` of section 2.1: `N f_T` is the total rotor thrust in {B}, `[0, 0, -T]`.
pub const N_MATRIX: [[f64; 4]; 3] = [
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0],
    [-1.0, -1.0, -1.0, -1.0],
];

/// `Rz(45°)` of eq 8.
pub const RZ_45: Mat3 = [
    [FRAC_1_SQRT_2, -FRAC_1_SQRT_2, 0.0],
    [FRAC_1_SQRT_2, FRAC_1_SQRT_2, 0.0],
    [0.0, 0.0, 1.0],
];

/// `N` of section 2.1, as a function for callers that prefer one.
pub fn thrust_matrix_n() -> [[f64; 4]; 3] {
    N_MATRIX
}

/// `P` of eq 7: `n = P f_T`, the body moments from the rotor thrusts `f_T = [f1, f2, f3, f4]`.
pub fn moment_matrix_p(b: f64, c: f64) -> [[f64; 4]; 3] {
    [[0.0, b, 0.0, -b], [b, 0.0, -b, 0.0], [c, -c, c, -c]]
}

/// Eq 6: the total external force in {B}, `f = R(λ)ᵀ m g e3 + N f_T`.
pub fn body_force(params: &QuadrotorParams, lambda: Vec3, f_t: [f64; 4]) -> Vec3 {
    let gravity_b = mat_t_vec(&rotation(lambda), &[0.0, 0.0, params.weight()]);
    let thrust_b = mat34_vec(&N_MATRIX, &f_t);
    [0, 1, 2].map(|i| gravity_b[i] + thrust_b[i])
}

/// Eq 7: the total moment in {B}, `n = P f_T`.
pub fn body_moment(params: &QuadrotorParams, f_t: [f64; 4]) -> Vec3 {
    let p = moment_matrix_p(params.arm_length, params.torque_coefficient);
    mat34_vec(&p, &f_t)
}

/// Eq 9: the force in {B'}, `Rz(45°) R(λ)ᵀ m g e3 + N f_T`.
///
/// Eq 9 as printed turns only the gravity term; that equals `Rz(45°) f` because the thrust term
/// `N f_T = [0, 0, -T]` is vertical and `Rz(45°)` leaves vertical vectors unchanged. As in eqs 9
/// and 10, coordinates in {B'} are `Rz(45°)` times coordinates in {B}, so `x_B'` lies between
/// rotor 1 (`+x_B`) and rotor 2 (`-y_B`).
pub fn body_prime_force(params: &QuadrotorParams, lambda: Vec3, f_t: [f64; 4]) -> Vec3 {
    let gravity_b = mat_t_vec(&rotation(lambda), &[0.0, 0.0, params.weight()]);
    let gravity_b_prime = mat_vec(&RZ_45, &gravity_b);
    let thrust = mat34_vec(&N_MATRIX, &f_t);
    [0, 1, 2].map(|i| gravity_b_prime[i] + thrust[i])
}

/// Eq 10: the moment in {B'}, `n' = Rz(45°) P f_T`.
pub fn body_prime_moment(params: &QuadrotorParams, f_t: [f64; 4]) -> Vec3 {
    mat_vec(&RZ_45, &body_moment(params, f_t))
}

/// The mixer `L` of section 2.3, `u = L f_T` with `u = [T, nx, ny, nz]`.
pub fn mixer(b: f64, c: f64) -> [[f64; 4]; 4] {
    // The report prints the second row as [0, b, 0, -b/c]. Rows 2-4 of L must be P of eq 7 (the
    // moments are `n = P f_T`), whose first row is [0, b, 0, -b], and only that row makes the
    // printed closed-form inverse an inverse: `-b/c` is a typo.
    [
        [1.0, 1.0, 1.0, 1.0],
        [0.0, b, 0.0, -b],
        [b, 0.0, -b, 0.0],
        [c, -c, c, -c],
    ]
}

/// `L⁻¹` in the closed form printed in section 2.3, `f_T = L⁻¹ u`. Refuses `b` or `c` that are
/// zero or not finite, where L is singular.
pub fn mixer_inverse(b: f64, c: f64) -> Result<[[f64; 4]; 4], QuadrotorError> {
    for (name, value) in [("arm_length", b), ("torque_coefficient", c)] {
        if !(value.is_finite() && value != 0.0) {
            return Err(QuadrotorError::InvalidParameter { name, value });
        }
    }
    let (tb, ic) = (2.0 / b, 1.0 / c);
    let rows = [
        [1.0, 0.0, tb, ic],
        [1.0, tb, 0.0, -ic],
        [1.0, 0.0, -tb, ic],
        [1.0, -tb, 0.0, -ic],
    ];
    Ok(rows.map(|row| row.map(|v| 0.25 * v)))
}

/// The rotor thrusts `f_T = L⁻¹ u` that give the input `u = [T, nx, ny, nz]`.
pub fn thrusts_from_input(
    params: &QuadrotorParams,
    u: [f64; 4],
) -> Result<[f64; 4], QuadrotorError> {
    params.validate()?;
    let l_inv = mixer_inverse(params.arm_length, params.torque_coefficient)?;
    Ok(mat44_vec(&l_inv, &u))
}

/// The input `u = L f_T` produced by the rotor thrusts `f_T`.
pub fn input_from_thrusts(params: &QuadrotorParams, f_t: [f64; 4]) -> [f64; 4] {
    mat44_vec(&mixer(params.arm_length, params.torque_coefficient), &f_t)
}
