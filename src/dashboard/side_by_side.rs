//! Models side by side: their parameters with 95 % intervals, flagged where two models'
//! intervals do not overlap, and their step metrics, for `POST /api/compare` and its page.

use crate::simulate::{settling_horizon, step_info, step_response, time_grid};
use crate::store::StoredModel;
use serde::Serialize;

/// One model's value of a parameter, with its interval when the model estimated it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    pub value: f64,
    pub ci95: Option<[f64; 2]>,
}

/// One parameter across the models (in their order), and the pairs whose intervals are apart.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParameterRow {
    pub name: String,
    pub values: Vec<Option<Cell>>,
    /// Model ids whose 95 % intervals do not overlap, in pairs.
    pub disjoint: Vec<[i64; 2]>,
    /// Some pair's intervals do not overlap.
    pub changed: bool,
}

/// A model's unit step metrics (2 % settling band).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepMetrics {
    pub model_id: i64,
    pub rise_time: Option<f64>,
    pub settling_time: Option<f64>,
    pub overshoot_percent: Option<f64>,
}

/// Every parameter any model has, rest levels and initial states left out, in order of first
/// appearance.
pub fn parameter_rows(models: &[StoredModel]) -> Vec<ParameterRow> {
    let mut names: Vec<String> = Vec::new();
    let cells: Vec<Vec<(String, Cell)>> = models
        .iter()
        .map(|m| {
            let fitted: Vec<(String, Cell)> = m
                .fit
                .params()
                .iter()
                .filter(|p| !p.is_nuisance())
                .map(|p| {
                    let ci = Some(p.ci95).filter(|c| c.iter().all(|v| v.is_finite()));
                    (
                        p.name.clone(),
                        Cell {
                            value: p.value,
                            ci95: ci,
                        },
                    )
                })
                .collect();
            if !fitted.is_empty() {
                return fitted;
            }
            // A theoretical model: its defining quantities, exact.
            m.fit
                .key_parameters()
                .into_iter()
                .map(|(n, v)| {
                    (
                        n.to_string(),
                        Cell {
                            value: v,
                            ci95: None,
                        },
                    )
                })
                .collect()
        })
        .collect();
    for row in &cells {
        for (n, _) in row {
            if !names.contains(n) {
                names.push(n.clone());
            }
        }
    }
    names
        .into_iter()
        .map(|name| {
            let values: Vec<Option<Cell>> = cells
                .iter()
                .map(|row| row.iter().find(|(n, _)| *n == name).map(|(_, c)| c.clone()))
                .collect();
            let mut disjoint = Vec::new();
            for i in 0..models.len() {
                for j in i + 1..models.len() {
                    let (Some(Cell { ci95: Some(a), .. }), Some(Cell { ci95: Some(b), .. })) =
                        (&values[i], &values[j])
                    else {
                        continue;
                    };
                    if a[1] < b[0] || b[1] < a[0] {
                        disjoint.push([models[i].id, models[j].id]);
                    }
                }
            }
            ParameterRow {
                changed: !disjoint.is_empty(),
                name,
                values,
                disjoint,
            }
        })
        .collect()
}

/// The unit step metrics of each model, over [`settling_horizon`].
pub fn step_metrics(models: &[StoredModel]) -> Vec<StepMetrics> {
    models
        .iter()
        .map(|m| {
            let tf = &m.tf;
            let t_end = settling_horizon(tf);
            let t = time_grid(t_end, t_end / 2000.0);
            let steady = Some(tf.dc_gain()).filter(|g| g.is_finite());
            let info = step_response(tf, &t)
                .ok()
                .and_then(|r| step_info(&r.time, &r.output, steady, 0.02));
            StepMetrics {
                model_id: m.id,
                rise_time: info.as_ref().and_then(|i| i.rise_time),
                settling_time: info.as_ref().and_then(|i| i.settling_time),
                overshoot_percent: info.map(|i| i.overshoot_percent),
            }
        })
        .collect()
}
