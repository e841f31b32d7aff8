//! A drone's cross-validation matrix: every stored model of it judged on every log of it
//! ([`crate::identify::validate`]), as `GET /api/drones/{drone}/validation` answers it and as
//! its page draws it, a table coloured by verdict.

use super::html::{page, percent, Html};
use crate::identify::{validate, ValidateOptions};
use crate::log::FlightLog;
use crate::store::{StoredLog, StoredModel};
use serde::Serialize;

/// The most models and logs a matrix takes (the newest of each): 20 × 20 validations of a few
/// milliseconds each.
pub const MAX_SIDE: usize = 20;

#[derive(Debug, Clone, Serialize)]
pub struct MatrixModel {
    pub id: i64,
    pub name: String,
    pub kind: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct MatrixLog {
    pub id: i64,
    pub name: String,
    pub kp: Option<f64>,
}

/// One model on one log: its fit % and verdicts, or why it could not run there.
#[derive(Debug, Clone, Serialize)]
pub struct MatrixCell {
    pub model_id: i64,
    pub log_id: i64,
    pub fit_percent: Option<f64>,
    pub whiteness: Option<bool>,
    pub cross_correlation: Option<bool>,
    pub pass: Option<bool>,
    pub verdict: Option<String>,
    pub error: Option<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct CrossValidation {
    pub drone: String,
    pub models: Vec<MatrixModel>,
    pub logs: Vec<MatrixLog>,
    /// One row per model, one cell per log, in the orders above.
    pub cells: Vec<Vec<MatrixCell>>,
    /// True when the drone has more models or logs than [`MAX_SIDE`] (the newest are kept).
    pub limited: bool,
}

/// Every model on every log; each log at its own kp and reference (its metadata).
pub fn matrix(
    drone: &str,
    mut models: Vec<StoredModel>,
    mut logs: Vec<(StoredLog, FlightLog)>,
) -> CrossValidation {
    let limited = models.len() > MAX_SIDE || logs.len() > MAX_SIDE;
    if models.len() > MAX_SIDE {
        models.drain(..models.len() - MAX_SIDE);
    }
    if logs.len() > MAX_SIDE {
        logs.drain(..logs.len() - MAX_SIDE);
    }
    let cells = models
        .iter()
        .map(|m| {
            logs.iter()
                .map(|(stored, log)| {
                    let opts = ValidateOptions {
                        kp: stored.meta.kp,
                        reference: stored.meta.reference.clone(),
                        ..Default::default()
                    };
                    let mut cell = MatrixCell {
                        model_id: m.id,
                        log_id: stored.id,
                        fit_percent: None,
                        whiteness: None,
                        cross_correlation: None,
                        pass: None,
                        verdict: None,
                        error: None,
                    };
                    match validate(&m.fit, log, &opts) {
                        Ok(v) => {
                            cell.fit_percent = Some(v.fit_percent).filter(|f| f.is_finite());
                            cell.whiteness = Some(v.whiteness.pass);
                            cell.cross_correlation = Some(v.cross_correlation.pass);
                            cell.pass = Some(v.pass);
                            cell.verdict = Some(v.verdict);
                        }
                        Err(e) => cell.error = Some(e.to_string()),
                    }
                    cell
                })
                .collect()
        })
        .collect();
    CrossValidation {
        drone: drone.to_string(),
        models: models
            .iter()
            .map(|m| MatrixModel {
                id: m.id,
                name: m.name.clone(),
                kind: m.kind().to_string(),
            })
            .collect(),
        logs: logs
            .iter()
            .map(|(s, _)| MatrixLog {
                id: s.id,
                name: s.name.clone(),
                kp: s.meta.kp,
            })
            .collect(),
        cells,
        limited,
    }
}

/// The page: models down, logs across, each cell its fit % coloured by the verdict.
pub fn render(m: &CrossValidation, token_required: bool) -> String {
    let mut h = Html::new();
    h.raw("<h1>Cross-validation of drone <span id=\"drone\">")
        .text(&m.drone)
        .raw("</span></h1>");
    h.raw("<p class=\"note\">Every model of the drone run on every log of it, each log at its own kp: the fit % of the simulation, ")
        .raw("coloured by the verdict of the residual tests (the Ljung-Box whiteness test and Haugh's input-residual ")
        .raw("cross-correlation test, both at 1 %). Green: both pass; amber: only the whiteness fails (the dynamics hold, the ")
        .raw("noise model does not carry to this log); red: the cross-correlation fails or the model explains nothing; grey: ")
        .raw("the model cannot run on this log (hover for why).</p>");
    if m.limited {
        h.raw("<p class=\"note\">The drone has more than ")
            .int(MAX_SIDE as i64)
            .raw(" models or logs: the newest are shown.</p>");
    }
    if m.models.is_empty() || m.logs.is_empty() {
        h.raw("<p id=\"empty\">No models or no logs of this drone yet.</p>");
        return page(&format!("cross-validation: {}", m.drone), token_required, h);
    }
    h.raw("<table id=\"validation-matrix\"><thead><tr><th>model \\ log</th>");
    for l in &m.logs {
        h.raw("<th>").text(&l.name);
        if let Some(kp) = l.kp {
            h.raw("<br>kp ").num(kp);
        }
        h.raw("</th>");
    }
    h.raw("</tr></thead><tbody>");
    for (model, row) in m.models.iter().zip(&m.cells) {
        h.raw("<tr><th><a href=\"/models/")
            .int(model.id)
            .raw("\">")
            .text(&model.name)
            .raw("</a> (")
            .text(&model.kind)
            .raw(")</th>");
        for c in row {
            let class = match (c.pass, c.cross_correlation, c.fit_percent) {
                (Some(true), _, _) => "cell pass",
                (Some(false), Some(true), Some(f)) if f > 0.0 => "cell noise-only",
                (Some(false), _, _) => "cell fail",
                _ => "cell none",
            };
            let title = c.verdict.as_deref().or(c.error.as_deref()).unwrap_or("");
            h.raw("<td class=\"")
                .raw(class)
                .raw("\" data-model=\"")
                .int(c.model_id)
                .raw("\" data-log=\"")
                .int(c.log_id)
                .raw("\" title=\"")
                .text(title)
                .raw("\">");
            if c.error.is_some() {
                h.raw("—");
            } else {
                h.text(&percent(c.fit_percent));
            }
            h.raw("</td>");
        }
        h.raw("</tr>");
    }
    h.raw("</tbody></table>");
    page(&format!("cross-validation: {}", m.drone), token_required, h)
}
