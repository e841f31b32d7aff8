//! Rigid-body physics of a quadrotor (Parrot AR.Drone): kinematics, forces and moments, the
//! rotor mixer, the two nonlinear state models, hover and trim, and the linearisation at hover,
//! following section 2 of the lab report "Modelling and Identification of the Parrot AR.Drone".
//!
//! # Frames and sign conventions
//! - {I}: local inertial frame, North-East-Down (NED). `z` points down, so the height above the
//!   ground is `h = -z` and gravity is `+g e3`.
//! - {B}: body frame at the centre of mass, `x_B` forward, `y_B` right, `z_B` down. Rotor thrusts
//!   push along `-z_B`. The moment matrix P of eq 7 places rotor 1 at `+b x_B`, rotor 2 at
//!   `-b y_B`, rotor 3 at `-b x_B` and rotor 4 at `+b y_B`; rotors 1 and 3 give a reaction torque
//!   `+c f_i` about `z_B`, rotors 2 and 4 `-c f_i`.
//! - {B'}: the AR.Drone's own body frame, {B} turned by 45° in the horizontal plane (section 2.2).
//! - Attitude: Z-Y-X Euler angles `λ = [φ, θ, ψ]` (roll, pitch, yaw), `R(λ) = Rz(ψ) Ry(θ) Rx(φ)`
//!   maps {B} coordinates to {I} coordinates; `θ` must stay inside `]-π/2, π/2[`.
//! - `ω = [p, q, r]`: angular velocity of {B} relative to {I}, expressed in {B} (the report words
//!   this the other way round; `Ṙ = R S(ω)` of eq 14 only holds for this meaning).
//!
//! # States and input
//! - `x = [ᴮp, v, λ, ω]` (eqs 20, 22, 32): `ᴮp = R(λ)ᵀ p` is the position expressed in {B},
//!   `v = [u, v, w]` the velocity expressed in {B}. See [`STATE_NAMES`].
//! - `x1 = [p, ṗ, λ, ω]`: position and velocity in {I}. See [`INERTIAL_STATE_NAMES`].
//! - `u = [T, nx, ny, nz]`: total thrust (N, positive upwards along `-z_B`) and body moments (N m).
//!
//! # Corrections to the report
//! Each is explained where it is applied: three misprinted entries of R (eq 2, [`rotation`]); the
//! second row of the mixer L ([`mixer`]); the truncated g1 ([`dynamics_inertial`]); `Rz(ψ0) p0`
//! for `Rz(ψ0)ᵀ p0` and "θ0 = ψ0 = 0" for `θ0 = φ0 = 0` ([`hover`]); the state order of eq 35
//! ([`STATE_NAMES`]); and the `S(ᴮp0)` block that eq 32 leaves out ([`linearize_analytic_at`]).

use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2};
use std::fmt;

/// A 3×3 matrix, row major: `m[row][column]`.
pub type Mat3 = [[f64; 3]; 3];
/// A 3-vector.
pub type Vec3 = [f64; 3];

/// Offset of `ᴮp` (or `p` in `x1`) in the state vector.
pub const POSITION: usize = 0;
/// Offset of `v` (or `ṗ` in `x1`) in the state vector.
pub const VELOCITY: usize = 3;
/// Offset of the Euler angles `λ` in the state vector.
pub const ATTITUDE: usize = 6;
/// Offset of the body rates `ω` in the state vector.
pub const RATES: usize = 9;

/// Names of the entries of `x = [ᴮp, v, λ, ω]`, in the order of eqs 20, 22 and of the block
/// structure of A in eq 32. The report's eq 35 lists `x y z φ θ ψ u v w p q r`, which contradicts
/// its own A (whose second block row, `[0 0 G 0]`, is the velocity row): eq 35 is not used.
/// Here `x, y, z` are the components of `ᴮp`, the position expressed in {B}.
pub const STATE_NAMES: [&str; 12] = [
    "x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r",
];

/// Names of the entries of `x1 = [p, ṗ, λ, ω]` (position and velocity in {I}).
pub const INERTIAL_STATE_NAMES: [&str; 12] = [
    "x", "y", "z", "x_dot", "y_dot", "z_dot", "phi", "theta", "psi", "p", "q", "r",
];

/// Names of the entries of the input `u = [T, nx, ny, nz]`.
pub const INPUT_NAMES: [&str; 4] = ["T", "nx", "ny", "nz"];

/// Largest number of integration steps a simulation accepts (about 0.5 GB of states).
pub const MAX_STEPS: usize = 5_000_000;

/// What can go wrong in this module. Every variant says which value is at fault.
#[derive(Debug, Clone, PartialEq)]
pub enum QuadrotorError {
    /// A physical parameter is zero, negative, NaN or infinite.
    InvalidParameter { name: &'static str, value: f64 },
    /// An argument (state, input, acceleration, angle) holds a NaN or an infinity.
    NonFinite { what: &'static str },
    /// A time step, horizon or finite-difference step is not a positive finite number.
    InvalidStep { what: &'static str, value: f64 },
    /// A simulation would need more than [`MAX_STEPS`] steps.
    TooManySteps { steps: f64 },
    /// The commanded vertical acceleration is not below `g`: rotors that only push cannot give it
    /// with an upright attitude.
    InfeasibleTrim { vertical_accel: f64, gravity: f64 },
    /// The pitch angle reached ±90° (the Euler rates of eq 3 are singular there) or the state
    /// stopped being finite, at simulation time `time`.
    Singular { time: f64 },
}

impl fmt::Display for QuadrotorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::InvalidParameter { name, value } => {
                write!(
                    f,
                    "parameter {name} must be positive and finite, got {value}"
                )
            }
            Self::NonFinite { what } => write!(f, "{what} holds a NaN or an infinity"),
            Self::InvalidStep { what, value } => {
                write!(f, "{what} must be positive and finite, got {value}")
            }
            Self::TooManySteps { steps } => {
                write!(f, "simulation needs {steps} steps, more than {MAX_STEPS}")
            }
            Self::InfeasibleTrim {
                vertical_accel,
                gravity,
            } => write!(
                f,
                "vertical acceleration {vertical_accel} m/s² (NED) is not below g = {gravity}: \
                 it needs a non-positive thrust"
            ),
            Self::Singular { time } => {
                write!(
                    f,
                    "pitch reached ±90° or the state diverged at t = {time} s"
                )
            }
        }
    }
}

impl std::error::Error for QuadrotorError {}

// ---------------------------------------------------------------------------------------------
// Small linear algebra on fixed arrays
// ---------------------------------------------------------------------------------------------

/// `a v`.
pub(crate) fn mat_vec(a: &Mat3, v: &Vec3) -> Vec3 {
    [0, 1, 2].map(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

/// `aᵀ v`, without forming the transpose.
pub(crate) fn mat_t_vec(a: &Mat3, v: &Vec3) -> Vec3 {
    [0, 1, 2].map(|j| a[0][j] * v[0] + a[1][j] * v[1] + a[2][j] * v[2])
}

/// `a × b`.
pub(crate) fn cross(a: &Vec3, b: &Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn mat34_vec(a: &[[f64; 4]; 3], v: &[f64; 4]) -> Vec3 {
    [0, 1, 2].map(|i| (0..4).map(|k| a[i][k] * v[k]).sum())
}

fn mat44_vec(a: &[[f64; 4]; 4], v: &[f64; 4]) -> [f64; 4] {
    [0, 1, 2, 3].map(|i| (0..4).map(|k| a[i][k] * v[k]).sum())
}

fn sub3(a: &Vec3, b: &Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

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

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

/// Physical parameters of the quadrotor model (SI units). The inertia tensor is taken diagonal,
/// as section 2.4 assumes.
///
/// `Default` is a nominal Parrot AR.Drone 2.0 with the indoor hull:
/// - `mass = 0.420` kg: Parrot's published weight with the indoor hull (380 g with the outdoor
///   hull), the value the report uses (fig 3, "from information available online").
/// - `gravity = 9.81` m/s², as in the report.
/// - `jxx = 2.237e-3`, `jyy = 2.985e-3`, `jzz = 4.803e-3` kg m² and `arm_length = 0.1785` m:
///   AR.Drone 2.0 values as given in Q. Li, "Grey-box system identification of a quadrotor
///   unmanned aerial vehicle", MSc thesis, TU Delft, 2014. These were quoted from memory and could
///   not be checked against the thesis when this module was written: treat them as nominal
///   magnitudes (they agree with a 0.42 kg, 0.35 m-span quadrotor) until checked.
/// - `torque_coefficient = 0.02` m: no AR.Drone-specific source was at hand; this is a typical
///   rotor-torque-to-thrust ratio for small fixed-pitch propellers (published values for small
///   quadrotors lie between about 0.01 and 0.04 m). It only enters the yaw channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QuadrotorParams {
    /// Mass `m` (kg).
    pub mass: f64,
    /// Gravitational acceleration `g` (m/s²).
    pub gravity: f64,
    /// Moment of inertia about `x_B` (kg m²).
    pub jxx: f64,
    /// Moment of inertia about `y_B` (kg m²).
    pub jyy: f64,
    /// Moment of inertia about `z_B` (kg m²).
    pub jzz: f64,
    /// `b`: distance from each rotor's centre of thrust to the centre of mass (m).
    pub arm_length: f64,
    /// `c`: rotor reaction torque per unit thrust, `n_i = c f_i` (m).
    pub torque_coefficient: f64,
}

impl Default for QuadrotorParams {
    fn default() -> Self {
        Self {
            mass: 0.420,
            gravity: 9.81,
            jxx: 2.237e-3,
            jyy: 2.985e-3,
            jzz: 4.803e-3,
            arm_length: 0.1785,
            torque_coefficient: 0.02,
        }
    }
}

impl QuadrotorParams {
    /// Refuses any parameter that is not a positive finite number.
    pub fn validate(&self) -> Result<(), QuadrotorError> {
        let named = [
            ("mass", self.mass),
            ("gravity", self.gravity),
            ("jxx", self.jxx),
            ("jyy", self.jyy),
            ("jzz", self.jzz),
            ("arm_length", self.arm_length),
            ("torque_coefficient", self.torque_coefficient),
        ];
        match named.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
            Some(&(name, value)) => Err(QuadrotorError::InvalidParameter { name, value }),
            None => Ok(()),
        }
    }

    /// The weight `m g` (N), the hover thrust. Always computed as `mass * gravity` so that the
    /// hover input cancels gravity exactly in [`dynamics`].
    pub fn weight(&self) -> f64 {
        self.mass * self.gravity
    }

    fn inertia(&self) -> Vec3 {
        [self.jxx, self.jyy, self.jzz]
    }
}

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

// ---------------------------------------------------------------------------------------------
// Nonlinear state models (section 2.4)
// ---------------------------------------------------------------------------------------------

fn block(x: &[f64; 12], offset: usize) -> Vec3 {
    [x[offset], x[offset + 1], x[offset + 2]]
}

fn set_block(x: &mut [f64; 12], offset: usize, v: Vec3) {
    x[offset..offset + 3].copy_from_slice(&v);
}

/// Rotational dynamics shared by both models: `ω̇ = -J⁻¹ S(ω) J ω + J⁻¹ n`, J diagonal.
fn angular_acceleration(params: &QuadrotorParams, omega: &Vec3, n: &Vec3) -> Vec3 {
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
fn body_force_from_total(params: &QuadrotorParams, lambda: Vec3, thrust: f64) -> Vec3 {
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

// ---------------------------------------------------------------------------------------------
// Integration
// ---------------------------------------------------------------------------------------------

/// A simulated trajectory: `states[k]` is the state at `times[k]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Sample times (s), from 0.
    pub times: Vec<f64>,
    /// States at `times`, in the ordering of the model simulated.
    pub states: Vec<[f64; 12]>,
}

fn rk4_step(f: &impl Fn(&[f64; 12]) -> [f64; 12], x: &[f64; 12], h: f64) -> [f64; 12] {
    let shifted = |k: &[f64; 12], a: f64| -> [f64; 12] {
        let mut y = *x;
        y.iter_mut().zip(k).for_each(|(yi, ki)| *yi += a * ki);
        y
    };
    let k1 = f(x);
    let k2 = f(&shifted(&k1, h / 2.0));
    let k3 = f(&shifted(&k2, h / 2.0));
    let k4 = f(&shifted(&k3, h));
    let mut y = *x;
    for i in 0..12 {
        y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    y
}

/// The state is usable for Euler angles: finite, with the pitch inside `]-π/2, π/2[`.
fn state_is_regular(x: &[f64; 12]) -> bool {
    all_finite(x) && x[ATTITUDE + 1].abs() < FRAC_PI_2
}

/// Classic fixed-step RK4 over the given step end times, the input held over each step.
fn integrate(
    model: impl Fn(&[f64; 12], &[f64; 4]) -> [f64; 12],
    x0: &[f64; 12],
    step_ends: &[f64],
    input_at: impl Fn(usize, f64) -> [f64; 4],
) -> Result<Trajectory, QuadrotorError> {
    if !all_finite(x0) {
        return Err(QuadrotorError::NonFinite {
            what: "initial state",
        });
    }
    if !state_is_regular(x0) {
        return Err(QuadrotorError::Singular { time: 0.0 });
    }
    let mut times = Vec::with_capacity(step_ends.len() + 1);
    let mut states = Vec::with_capacity(step_ends.len() + 1);
    let (mut t, mut x) = (0.0, *x0);
    times.push(t);
    states.push(x);
    for (k, &t_next) in step_ends.iter().enumerate() {
        let u = input_at(k, t);
        if !all_finite(&u) {
            return Err(QuadrotorError::NonFinite { what: "input" });
        }
        x = rk4_step(&|y: &[f64; 12]| model(y, &u), &x, t_next - t);
        if !state_is_regular(&x) {
            return Err(QuadrotorError::Singular { time: t_next });
        }
        t = t_next;
        times.push(t);
        states.push(x);
    }
    Ok(Trajectory { times, states })
}

fn check_step(what: &'static str, value: f64) -> Result<(), QuadrotorError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(QuadrotorError::InvalidStep { what, value })
    }
}

/// Step end times `dt, 2 dt, ...` up to `t_end`, the last step shortened to land on `t_end`.
fn step_ends(t_end: f64, dt: f64) -> Result<Vec<f64>, QuadrotorError> {
    check_step("dt", dt)?;
    if !(t_end.is_finite() && t_end >= 0.0) {
        return Err(QuadrotorError::InvalidStep {
            what: "t_end",
            value: t_end,
        });
    }
    let ratio = t_end / dt;
    // A t_end that is a whole number of steps up to rounding must not get a sliver of a step.
    let steps = if (ratio - ratio.round()).abs() <= 1e-9 * ratio.max(1.0) {
        ratio.round()
    } else {
        ratio.ceil()
    };
    if steps > MAX_STEPS as f64 {
        return Err(QuadrotorError::TooManySteps { steps });
    }
    let n = steps as usize;
    Ok((1..=n)
        .map(|k| if k == n { t_end } else { k as f64 * dt })
        .collect())
}

fn sample_ends(n: usize, dt: f64) -> Result<Vec<f64>, QuadrotorError> {
    check_step("dt", dt)?;
    if n > MAX_STEPS {
        return Err(QuadrotorError::TooManySteps { steps: n as f64 });
    }
    Ok((1..=n).map(|k| k as f64 * dt).collect())
}

/// Simulates `ẋ = g(x, u)` ([`dynamics`]) from `x0` over `[0, t_end]` with classic RK4 and a
/// fixed step `dt` (the last step shortened to end on `t_end`). The input `inputs(t_k)` is
/// sampled at the start of each step and held over it (zero-order hold).
pub fn simulate(
    params: &QuadrotorParams,
    x0: &[f64; 12],
    inputs: impl Fn(f64) -> [f64; 4],
    t_end: f64,
    dt: f64,
) -> Result<Trajectory, QuadrotorError> {
    params.validate()?;
    let ends = step_ends(t_end, dt)?;
    integrate(|x, u| dynamics(params, x, u), x0, &ends, |_, t| inputs(t))
}

/// Simulates `ẋ = g(x, u)` with input samples `inputs[k]` held over `[k dt, (k+1) dt)`; the
/// trajectory has `inputs.len() + 1` states.
pub fn simulate_samples(
    params: &QuadrotorParams,
    x0: &[f64; 12],
    inputs: &[[f64; 4]],
    dt: f64,
) -> Result<Trajectory, QuadrotorError> {
    params.validate()?;
    let ends = sample_ends(inputs.len(), dt)?;
    integrate(|x, u| dynamics(params, x, u), x0, &ends, |k, _| inputs[k])
}

/// As [`simulate`], for the inertial-frame model `ẋ1 = g1(x1, u)` ([`dynamics_inertial`]).
pub fn simulate_inertial(
    params: &QuadrotorParams,
    x1_0: &[f64; 12],
    inputs: impl Fn(f64) -> [f64; 4],
    t_end: f64,
    dt: f64,
) -> Result<Trajectory, QuadrotorError> {
    params.validate()?;
    let ends = step_ends(t_end, dt)?;
    integrate(
        |x, u| dynamics_inertial(params, x, u),
        x1_0,
        &ends,
        |_, t| inputs(t),
    )
}

/// As [`simulate_samples`], for the inertial-frame model `ẋ1 = g1(x1, u)`.
pub fn simulate_inertial_samples(
    params: &QuadrotorParams,
    x1_0: &[f64; 12],
    inputs: &[[f64; 4]],
    dt: f64,
) -> Result<Trajectory, QuadrotorError> {
    params.validate()?;
    let ends = sample_ends(inputs.len(), dt)?;
    integrate(
        |x, u| dynamics_inertial(params, x, u),
        x1_0,
        &ends,
        |k, _| inputs[k],
    )
}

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

fn central_difference(step: f64, f: impl Fn(f64) -> [f64; 12]) -> [f64; 12] {
    let (plus, minus) = (f(step), f(-step));
    std::array::from_fn(|i| (plus[i] - minus[i]) / (2.0 * step))
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = f64::EPSILON;

    fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
    }

    fn transpose(a: &Mat3) -> Mat3 {
        std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]))
    }

    fn det(a: &Mat3) -> f64 {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    }

    fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    fn flat3(m: &Mat3) -> Vec<f64> {
        m.iter().flatten().copied().collect()
    }

    /// Deterministic "random-ish" attitudes spread over the allowed range, pitch inside ±90°.
    fn sample_attitudes() -> Vec<Vec3> {
        (0..25)
            .map(|k| {
                let t = k as f64;
                [
                    (1.3 * t + 0.2).sin() * 3.0,
                    (0.7 * t + 0.5).sin() * 1.5,
                    (2.9 * t - 0.4).cos() * 3.1,
                ]
            })
            .collect()
    }

    fn identity() -> Mat3 {
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    }

    // Products of a few rounded sines and cosines: a few ulps of error, so 1e-14 is ample.
    const ROTATION_TOL: f64 = 1e-14;

    #[test]
    fn rotation_is_orthonormal_with_unit_determinant_for_several_angles() {
        for lambda in sample_attitudes() {
            let r = rotation(lambda);
            let rtr = mat_mul(&transpose(&r), &r);
            assert!(max_abs_diff(&flat3(&rtr), &flat3(&identity())) < ROTATION_TOL);
            assert!((det(&r) - 1.0).abs() < ROTATION_TOL, "det {}", det(&r));
        }
    }

    #[test]
    fn rotation_equals_the_product_rz_ry_rx() {
        for [phi, theta, psi] in sample_attitudes() {
            let product = mat_mul(&rot_z(psi), &mat_mul(&rot_y(theta), &rot_x(phi)));
            let r = rotation([phi, theta, psi]);
            assert!(max_abs_diff(&flat3(&r), &flat3(&product)) < ROTATION_TOL);
        }
    }

    #[test]
    fn the_printed_eq_2_is_not_a_rotation_which_confirms_the_typos() {
        let (phi, theta, psi): (f64, f64, f64) = (0.3, -0.4, 0.9);
        let (sf, cf, st, ct, sp, cp) = (
            phi.sin(),
            phi.cos(),
            theta.sin(),
            theta.cos(),
            psi.sin(),
            psi.cos(),
        );
        let printed = [
            [ct * cp, sf * st * cp - ct * sp, cf * st * cp + st * sp],
            [ct * sp, sf * st * sp + ct * cp, cf * st * sp - sf * cp],
            [-st, sf * ct, cf * ct],
        ];
        assert!((det(&printed) - 1.0).abs() > 1e-3);
    }

    #[test]
    fn euler_rate_matrix_is_identity_at_zero_roll_and_pitch_for_any_yaw() {
        for psi in [0.0, 0.8, -2.5] {
            let q = euler_rate_matrix([0.0, 0.0, psi]);
            assert_eq!(q, identity());
        }
    }

    #[test]
    fn euler_rates_from_q_reproduce_r_dot_equals_r_times_s_of_omega() {
        // Central difference of R along λ̇ = Q ω; O(h²) truncation with h = 1e-5 is ~1e-10 and
        // rounding ~ε/h ~ 1e-11, so 1e-8 leaves a wide margin.
        let h = 1e-5;
        let omega = [0.3, -0.7, 0.45];
        for lambda in sample_attitudes() {
            let rate = mat_vec(&euler_rate_matrix(lambda), &omega);
            let at = |s: f64| rotation([0, 1, 2].map(|i| lambda[i] + s * rate[i]));
            let (rp, rm) = (at(h), at(-h));
            let r_dot: Vec<f64> = flat3(&rp)
                .iter()
                .zip(flat3(&rm))
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect();
            let expected = mat_mul(&rotation(lambda), &skew(omega));
            assert!(max_abs_diff(&r_dot, &flat3(&expected)) < 1e-8);
        }
    }

    #[test]
    fn skew_gives_the_cross_product_and_is_antisymmetric() {
        let (a, b) = ([0.3, -1.2, 2.5], [-0.7, 0.4, 1.9]);
        let sab = mat_vec(&skew(a), &b);
        let expected = [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ];
        // Same products summed in another order: at most an ulp or two of O(1) values.
        assert!(max_abs_diff(&sab, &expected) < 8.0 * EPS);
        let s = skew(a);
        let minus_st = transpose(&s).map(|row| row.map(|v| -v));
        assert_eq!(s, minus_st);
    }

    fn mat44_mul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
        std::array::from_fn(|i| std::array::from_fn(|j| (0..4).map(|k| a[i][k] * b[k][j]).sum()))
    }

    #[test]
    fn mixer_times_its_printed_inverse_is_the_identity_both_ways() {
        // Each entry is a sum of four products of O(1) terms; relative error a few ε, so 1e-12.
        for (b, c) in [(0.1785, 0.02), (1.0, 1.0), (0.05, 0.3), (2.0, 1e-3)] {
            let (l, l_inv) = (mixer(b, c), mixer_inverse(b, c).expect("valid b, c"));
            for prod in [mat44_mul(&l, &l_inv), mat44_mul(&l_inv, &l)] {
                for (i, row) in prod.iter().enumerate() {
                    for (j, v) in row.iter().enumerate() {
                        let expected = if i == j { 1.0 } else { 0.0 };
                        assert!((v - expected).abs() < 1e-12, "b={b} c={c} ({i},{j}) = {v}");
                    }
                }
            }
        }
    }

    #[test]
    fn moment_matrix_p_equals_rows_two_to_four_of_the_mixer() {
        let p = QuadrotorParams::default();
        let f_t = [1.1, 0.9, 1.3, 0.7];
        let u = input_from_thrusts(&p, f_t);
        let n = body_moment(&p, f_t);
        assert_eq!([u[1], u[2], u[3]], n);
        assert_eq!(u[0], f_t.iter().sum::<f64>());
    }

    #[test]
    fn thrusts_from_input_inverts_input_from_thrusts() {
        let p = QuadrotorParams::default();
        let u = [4.2, 0.01, -0.02, 0.003];
        let f_t = thrusts_from_input(&p, u).expect("valid parameters");
        // Entries of u/b and u/c reach ~1; relative 1e-12 on O(1) values.
        assert!(max_abs_diff(&input_from_thrusts(&p, f_t), &u) < 1e-12);
    }

    #[test]
    fn body_force_at_level_attitude_is_weight_minus_total_thrust() {
        let p = QuadrotorParams::default();
        let f_t = [1.0, 1.1, 0.9, 1.2];
        let f = body_force(&p, [0.0, 0.0, 1.2], f_t);
        assert_eq!(f[0], 0.0);
        assert_eq!(f[1], 0.0);
        assert!((f[2] - (p.weight() - 4.2)).abs() < 1e-14);
    }

    #[test]
    fn body_prime_force_and_moment_are_rz45_times_the_body_ones() {
        // Eq 9 turns only gravity; this checks that equals turning the whole force.
        let p = QuadrotorParams::default();
        let (lambda, f_t) = ([0.2, -0.3, 1.0], [1.0, 1.1, 0.9, 1.2]);
        let whole = mat_vec(&RZ_45, &body_force(&p, lambda, f_t));
        assert!(max_abs_diff(&body_prime_force(&p, lambda, f_t), &whole) < 1e-14);
        let moment = mat_vec(&RZ_45, &body_moment(&p, f_t));
        assert_eq!(body_prime_moment(&p, f_t), moment);
    }

    #[test]
    fn validate_refuses_non_positive_or_non_finite_parameters() {
        assert_eq!(QuadrotorParams::default().validate(), Ok(()));
        let bad = [0.0, -1.0, f64::NAN, f64::INFINITY];
        for value in bad {
            for k in 0..7 {
                let mut p = QuadrotorParams::default();
                let field = match k {
                    0 => &mut p.mass,
                    1 => &mut p.gravity,
                    2 => &mut p.jxx,
                    3 => &mut p.jyy,
                    4 => &mut p.jzz,
                    5 => &mut p.arm_length,
                    _ => &mut p.torque_coefficient,
                };
                *field = value;
                assert!(matches!(
                    p.validate(),
                    Err(QuadrotorError::InvalidParameter { .. })
                ));
            }
        }
    }

    #[test]
    fn mixer_inverse_refuses_a_zero_arm_or_torque_coefficient() {
        assert!(mixer_inverse(0.0, 0.02).is_err());
        assert!(mixer_inverse(0.18, 0.0).is_err());
        assert!(mixer_inverse(f64::NAN, 0.02).is_err());
    }

    #[test]
    fn hover_trim_is_the_weight_with_zero_roll_and_pitch() {
        let p = QuadrotorParams::default();
        for yaw in [0.0, 0.7, -2.0] {
            let t = trim(&p, [0.0; 3], yaw).expect("hover is feasible");
            assert_eq!(t.thrust, p.weight());
            assert_eq!((t.roll, t.pitch), (0.0, 0.0));
        }
        let (_, u0) = hover(&p, [1.0, 2.0, -3.0], 0.4);
        assert_eq!(u0, [p.weight(), 0.0, 0.0, 0.0]);
    }

    #[test]
    fn hover_state_holds_the_position_in_body_axes_with_the_transpose_of_rz() {
        let p = QuadrotorParams::default();
        let p0 = [1.0, 2.0, -3.0];
        let (x0, _) = hover(&p, p0, 0.9);
        assert!(max_abs_diff(&inertial_state(&x0)[0..3], &p0) < 1e-14);
        let printed = mat_vec(&rot_z(0.9), &p0);
        assert!(
            max_abs_diff(&x0[0..3], &printed) > 0.1,
            "eq 20's Rz(ψ0) p0 would differ"
        );
    }

    #[test]
    fn trim_reproduces_the_commanded_acceleration_through_eq_12() {
        // Residual of eq 12 with the trimmed T, φ, θ. Terms are O(g) ~ 10 and pass through a
        // few trigonometric functions: a few ulps of 10, so 1e-12 is generous.
        let p = QuadrotorParams::default();
        let accels = [
            [1.0, 0.0, 0.0],
            [0.0, -2.0, 0.0],
            [3.0, 4.0, -5.0],
            [-2.5, 1.5, 4.0],
            [8.0, -6.0, 9.0],
        ];
        for accel in accels {
            for yaw in [0.0, 0.6, -1.9, 3.0] {
                let t = trim(&p, accel, yaw).expect("z̈ < g is feasible");
                let r = rotation([t.roll, t.pitch, yaw]);
                let pdd = [0, 1, 2]
                    .map(|i| (if i == 2 { p.gravity } else { 0.0 }) - t.thrust / p.mass * r[i][2]);
                assert!(
                    max_abs_diff(&pdd, &accel) < 1e-12,
                    "{accel:?} yaw {yaw}: {pdd:?}"
                );
                let needed = sub3(&[0.0, 0.0, p.gravity], &accel);
                let norm = needed.iter().map(|v| v * v).sum::<f64>().sqrt();
                assert!((t.thrust - p.mass * norm).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn trim_refuses_a_downward_acceleration_of_g_or_more() {
        let p = QuadrotorParams::default();
        for z_dd in [p.gravity, p.gravity + 1.0] {
            assert!(matches!(
                trim(&p, [0.5, 0.0, z_dd], 0.0),
                Err(QuadrotorError::InfeasibleTrim { .. })
            ));
        }
        assert!(trim(&p, [f64::NAN, 0.0, 0.0], 0.0).is_err());
    }

    fn hover_points() -> Vec<(Vec3, f64)> {
        vec![
            ([0.0; 3], 0.0),
            ([0.0; 3], 1.1),
            ([1.5, -2.0, -3.0], 0.0),
            ([1.5, -2.0, -3.0], -2.3),
        ]
    }

    #[test]
    fn both_dynamics_are_exactly_zero_at_hover() {
        let p = QuadrotorParams::default();
        for (p0, psi0) in hover_points() {
            let (x0, u0) = hover(&p, p0, psi0);
            assert_eq!(dynamics(&p, &x0, &u0), [0.0; 12]);
            assert_eq!(dynamics_inertial(&p, &inertial_state(&x0), &u0), [0.0; 12]);
        }
    }

    // Central differences with h = 1e-6: truncation O(h²)|g'''| ~ 1e-12 · g ~ 1e-11 and
    // rounding O(ε|g|/h) ~ 2e-16 · 10 / 1e-6 ~ 2e-9, so 1e-6 is a safe bound that still catches
    // any wrong entry (the smallest non-zero entry, 1/m ~ 2.4, is far larger).
    const JACOBIAN_TOL: f64 = 1e-6;

    fn assert_linearizations_close(num: &Linearization, ana: &Linearization) {
        for i in 0..12 {
            assert!(
                max_abs_diff(&num.a[i], &ana.a[i]) < JACOBIAN_TOL,
                "A row {i}"
            );
            assert!(
                max_abs_diff(&num.b[i], &ana.b[i]) < JACOBIAN_TOL,
                "B row {i}"
            );
        }
    }

    #[test]
    fn numerical_jacobian_matches_the_report_a_and_b_at_hover_at_the_origin() {
        let p = QuadrotorParams::default();
        let report = linearize_analytic(&p).expect("valid parameters");
        for psi0 in [0.0, 1.1, -2.3] {
            let (x0, u0) = hover(&p, [0.0; 3], psi0);
            let num = linearize_numerical(&p, &x0, &u0, 1e-6).expect("valid point");
            assert_linearizations_close(&num, &report);
        }
    }

    #[test]
    fn away_from_the_origin_the_jacobian_gains_the_skew_of_the_body_position() {
        let p = QuadrotorParams::default();
        let report = linearize_analytic(&p).expect("valid parameters");
        for (p0, psi0) in hover_points() {
            let (x0, u0) = hover(&p, p0, psi0);
            let num = linearize_numerical(&p, &x0, &u0, 1e-6).expect("valid point");
            let ana = linearize_analytic_at(&p, p0, psi0).expect("valid point");
            assert_linearizations_close(&num, &ana);
            let sp = skew([x0[0], x0[1], x0[2]]);
            for (i, sp_row) in sp.iter().enumerate() {
                for (j, sp_ij) in sp_row.iter().enumerate() {
                    let extra = num.a[POSITION + i][RATES + j] - report.a[POSITION + i][RATES + j];
                    assert!((extra - sp_ij).abs() < JACOBIAN_TOL);
                }
            }
        }
    }

    #[test]
    fn the_linear_model_encodes_the_transfer_function_chains_of_eq_37() {
        let p = QuadrotorParams::default();
        let lin = linearize_analytic(&p).expect("valid parameters");
        let (x, u, z, w) = (0, 3, 2, 5);
        let (y, v, phi, theta, pq, qq) = (1, 4, 6, 7, 9, 10);
        // G_x = X/U · U/Θ · Θ/Q · Q/N_y = (1/s)(-g/s)(1/s)(1/(Jyy s)).
        assert_eq!(lin.a[x][u], 1.0);
        assert_eq!(lin.a[u][theta], -p.gravity);
        assert_eq!(lin.a[theta][qq], 1.0);
        assert_eq!(lin.b[qq][2], 1.0 / p.jyy);
        // G_y = (1/s)(g/s)(1/s)(1/(Jxx s)); G_z = (1/s)(-1/(m s)).
        assert_eq!(
            lin.a[y][v] * lin.a[v][phi] * lin.a[phi][pq] * lin.b[pq][1],
            p.gravity / p.jxx
        );
        assert_eq!(lin.a[z][w] * lin.b[w][0], -1.0 / p.mass);
    }

    #[test]
    fn hover_with_the_hover_input_stays_at_hover_for_ten_seconds() {
        let p = QuadrotorParams::default();
        for (p0, psi0) in hover_points() {
            let (x0, u0) = hover(&p, p0, psi0);
            let traj = simulate(&p, &x0, |_| u0, 10.0, 0.01).expect("regular flight");
            assert_eq!(traj.times.len(), 1001);
            assert!((traj.times[1000] - 10.0).abs() < 1e-12);
            for x in &traj.states {
                assert!(max_abs_diff(x, &x0) < 1e-12);
            }
        }
    }

    #[test]
    fn a_thrust_step_raises_the_height_as_delta_t_t_squared_over_two_m() {
        // With no torque the attitude stays level, so the vertical channel is exactly linear:
        // constant acceleration ΔT/m, which RK4 integrates exactly. Only rounding remains
        // (~1e3 steps × ε × 0.05 m), hence 1e-12 m.
        let p = QuadrotorParams::default();
        let delta_t = 0.01 * p.weight();
        let (x0, u0) = hover(&p, [0.5, -1.0, -2.0], 0.8);
        let u = [u0[0] + delta_t, 0.0, 0.0, 0.0];
        let traj = simulate(&p, &x0, |_| u, 1.0, 1e-3).expect("regular flight");
        let h0 = height(&x0);
        for (t, x) in traj.times.iter().zip(&traj.states) {
            let expected = delta_t * t * t / (2.0 * p.mass);
            assert!((height(x) - h0 - expected).abs() < 1e-12, "t = {t}");
        }
    }

    /// Nonlinear response to a torque pulse of `amplitude` on input `channel` for `pulse` s.
    fn torque_pulse(channel: usize, amplitude: f64, pulse: f64, dt: f64, t_end: f64) -> Trajectory {
        let p = QuadrotorParams::default();
        let (x0, u0) = hover(&p, [0.0; 3], 0.0);
        let n_pulse = (pulse / dt).round() as usize;
        let inputs: Vec<[f64; 4]> = (0..(t_end / dt).round() as usize)
            .map(|k| {
                let mut u = u0;
                if k < n_pulse {
                    u[channel] = amplitude;
                }
                u
            })
            .collect();
        simulate_samples(&p, &x0, &inputs, dt).expect("small perturbation stays regular")
    }

    /// `gain/24 · (t⁴ - (t-τ)₊⁴)`: an s⁻⁴ chain driven by a unit pulse of length τ.
    fn s4_pulse_response(gain: f64, pulse: f64, t: f64) -> f64 {
        let late = (t - pulse).max(0.0);
        gain / 24.0 * (t.powi(4) - late.powi(4))
    }

    // The angles stay below ~7e-4 rad; the neglected terms are sin θ - θ ~ θ³/6, a relative
    // error ~θ²/6 < 1e-7. RK4 is exact on the quartic linear response, so 1e-6 relative holds.
    const SMALL_ANGLE_REL_TOL: f64 = 1e-6;

    #[test]
    fn a_small_pitch_torque_pulse_moves_x_along_the_minus_g_over_jyy_s4_chain() {
        let p = QuadrotorParams::default();
        let (amplitude, pulse) = (1e-5, 0.1);
        let traj = torque_pulse(2, amplitude, pulse, 1e-3, 2.0);
        let theta_max = traj
            .states
            .iter()
            .map(|x| x[ATTITUDE + 1].abs())
            .fold(0.0, f64::max);
        assert!(theta_max < 1e-3 && theta_max > 1e-4, "θ max {theta_max}");
        for (t, x) in traj
            .times
            .iter()
            .zip(&traj.states)
            .filter(|(t, _)| **t >= 0.2)
        {
            let linear = s4_pulse_response(-p.gravity * amplitude / p.jyy, pulse, *t);
            let x_nl = inertial_state(x)[0];
            assert!(
                (x_nl - linear).abs() <= SMALL_ANGLE_REL_TOL * linear.abs(),
                "t = {t}"
            );
        }
    }

    #[test]
    fn a_small_roll_torque_pulse_moves_y_along_the_g_over_jxx_s4_chain() {
        let p = QuadrotorParams::default();
        let (amplitude, pulse) = (1e-5, 0.1);
        let traj = torque_pulse(1, amplitude, pulse, 1e-3, 2.0);
        for (t, x) in traj
            .times
            .iter()
            .zip(&traj.states)
            .filter(|(t, _)| **t >= 0.2)
        {
            let linear = s4_pulse_response(p.gravity * amplitude / p.jxx, pulse, *t);
            let y_nl = inertial_state(x)[1];
            assert!(
                (y_nl - linear).abs() <= SMALL_ANGLE_REL_TOL * linear.abs(),
                "t = {t}"
            );
        }
    }

    #[test]
    fn body_and_inertial_models_describe_the_same_motion() {
        let p = QuadrotorParams::default();
        let x1_0 = [
            1.0, -2.0, -3.0, 0.5, -0.3, 0.2, 0.1, -0.2, 0.5, 0.3, -0.1, 0.2,
        ];
        let x0 = body_state(&x1_0);
        let w = p.weight();
        let inputs = move |t: f64| {
            [
                w * (1.0 + 0.1 * t.sin()),
                2e-3 * (3.0 * t).cos(),
                -1e-3 * t.sin(),
                5e-4,
            ]
        };
        let body = simulate(&p, &x0, inputs, 2.0, 1e-3).expect("regular flight");
        let inertial = simulate_inertial(&p, &x1_0, inputs, 2.0, 1e-3).expect("regular flight");
        // Both are RK4 with h = 1e-3 on the same motion in different coordinates: each has a
        // global error ~C h⁴ with C of order the state's 5th derivative (~1-10 here), i.e.
        // ~1e-11 m; 1e-8 m bounds their difference with margin.
        for (xb, x1) in body.states.iter().zip(&inertial.states) {
            assert!(max_abs_diff(&inertial_state(xb)[0..6], &x1[0..6]) < 1e-8);
            assert!(max_abs_diff(&xb[6..12], &x1[6..12]) < 1e-8);
        }
    }

    #[test]
    fn body_and_inertial_state_maps_are_inverse() {
        let x = [
            1.0, -2.0, -3.0, 0.5, -0.3, 0.2, 0.1, -0.2, 0.5, 0.3, -0.1, 0.2,
        ];
        assert!(max_abs_diff(&body_state(&inertial_state(&x)), &x) < 1e-14);
    }

    #[test]
    fn simulate_ends_exactly_on_t_end_when_it_is_not_a_whole_number_of_steps() {
        let p = QuadrotorParams::default();
        let (x0, u0) = hover(&p, [0.0; 3], 0.0);
        let traj = simulate(&p, &x0, |_| u0, 0.105, 0.01).expect("regular flight");
        assert_eq!(traj.times.len(), 12);
        assert_eq!(traj.times.last().copied(), Some(0.105));
    }

    #[test]
    fn simulate_refuses_bad_steps_and_parameters() {
        let p = QuadrotorParams::default();
        let (x0, u0) = hover(&p, [0.0; 3], 0.0);
        for dt in [0.0, -1.0, f64::NAN] {
            assert!(matches!(
                simulate(&p, &x0, |_| u0, 1.0, dt),
                Err(QuadrotorError::InvalidStep { .. })
            ));
        }
        assert!(matches!(
            simulate(&p, &x0, |_| u0, 1e9, 1e-3),
            Err(QuadrotorError::TooManySteps { .. })
        ));
        let bad = QuadrotorParams { mass: 0.0, ..p };
        assert!(simulate_samples(&bad, &x0, &[u0], 0.01).is_err());
        let nan_input = [f64::NAN, 0.0, 0.0, 0.0];
        assert!(matches!(
            simulate_samples(&p, &x0, &[nan_input], 0.01),
            Err(QuadrotorError::NonFinite { .. })
        ));
    }

    #[test]
    fn simulate_reports_the_pitch_singularity_instead_of_running_on() {
        let p = QuadrotorParams::default();
        let (x0, u0) = hover(&p, [0.0; 3], 0.0);
        let flip = [u0[0], 0.0, 0.05, 0.0];
        let result = simulate(&p, &x0, |_| flip, 5.0, 1e-3);
        assert!(
            matches!(result, Err(QuadrotorError::Singular { .. })),
            "{result:?}"
        );
    }
}
