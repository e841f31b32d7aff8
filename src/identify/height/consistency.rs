//! Whether one set of physical parameters explains several flights: the per-flight loop
//! estimates set against each other, beside a joint fit that shares them.
//!
//! For each shared parameter θ (mass, kd, delay), with per-flight estimates θₑ and standard
//! errors sₑ from fits of each flight on its own (independent data), the weighted mean
//! θ̄ = Σ θₑ/sₑ² / Σ 1/sₑ² and χ² = Σ (θₑ − θ̄)²/sₑ², which under one common θ is χ² with
//! E − 1 degrees of freedom (Cochran's Q, the test of homogeneity of a meta-analysis). The flights
//! are `consistent` when no parameter's p-value falls below 0.01/k for the k parameters tested
//! (Bonferroni, so the whole verdict is at 1 %). The errors are the fits' own, whose coverage
//! over simulated flights is 92–99 % for the loop (README), so the test rejects a true common
//! value about as often as 1 %; the tests measure how often.

use super::super::stats::chi2_sf;
use super::super::Param;
use serde::{Deserialize, Serialize};

/// The level of the whole verdict.
pub const LEVEL: f64 = 0.01;

/// One flight fitted on its own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightEstimate {
    pub log: String,
    pub kp: f64,
    pub fit_percent: f64,
    /// The shared parameters as this flight alone gives them, with their 95 % intervals.
    pub params: Vec<Param>,
}

/// The homogeneity test of one shared parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SharedTest {
    pub parameter: String,
    /// The joint fit's value.
    pub joint: f64,
    /// The inverse-variance weighted mean of the per-flight estimates.
    pub weighted_mean: f64,
    pub chi2: f64,
    pub dof: usize,
    pub p_value: f64,
    /// p ≥ 0.01/k.
    pub consistent: bool,
}

/// What the flights say about sharing their physics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Consistency {
    /// The structure the flights were fitted with (`loop` or `loop_lag`).
    #[serde(default = "loop_structure")]
    pub structure: String,
    pub per_flight: Vec<FlightEstimate>,
    pub tests: Vec<SharedTest>,
    pub consistent: bool,
    /// The verdict in words.
    pub summary: String,
    /// When the loop's flights disagree: the richer structure fitted jointly to the same
    /// flights, with its AIC and its own consistency beside the loop's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub richer: Option<Box<Richer>>,
}

fn loop_structure() -> String {
    "loop".into()
}

/// A richer physical structure set beside the loop whose flights disagree.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Richer {
    pub structure: String,
    pub aic: f64,
    /// Its AIC minus the loop's (negative: the data prefer it).
    pub delta_aic: f64,
    pub fit_percent: f64,
    /// Its physical parameters (mass, kd, delay, lag) with their 95 % intervals.
    pub params: Vec<Param>,
    /// Its flights, each fitted on its own with it, tested as the loop's are.
    pub consistency: Consistency,
    /// Whether the data support it over the loop: an AIC lower by more than
    /// [`super::LOOP_MARGIN_AIC`] and consistent flights.
    pub supported: bool,
    /// The verdict in words.
    pub summary: String,
}

impl Richer {
    /// The richer structure's verdict beside the loop's, in words.
    pub fn verdict(structure: &str, delta_aic: f64, consistency: &Consistency) -> (bool, String) {
        let margin = super::LOOP_MARGIN_AIC;
        let better = delta_aic < -margin;
        let supported = better && consistency.consistent;
        let aic = if delta_aic < 0.0 {
            format!("lowers the AIC by {:.1}", -delta_aic)
        } else {
            format!("raises the AIC by {delta_aic:.1}")
        };
        let text = match (better, consistency.consistent) {
            (true, true) => format!(
                "{structure} {aic} and its flights are consistent: the data support it over the loop"
            ),
            (true, false) => format!(
                "{structure} {aic} but its flights still disagree ({}): neither structure explains every flight",
                consistency.summary
            ),
            (false, true) => format!(
                "{structure} {aic} (not by more than {margin}) although its flights are consistent: the data do not choose between them"
            ),
            (false, false) => format!(
                "{structure} {aic} (not by more than {margin}) and its flights disagree too: it does not explain them either"
            ),
        };
        (supported, text)
    }
}

/// The tests of the parameters `names` over `flights` (fitted with `structure`), against the
/// joint values `joint`.
pub fn assess(
    structure: &str,
    flights: Vec<FlightEstimate>,
    names: &[&str],
    joint: &[f64],
) -> Consistency {
    let k = names.len().max(1) as f64;
    let mut tests = Vec::new();
    for (name, &joint_value) in names.iter().zip(joint) {
        let pairs: Vec<(f64, f64)> = flights
            .iter()
            .filter_map(|f| f.params.iter().find(|p| p.name == *name))
            .map(|p| (p.value, p.std_error))
            .filter(|(v, s)| v.is_finite() && s.is_finite() && *s > 0.0)
            .collect();
        if pairs.len() < 2 {
            continue;
        }
        let wsum: f64 = pairs.iter().map(|(_, s)| 1.0 / (s * s)).sum();
        let mean = pairs.iter().map(|(v, s)| v / (s * s)).sum::<f64>() / wsum;
        let chi2: f64 = pairs.iter().map(|(v, s)| ((v - mean) / s).powi(2)).sum();
        let dof = pairs.len() - 1;
        let p = chi2_sf(chi2, dof);
        tests.push(SharedTest {
            parameter: name.to_string(),
            joint: joint_value,
            weighted_mean: mean,
            chi2,
            dof,
            p_value: p,
            consistent: p >= LEVEL / k,
        });
    }
    let consistent = !tests.is_empty() && tests.iter().all(|t| t.consistent);
    let summary = summary(&flights, &tests, consistent);
    Consistency {
        structure: structure.to_string(),
        per_flight: flights,
        tests,
        consistent,
        summary,
        richer: None,
    }
}

fn summary(flights: &[FlightEstimate], tests: &[SharedTest], consistent: bool) -> String {
    if tests.is_empty() {
        return "no parameter could be tested: fewer than two flights gave it a finite interval"
            .into();
    }
    if consistent {
        return format!(
            "consistent: one value of each of {} explains all {} flights (every p >= {:.4})",
            tests
                .iter()
                .map(|t| t.parameter.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            flights.len(),
            LEVEL / tests.len() as f64
        );
    }
    let failing: Vec<String> = tests
        .iter()
        .filter(|t| !t.consistent)
        .map(|t| {
            let values: Vec<String> = flights
                .iter()
                .filter_map(|f| {
                    let p = f.params.iter().find(|p| p.name == t.parameter)?;
                    Some(format!("{:.3} at kp {}", p.value, f.kp))
                })
                .collect();
            format!(
                "{} differs between flights ({}; chi2 = {:.1} on {} dof, p = {:.1e})",
                t.parameter,
                values.join(", "),
                t.chi2,
                t.dof,
                t.p_value
            )
        })
        .collect();
    format!(
        "not consistent: {}. The joint fit's shared value is then an average the flights do not agree on, and the loop as modelled is not the whole story: look for what changes with kp",
        failing.join("; ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flight(kp: f64, m: f64, se: f64) -> FlightEstimate {
        FlightEstimate {
            log: format!("kp{kp}"),
            kp,
            fit_percent: 95.0,
            params: vec![Param::new("mass_kg", m, se, 1.96)],
        }
    }

    #[test]
    fn cochrans_q_by_hand() {
        // Three flights 0.40, 0.42, 0.44 with errors 0.01: mean 0.42, Q = 4 + 0 + 4 = 8 on 2
        // dof, p = e^(−4) = 0.0183 (χ²₂ has the closed form e^(−x/2)).
        let c = assess(
            "loop",
            vec![
                flight(1.0, 0.40, 0.01),
                flight(2.0, 0.42, 0.01),
                flight(3.0, 0.44, 0.01),
            ],
            &["mass_kg"],
            &[0.42],
        );
        let t = &c.tests[0];
        assert!((t.weighted_mean - 0.42).abs() < 1e-12);
        assert!((t.chi2 - 8.0).abs() < 1e-9);
        assert_eq!(t.dof, 2);
        assert!((t.p_value - (-4.0f64).exp()).abs() < 1e-12);
        assert!(c.consistent);
        // Twice the spread: Q = 32, p = e^(−16).
        let c = assess(
            "loop",
            vec![
                flight(1.0, 0.38, 0.01),
                flight(2.0, 0.42, 0.01),
                flight(3.0, 0.46, 0.01),
            ],
            &["mass_kg"],
            &[0.42],
        );
        assert!(!c.consistent);
        assert!(c.summary.contains("mass_kg differs"), "{}", c.summary);
    }
}
