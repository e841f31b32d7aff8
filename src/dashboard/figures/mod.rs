//! The lab's figures for one model, drawn as SVG: the measured response with the simulation
//! over it (figure 8), Bode magnitude and phase with measured points (figures 10 and 13), the
//! pole-zero map (figure 9), the root locus over kp (figure 3), and a step response.

mod frequency;
mod plane;
mod residuals;
mod time;

pub use frequency::{bode, frequency_grid, FreqPoint};
pub use plane::{pole_zero, root_locus};
pub use residuals::correlations;
pub use time::{step, step_band, time_response};

use crate::plot::{Series, Style, PALETTE};

/// The identified model is blue, the theory vermillion and dashed, an input grey and dashed.
const MODEL: &str = PALETTE[0];
const THEORY: &str = PALETTE[1];
const INPUT: &str = PALETTE[6];

/// The unit of a signal the lab logs, by its usual column names.
pub fn unit_of(column: &str) -> Option<&'static str> {
    match column.to_ascii_lowercase().as_str() {
        "h" | "h_ref" | "href" | "height" | "z" => Some("m"),
        "theta" | "theta_ref" | "pitch" | "pitch_ref" | "phi" | "phi_ref" => Some("rad"),
        "vz" | "vz_ref" => Some("m/s"),
        _ => None,
    }
}

/// A column name with its unit, as an axis label.
pub fn labelled(column: &str) -> String {
    match unit_of(column) {
        Some(unit) => format!("{column} ({unit})"),
        None => column.to_string(),
    }
}

fn solid(name: &str, x: &[f64], y: &[f64], color: &'static str) -> Series {
    Series::line(name, x.to_vec(), y.to_vec()).color(color)
}

fn dashed(name: &str, x: &[f64], y: &[f64], color: &'static str) -> Series {
    solid(name, x, y, color).style(Style::Dashed)
}
