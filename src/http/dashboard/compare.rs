//! `GET /compare?log=ID&models=1,2`: several models' responses to one log's input on one plot,
//! each with its fit % on the log's output.
//!
//! The columns and window are the query's (`input`, `output`, `window=START,END`), else those
//! the first model was fitted on when it came from this log, else the log's column mapping,
//! else the lab's usual names (h_ref/h, theta_ref/theta).

use super::figures::unit_of;
use super::html::{page, percent, Html};
use super::signals::{data_refs, from_rest, input_signal};
use crate::http::logs::parse_window;
use crate::http::AppError;
use crate::identify::stats::fit_percent;
use crate::log::FlightLog;
use crate::plot::{Axis, Plot, Series, Style, MEASURED, PALETTE};
use crate::store::{StoredLog, StoredModel};

/// What the comparison runs on.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    pub input: String,
    pub output: String,
    pub window: Option<[f64; 2]>,
}

/// Picks the columns and window by the rule in the module docs; 400 when none fits the log.
pub fn columns(
    log: &StoredLog,
    models: &[StoredModel],
    input: Option<&str>,
    output: Option<&str>,
    window: Option<&str>,
) -> Result<Columns, AppError> {
    let fitted = models.first().and_then(|m| {
        let refs: Vec<_> = data_refs(m)
            .into_iter()
            .filter(|r| r.name == log.name)
            .collect();
        let span = [
            refs.iter()
                .map(|r| r.window[0])
                .fold(f64::INFINITY, f64::min),
            refs.iter()
                .map(|r| r.window[1])
                .fold(f64::NEG_INFINITY, f64::max),
        ];
        refs.first()
            .map(|r| (r.input.clone(), r.output.clone(), span))
    });
    let has = |c: &str| log.columns.iter().any(|n| n == c);
    let usual = [("h_ref", "h"), ("theta_ref", "theta")]
        .into_iter()
        .find(|(i, o)| has(i) && has(o));
    let pick = |given: Option<&str>,
                role: &str,
                from_fit: Option<String>,
                usual: Option<&str>|
     -> Option<String> {
        given
            .map(str::to_string)
            .or(from_fit)
            .or_else(|| log.meta.mapping.get(role).cloned())
            .or(usual.map(str::to_string))
    };
    let input = pick(
        input,
        "input",
        fitted.as_ref().map(|f| f.0.clone()),
        usual.map(|u| u.0),
    );
    let output = pick(
        output,
        "output",
        fitted.as_ref().map(|f| f.1.clone()),
        usual.map(|u| u.1),
    );
    let (Some(input), Some(output)) = (input, output) else {
        return Err(AppError::invalid(
            "missing_columns",
            format!(
                "log {}: name the columns with input=COLUMN&output=COLUMN",
                log.id
            ),
        ));
    };
    let window = match window {
        Some(w) => Some(parse_window(w)?),
        None => fitted.map(|f| f.2).filter(|w| w[0] < w[1]),
    };
    Ok(Columns {
        input,
        output,
        window,
    })
}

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
    cols: &Columns,
    token_required: bool,
) -> Result<String, AppError> {
    let part = match cols.window {
        Some([a, b]) => flight.window(a, b)?,
        None => flight.clone(),
    };
    let bad = |e: String| AppError::invalid("unknown_column", e);
    let input = input_signal(&part, &cols.input).map_err(bad)?;
    let measured = part.column(&cols.output)?.to_vec();
    let time = part.time().to_vec();
    let responses: Vec<Response> = models
        .into_iter()
        .map(|model| {
            let output = from_rest(&model.tf, &time, &input, &measured);
            let fit = output
                .as_ref()
                .ok()
                .map(|y| fit_percent(&measured, y, None));
            Response { model, output, fit }
        })
        .collect();
    let title = format!("Models on {}", log.name);
    let y_label = match unit_of(&cols.output) {
        Some(u) => format!("{} ({u})", cols.output),
        None => cols.output.clone(),
    };
    let mut plot = Plot::new(
        "compare",
        &title,
        Axis::linear("time (s)"),
        Axis::linear(&y_label),
    )
    .size(900.0, 420.0);
    plot = plot.with(
        Series::line(&format!("input {}", cols.input), time.clone(), input)
            .color(PALETTE[6])
            .style(Style::Dashed),
    );
    plot = plot.with(
        Series::line(&format!("measured {}", cols.output), time.clone(), measured).color(MEASURED),
    );
    for (k, r) in responses.iter().enumerate() {
        if let Ok(y) = &r.output {
            let name = format!("{}: {} ({})", r.model.id, r.model.name, percent(r.fit));
            plot = plot.with(Series::line(&name, time.clone(), y.clone()).color(PALETTE[k % 6]));
        }
    }
    let mut body = Html::new();
    body.raw("<h1>Compare models on log ")
        .int(log.id)
        .raw(": ")
        .text(&log.name)
        .raw("</h1>");
    body.raw("<p>Each model simulated from rest at the first sample's levels on ")
        .text(&cols.input);
    body.raw(", against the measured ").text(&cols.output);
    if let Some([a, b]) = cols.window {
        body.raw(" over ").num(a).raw(" s to ").num(b).raw(" s");
    }
    body.raw(
        ". Fit % as MATLAB's compare, over every plotted sample.</p><figure class=\"fig wide\">",
    )
    .svg(&plot.to_svg());
    body.raw("</figure>");
    table(&mut body, &responses);
    Ok(page(&title, token_required, body))
}

fn table(h: &mut Html, responses: &[Response]) {
    h.raw("<table id=\"comparison\"><thead><tr><th>id</th><th>name</th><th>kind</th><th>fit here</th><th>fit of the model</th></tr></thead><tbody>");
    for r in responses {
        h.raw("<tr data-model=\"")
            .int(r.model.id)
            .raw("\"><td>")
            .int(r.model.id)
            .raw("</td><td><a href=\"/models/")
            .int(r.model.id)
            .raw("\">");
        h.text(&r.model.name)
            .raw("</a></td><td>")
            .text(&r.model.kind)
            .raw("</td><td class=\"num\">");
        match &r.output {
            Ok(_) => h.text(&percent(r.fit)),
            Err(e) => h.raw("could not simulate: ").text(e),
        };
        h.raw("</td><td class=\"num\">")
            .text(&percent(r.model.fit_percent))
            .raw("</td></tr>");
    }
    h.raw("</tbody></table>");
}
