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

mod dynamics;
mod forces;
/// Offset of `ᴮp` (or `p` in `x1`) in the state vector.
mod frames;
mod integrate;
mod linearize;
mod params;
mod trim;
pub use dynamics::*;
pub use forces::*;
pub use frames::*;
pub use integrate::*;
pub use linearize::*;
pub use params::*;
pub use trim::*;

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

#[cfg(test)]
mod tests;
