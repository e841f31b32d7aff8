//! Physical parameters of the AR.Drone and their documented defaults.

#[allow(unused_imports)]
use super::*;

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

    pub(super) fn inertia(&self) -> Vec3 {
        [self.jxx, self.jyy, self.jzz]
    }
}
