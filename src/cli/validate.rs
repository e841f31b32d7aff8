//! `quadid validate MODEL.json LOG...`: a fit's model judged on other logs (MATLAB's
//! `compare` and `resid` as one report), one JSON object per log with `--json`.

use super::{print_json, print_rows, CliResult};
use crate::identify::{self, fit::FIT_SCHEMA_VERSION, Fit, ValidateOptions};
use crate::log::{FlightLog, ReferenceSchedule};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct ValidateArgs {
    /// A fit's own `--json` output (one model).
    model: PathBuf,
    /// The logs to validate on.
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// The gain each log was flown with (height models): one value, or one per log separated
    /// by commas (default: the model's own).
    #[arg(long, value_delimiter = ',')]
    kp: Vec<f64>,
    /// START,END in seconds: once for every log, or once per log in their order (default: the
    /// segment the fit would use, else the model's own window, else the whole log).
    #[arg(long)]
    window: Vec<String>,
    /// Piecewise-constant reference value@time,... when it is not logged: once, or once per log.
    #[arg(long)]
    reference: Vec<ReferenceSchedule>,
    /// Time column of CSV logs.
    #[arg(long, default_value = "t")]
    time: String,
    /// Input column (default: the model's own).
    #[arg(long)]
    input: Option<String>,
    /// Output column (default: the model's own).
    #[arg(long)]
    output: Option<String>,
    /// Lags of the correlation tests.
    #[arg(long, default_value_t = identify::validate::DEFAULT_LAGS)]
    lags: usize,
    /// Print one JSON object per log.
    #[arg(long)]
    json: bool,
}

/// Reads a fit's `--json` output back as a model.
pub fn read_model(path: &Path) -> Result<Fit, Box<dyn std::error::Error>> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read the model: {e}", path.display()))?;
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let [line] = lines.as_slice() else {
        return Err(format!(
            "{}: holds {} JSON lines; a model file is one fit's --json output (one line)",
            path.display(),
            lines.len()
        )
        .into());
    };
    let value: serde_json::Value =
        serde_json::from_str(line).map_err(|e| format!("{}: not JSON: {e}", path.display()))?;
    let Some(kind) = value.get("kind").and_then(|k| k.as_str()) else {
        return Err(format!(
            "{}: no \"kind\": not the --json output of quadid fit",
            path.display()
        )
        .into());
    };
    Fit::decode(kind, FIT_SCHEMA_VERSION, line)
        .map_err(|e| format!("{}: {e}", path.display()).into())
}

/// One value for every log, or one per log.
fn per_log<T: Clone>(values: &[T], logs: usize, what: &str) -> Result<Vec<Option<T>>, String> {
    match values.len() {
        0 => Ok(vec![None; logs]),
        1 => Ok(vec![Some(values[0].clone()); logs]),
        n if n == logs => Ok(values.iter().cloned().map(Some).collect()),
        n => Err(format!(
            "{n} values of {what} for {logs} logs: give one, or one per log"
        )),
    }
}

pub(super) fn parse_window(text: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = text.split(',').collect();
    let bad = || format!("--window takes START,END in seconds, got {text:?}");
    let [a, b] = parts.as_slice() else {
        return Err(bad());
    };
    let (a, b) = (
        a.trim().parse::<f64>().map_err(|_| bad())?,
        b.trim().parse::<f64>().map_err(|_| bad())?,
    );
    Ok([a, b])
}

/// One correlation test as a table row: its verdict, statistic, and lags outside the band.
fn test_row(
    pass: bool,
    (name, statistic): (&str, f64),
    dof: usize,
    p: f64,
    (outside, lags): (usize, usize),
    bound: f64,
) -> String {
    let verdict = if pass { "pass" } else { "fail" };
    format!("{verdict} ({name} = {statistic:.1}, {dof} dof, p = {p:.3}; {outside} of {lags} lags outside ±{bound:.3})")
}

pub fn run(a: ValidateArgs) -> CliResult {
    let model = read_model(&a.model)?;
    let n = a.logs.len();
    let windows: Vec<[f64; 2]> = a
        .window
        .iter()
        .map(|w| parse_window(w))
        .collect::<Result<_, _>>()?;
    let kps = per_log(&a.kp, n, "--kp")?;
    let windows = per_log(&windows, n, "--window")?;
    let references = per_log(&a.reference, n, "--reference")?;
    for (i, path) in a.logs.iter().enumerate() {
        let log = FlightLog::from_path(path, &a.time)?;
        let opts = ValidateOptions {
            kp: kps[i],
            window: windows[i],
            input: a.input.clone(),
            output: a.output.clone(),
            reference: references[i].clone(),
            lags: a.lags,
        };
        let v = identify::validate(&model, &log, &opts)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if a.json {
            print_json(&v)?;
            continue;
        }
        let window = v
            .windows
            .iter()
            .map(|w| format!("{:.3}-{:.3} s", w[0], w[1]))
            .collect::<Vec<_>>()
            .join(", ");
        let mut rows = vec![
            ("log", v.log.clone()),
            ("window", window),
            ("samples", v.samples.to_string()),
        ];
        if let Some(kp) = v.kp {
            rows.push(("kp", kp.to_string()));
        }
        let w = &v.whiteness;
        let c = &v.cross_correlation;
        rows.extend([
            ("fit %", format!("{:.2}", v.fit_percent)),
            ("residual rms", format!("{:.6}", v.residual_rms)),
            ("residuals", v.residuals.clone()),
            (
                "whiteness",
                test_row(
                    w.pass,
                    ("Ljung-Box Q", w.q_statistic),
                    w.dof,
                    w.p_value,
                    (w.outside, w.lags.len()),
                    w.bound_99,
                ),
            ),
            (
                "cross-correlation",
                test_row(
                    c.pass,
                    ("Haugh S", c.s_statistic),
                    c.dof,
                    c.p_value,
                    (c.outside, c.lags.len()),
                    c.bound_99,
                ),
            ),
            ("verdict", v.verdict.clone()),
        ]);
        for s in &v.segments {
            rows.push((
                "segment",
                format!("step at {:.2} s: {}", s.step_time_s, s.reason),
            ));
        }
        for note in &v.notes {
            rows.push(("note", note.clone()));
        }
        print_rows(&rows);
        if i + 1 < n {
            println!();
        }
    }
    Ok(())
}
