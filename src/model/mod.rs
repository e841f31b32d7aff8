//! Linear models (transfer functions, state space, root locus, the Padé approximant of a delay)
//! and the quadrotor physics of the report's section 2.

pub mod height;
pub mod linear;
pub mod pade;
pub mod pitch;
pub mod poly;
pub mod quadrotor;
pub mod rlocus;
pub mod ss;
pub mod tf;

pub use pade::pade;
pub use ss::StateSpace;
pub use tf::{FrequencyResponse, TransferFunction};

/// What is wrong with a model or with the numbers it was built from.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("the denominator is zero")]
    ZeroDenominator,
    #[error("improper transfer function: numerator degree {num} exceeds denominator degree {den}")]
    Improper { num: usize, den: usize },
    #[error("non-finite value {value} in the {which}")]
    NonFinite { which: &'static str, value: f64 },
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    #[error("{name} must be {requirement}, got {value}")]
    InvalidParameter {
        name: &'static str,
        requirement: &'static str,
        value: f64,
    },
    #[error("systems with different delays ({left} s and {right} s) cannot be added")]
    DelayMismatch { left: f64, right: f64 },
    #[error(
        "a delay inside a feedback loop has no rational form; approximate it with pade() first"
    )]
    DelayInLoop,
}

/// Checks that a physical parameter is finite and strictly positive.
pub fn positive(name: &'static str, value: f64) -> Result<f64, ModelError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ModelError::InvalidParameter {
            name,
            requirement: "finite and > 0",
            value,
        })
    }
}
