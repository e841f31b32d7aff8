//! The comparison page: several models' responses to one log's input on one plot, each with
//! its fit % on the log's output (the selection is the handler's, see `http::dashboard`).

use super::figures::labelled;
use super::html::{page, percent, Html};
use super::html::{path_segment, sig};
use super::side_by_side::{parameter_rows, step_metrics, ParameterRow, StepMetrics};
use crate::identify::experiment::{Selection, Signals};
use crate::identify::stats::fit_percent_measured;
use crate::log::{FlightLog, LogError};
use crate::plot::{Axis, Plot, Series, Style, MEASURED, PALETTE};
use crate::simulate::from_rest;
use crate::store::{StoredLog, StoredModel};

/// One model's response on the log and how well it fits.
struct Response {
    model: StoredModel,
    output: Result<Vec<f64>, String>,
    fit: Option<f64>,
}

/// Simulates every model from rest on the log's input and renders the page.
pub fn render(
    log: &StoredLog,
    flight: &FlightLog,
    models: Vec<StoredModel>,
    cols: &Selection,
    changed_only: bool,
    token_required: bool,
) -> Result<String, LogError> {
    let s = cols.signals(flight)?;
    let rows = parameter_rows(&models);
    let metrics = step_metrics(&models);
    // An empty window leaves every model unsimulated, each row saying why.
    let y0 = s.output.first().copied().unwrap_or(0.0);
    let responses: Vec<Response> = models
        .into_iter()
        .map(|model| {
            let output = from_rest(&model.tf, &s.time, &s.input, y0).map_err(|e| e.to_string());
            let fit = output
                .as_ref()
                .ok()
                .map(|y| fit_percent_measured(&s.output, y));
            Response { model, output, fit }
        })
        .collect();
    let title = format!("Models on {}", log.name);
    let mut body = Html::new();
    body.raw("<h1>Compare models on log ")
        .int(log.id)
        .raw(": ")
        .text(&log.name)
        .raw("</h1>");
    body.raw("<p>Each model simulated from rest at the first sample's levels on ")
        .text(&cols.input.to_string());
    body.raw(", against the measured ").text(&cols.output);
    if let Some([a, b]) = cols.window {
        body.raw(" from ").num(a).raw(" s to ").num(b).raw(" s");
    }
    body.raw(
        ". Fit % as MATLAB's compare, over every plotted sample.</p><figure class=\"fig wide\">",
    );
    body.svg(&plot(&title, cols, &s, &responses).to_svg())
        .raw("</figure>");
    table(&mut body, &responses);
    let query = page_query(log.id, cols, &responses);
    parameters(&mut body, &responses, &rows, &query, changed_only);
    metrics_table(&mut body, &responses, &metrics);
    Ok(page(&title, token_required, body))
}

fn plot(title: &str, cols: &Selection, s: &Signals, responses: &[Response]) -> Plot {
    let axes = (
        Axis::linear("time (s)"),
        Axis::linear(&labelled(&cols.output)),
    );
    let input = Series::line(
        &format!("input {}", cols.input),
        s.time.clone(),
        s.input.clone(),
    );
    let measured = Series::line(
        &format!("measured {}", cols.output),
        s.time.clone(),
        s.output.clone(),
    );
    let mut plot = Plot::new("compare", title, axes.0, axes.1)
        .size(1100.0, 440.0)
        .with(input.color(PALETTE[6]).style(Style::Dashed))
        .with(measured.color(MEASURED));
    for (k, r) in responses.iter().enumerate() {
        if let Ok(y) = &r.output {
            let name = format!("{}: {} ({})", r.model.id, r.model.name, percent(r.fit));
            plot = plot.with(Series::line(&name, s.time.clone(), y.clone()).color(PALETTE[k % 6]));
        }
    }
    plot
}

fn table(h: &mut Html, responses: &[Response]) {
    h.raw("<table id=\"comparison\"><thead><tr><th>id</th><th>name</th><th>kind</th>");
    h.raw("<th>fit here</th><th>fit of the model</th></tr></thead><tbody>");
    for r in responses {
        let id = r.model.id;
        h.raw("<tr data-model=\"")
            .int(id)
            .raw("\"><td>")
            .int(id)
            .raw("</td>");
        h.raw("<td><a href=\"/models/")
            .int(id)
            .raw("\">")
            .text(&r.model.name)
            .raw("</a></td><td>");
        h.text(r.model.kind().as_str())
            .raw("</td><td class=\"num\">");
        match &r.output {
            Ok(_) => h.text(&percent(r.fit)),
            Err(e) => h.raw("could not simulate: ").text(e),
        };
        h.raw("</td><td class=\"num\">")
            .text(&percent(r.model.fit.fit_percent()))
            .raw("</td></tr>");
    }
    h.raw("</tbody></table>");
}

/// The parameters side by side with their 95 % intervals; a row where two models' intervals do
/// not overlap is marked, and `changed_only` keeps only those rows.
fn parameters(
    h: &mut Html,
    responses: &[Response],
    rows: &[ParameterRow],
    query: &str,
    changed_only: bool,
) {
    h.raw("<section id=\"side-by-side\"><h2>Parameters side by side</h2><p class=\"note\">")
        .raw("Each value with its 95 % interval; a row is marked where two models' intervals do not overlap. ");
    if changed_only {
        h.raw("Only those rows are shown: <a id=\"all-rows\" href=\"?")
            .text(query)
            .raw("\">show all</a>.</p>");
    } else {
        h.raw("<a id=\"changed-only\" href=\"?")
            .text(query)
            .raw("&amp;changed=1\">Show only the rows that changed</a>.</p>");
    }
    h.raw("<table id=\"parameters\"><thead><tr><th>parameter</th>");
    for r in responses {
        h.raw("<th>")
            .int(r.model.id)
            .raw(": ")
            .text(&r.model.name)
            .raw("</th>");
    }
    h.raw("<th>intervals apart</th></tr></thead><tbody>");
    for row in rows.iter().filter(|r| r.changed || !changed_only) {
        h.raw("<tr class=\"")
            .raw(if row.changed { "changed" } else { "same" })
            .raw("\"><th>")
            .text(&row.name)
            .raw("</th>");
        for cell in &row.values {
            h.raw("<td class=\"num\">");
            match cell {
                Some(c) => {
                    h.text(&sig(c.value));
                    if let Some([lo, hi]) = c.ci95 {
                        h.raw(" [").text(&sig(lo)).raw(", ").text(&sig(hi)).raw("]");
                    }
                }
                None => {
                    h.raw("—");
                }
            }
            h.raw("</td>");
        }
        let pairs: Vec<String> = row
            .disjoint
            .iter()
            .map(|[a, b]| format!("{a} vs {b}"))
            .collect();
        h.raw("<td>").text(&pairs.join(", ")).raw("</td></tr>");
    }
    h.raw("</tbody></table></section>");
}

/// This page's query (log, models, columns, window), without `changed`.
fn page_query(log_id: i64, cols: &Selection, responses: &[Response]) -> String {
    let ids: Vec<String> = responses.iter().map(|r| r.model.id.to_string()).collect();
    let mut q = format!(
        "log={log_id}&models={}&input={}&output={}",
        ids.join(","),
        path_segment(&cols.input.to_string()),
        path_segment(&cols.output)
    );
    if let Some([a, b]) = cols.window {
        q.push_str(&format!("&window={a},{b}"));
    }
    q
}

fn metrics_table(h: &mut Html, responses: &[Response], metrics: &[StepMetrics]) {
    h.raw("<section id=\"step-metrics\"><h2>Step metrics</h2><table id=\"metrics\"><thead><tr><th>model</th><th>rise time (s)</th><th>overshoot (%)</th><th>settling time, 2 % (s)</th></tr></thead><tbody>");
    let show = |h: &mut Html, v: Option<f64>| {
        h.raw("<td class=\"num\">");
        match v {
            Some(v) => h.text(&sig(v)),
            None => h.raw("—"),
        };
        h.raw("</td>");
    };
    for (r, m) in responses.iter().zip(metrics) {
        h.raw("<tr><th>")
            .int(r.model.id)
            .raw(": ")
            .text(&r.model.name)
            .raw("</th>");
        show(h, m.rise_time);
        show(h, m.overshoot_percent);
        show(h, m.settling_time);
        h.raw("</tr>");
    }
    h.raw("</tbody></table></section>");
}
