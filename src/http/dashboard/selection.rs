//! What `GET /compare` runs on: the query's `input` (a column or `schedule value@time,...`),
//! `output` and `window=START,END`, else those the first model was fitted on when it came from
//! this log, else the log's column mapping, else the lab's usual names (h_ref/h,
//! theta_ref/theta).

use crate::http::logs::parse_window;
use crate::http::AppError;
use crate::identify::experiment::{InputSignal, Selection};
use crate::store::{StoredLog, StoredModel};

/// The columns and span the model was fitted on in this log, if it was.
fn fitted_on(log: &StoredLog, model: &StoredModel) -> Option<Selection> {
    let refs: Vec<_> = model
        .fit
        .data()
        .iter()
        .filter(|r| r.name == log.name)
        .collect();
    let start = refs
        .iter()
        .map(|r| r.window[0])
        .fold(f64::INFINITY, f64::min);
    let end = refs
        .iter()
        .map(|r| r.window[1])
        .fold(f64::NEG_INFINITY, f64::max);
    let first = refs.first()?;
    Some(Selection {
        window: (start < end).then_some([start, end]),
        ..Selection::of(first)
    })
}

/// Picks the input, output and window by the rule in the module docs; 400 when none fits the
/// log. The input may be a column or `schedule value@time,...`.
pub fn choose(
    log: &StoredLog,
    models: &[StoredModel],
    given: [Option<&str>; 3],
) -> Result<Selection, AppError> {
    let [input, output, window] = given;
    let fitted = models.first().and_then(|m| fitted_on(log, m));
    let has = |c: &str| log.columns.iter().any(|n| n == c);
    let usual = [("h_ref", "h"), ("theta_ref", "theta")]
        .into_iter()
        .find(|(i, o)| has(i) && has(o));
    let input = match input {
        Some(text) => Some(
            text.parse::<InputSignal>()
                .map_err(|e| AppError::invalid(e.code(), format!("input: {e}")))?,
        ),
        None => fitted.as_ref().map(|f| f.input.clone()).or_else(|| {
            let column = log.meta.column("input").or(usual.map(|u| u.0))?;
            Some(InputSignal::Column(column.to_string()))
        }),
    };
    let output = output
        .map(str::to_string)
        .or_else(|| fitted.as_ref().map(|f| f.output.clone()))
        .or_else(|| log.meta.column("output").map(str::to_string))
        .or(usual.map(|u| u.1.to_string()));
    let (Some(input), Some(output)) = (input, output) else {
        let message = format!(
            "log {}: name the columns with input=COLUMN&output=COLUMN",
            log.id
        );
        return Err(AppError::invalid("missing_columns", message));
    };
    let window = match window {
        Some(w) => Some(parse_window(w)?),
        None => fitted.and_then(|f| f.window),
    };
    Ok(Selection {
        input,
        output,
        window,
    })
}
