//! What a stored model says in a few numbers: its key parameters by kind, its fitted
//! parameters with their intervals, the rational part of its system, and the theoretical model
//! the lab compares it with.

use crate::identify::fit::Named;
use crate::identify::Param;
use crate::model::TransferFunction;
use crate::store::StoredModel;

/// A named quantity with its unit, for tables.
#[derive(Debug, Clone, PartialEq)]
pub struct Quantity {
    pub key: String,
    pub label: String,
    pub value: f64,
    pub unit: &'static str,
}

/// How a parameter of the fits is written, and its unit.
pub fn describe(key: &str) -> (String, &'static str) {
    let (label, unit) = match key {
        "mass_kg" | "mass" => ("m (mass)", "kg"),
        "kd" => ("kd (speed gain)", "N·s/m"),
        "kp" => ("kp (height gain)", "(m/s)/m"),
        "delay_s" | "delay" => ("T (delay)", "s"),
        "wn" => ("ωn", "rad/s"),
        "zeta" => ("ζ", ""),
        "k" => ("k (gain)", ""),
        "a" => ("a (zero at −a)", "1/s"),
        "kp_over_m" => ("kp/m", "1/s²"),
        "kd_over_m" => ("kd/m", "1/s"),
        "residual_rms" => ("residual RMS", "output unit"),
        "lag_s" => ("τ (speed loop lag)", "s"),
        k if k.starts_with("h0[") => return (format!("{k} (rest height)"), "m"),
        // A joint loop's per-flight kd[e] and delay_s[e].
        k if k.starts_with("kd[") => {
            return (format!("{k} (speed gain, flight {})", flight(k)), "N·s/m")
        }
        k if k.starts_with("delay_s[") => {
            return (format!("T{} (delay, flight {})", &k[7..], flight(k)), "s")
        }
        k if k.starts_with("y0[") => return (format!("{k} (rest output)"), ""),
        other => return (other.to_string(), ""),
    };
    (label.to_string(), unit)
}

/// The flight number (from 1) of a per-flight name `name[e]`.
fn flight(key: &str) -> String {
    key.split('[')
        .nth(1)
        .and_then(|e| e.trim_end_matches(']').parse::<usize>().ok())
        .map_or("?".into(), |e| (e + 1).to_string())
}

/// A label without its explanation: `m` of `m (mass)`.
pub fn short(label: &str) -> &str {
    label.split(" (").next().unwrap_or(label)
}

fn quantity(key: &str, value: f64) -> Quantity {
    let (label, unit) = describe(key);
    Quantity {
        key: key.to_string(),
        label,
        value,
        unit,
    }
}

/// The parameters a fit estimated, with their 95 % intervals.
pub fn params(model: &StoredModel) -> &[Param] {
    model.fit.params()
}

/// The few numbers that tell models of a kind apart, for the models table.
pub fn key_params(model: &StoredModel) -> Vec<Quantity> {
    named(&model.fit.key_parameters())
}

/// Named quantities of the fit as table rows.
pub fn named(values: &[Named]) -> Vec<Quantity> {
    values.iter().map(|(k, v)| quantity(k, *v)).collect()
}

/// A theoretical model shown beside an identified one, and what it is.
#[derive(Debug, Clone)]
pub struct Theory {
    pub name: String,
    pub description: String,
    pub tf: TransferFunction,
    pub params: Vec<Quantity>,
}

/// The theory the fit is set against (see [`crate::identify::Fit::theory`]).
pub fn theory(model: &StoredModel) -> Option<Theory> {
    let t = model.fit.theory()?;
    Some(Theory {
        name: t.name.into(),
        description: t.description.into(),
        tf: t.tf,
        params: named(&t.params),
    })
}
