//! `quadid fit ...`: the identification subcommands, one JSON object per fit with `--json`.

use super::{print_json, print_rows, CliResult};
use crate::identify::{
    self, height::HeightStructure, height::SegmentChoice, pitch::FreqFitKind, DelayOption,
    InitialCondition, NoiseKind,
};
use crate::log::FlightLog;
use clap::{Args, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Subcommand)]
pub enum FitCommand {
    /// Height loop from step responses (section 3).
    Height(HeightArgs),
    /// Pitch model from sinusoidal tests (section 4.1-4.2).
    PitchSine(PitchSineArgs),
    /// Pitch model from a frequency table (w or f_hz; ref_amp, meas_amp or magnitude_db;
    /// optionally phase or phase_deg).
    PitchTable(PitchTableArgs),
    /// Pitch model (2 poles, 1 zero) from time responses (section 4.4).
    PitchTime(PitchTimeArgs),
    /// Any SISO transfer function, as MATLAB's tfest.
    Tf(TfArgs),
}

/// Signal selection shared by the fits.
#[derive(Debug, Args)]
pub struct Columns {
    /// Time column of CSV logs.
    #[arg(long, default_value = "t")]
    time: String,
    /// Input (reference) column; MAT columns are VARIABLE:INDEX, 1-based.
    #[arg(long)]
    input: Option<String>,
    /// Output (measurement) column, e.g. states:9 for the height in the kit's MAT logs.
    #[arg(long)]
    output: Option<String>,
    /// Print one JSON object per fit.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct HeightArgs {
    files: Vec<PathBuf>,
    /// Outer gain: one value, or one per file separated by commas.
    #[arg(long, value_delimiter = ',', required = true)]
    kp: Vec<f64>,
    /// START,END in seconds (default: found from the reference step): once for every file, or
    /// once per file in their order.
    #[arg(long)]
    window: Vec<String>,
    /// free, theory, loop, loop_lag (the loop with the speed loop's lag), plant (the drone's
    /// dynamics fitted to the logged vz_ref and vz), or best (default: free, theory and loop
    /// compared, and the plant in their place where the log records vz_ref and vz and the data
    /// bear its premise out).
    #[arg(long, default_value = "best")]
    structure: HeightStructure,
    /// estimate, none, or seconds.
    #[arg(long, default_value = "estimate")]
    delay: DelayOption,
    /// Piecewise-constant reference value@time,... when it is not logged: once for every file,
    /// or once per file in their order (each then sampled onto its log as the input column).
    #[arg(long)]
    reference: Vec<crate::log::ReferenceSchedule>,
    /// One model for all files: the mass shared, with kd and the delay as --share says.
    #[arg(long)]
    joint: bool,
    /// With --joint: what the flights share, m (default), m,kd or m,kd,delay; the rest is
    /// fitted per flight.
    #[arg(long, default_value = "m")]
    share: identify::height::Share,
    /// Widen the loop structure's intervals to the spread of N refits of the loop flown again
    /// with the noise fed back (a parametric bootstrap; 0, the default: none).
    #[arg(long, default_value_t = 0)]
    bootstrap: usize,
    /// Vertical-speed reference limit, m/s.
    #[arg(long, default_value_t = 1.0)]
    vz_max: f64,
    /// Measured vertical-speed column fitted beside the height (default: `vz` if present).
    #[arg(long)]
    vz: Option<String>,
    /// Logged vertical-speed reference column for the saturation check (default: `vz_ref`).
    #[arg(long)]
    vz_ref: Option<String>,
    /// Without --window: fit the longest clean step, or all clean steps jointly.
    #[arg(long, default_value = "longest")]
    segments: SegmentChoice,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    cols: Columns,
}

/// The noise model and initial condition of the time-domain fits.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Noise model behind the intervals: ar (default, prediction errors) or white (output error).
    #[arg(long, default_value = "ar")]
    noise: NoiseKind,
    /// State at the first sample: rest, zero, estimate or auto (default).
    #[arg(long, default_value = "auto")]
    initial: InitialCondition,
}

#[derive(Debug, Args)]
pub struct PitchSineArgs {
    files: Vec<PathBuf>,
    /// auto, magnitude or complex.
    #[arg(long, default_value = "auto")]
    fit: String,
    #[arg(long)]
    delay: Option<DelayOption>,
    /// Seconds skipped at the start of each sinusoid (default: the loop's own settling time,
    /// from its delay and slowest pole).
    #[arg(long)]
    settle: Option<f64>,
    #[command(flatten)]
    cols: Columns,
}

#[derive(Debug, Args)]
pub struct PitchTableArgs {
    file: PathBuf,
    /// Sample time of the tests, s: points above its Nyquist limit are refused.
    #[arg(long)]
    sample_time: Option<f64>,
    /// The points were read off samples against the sampled reference: fit the held input's
    /// exact discrete-time response at --sample-time.
    #[arg(long)]
    sampled: bool,
    /// auto, magnitude or complex.
    #[arg(long, default_value = "auto")]
    fit: String,
    #[arg(long)]
    delay: Option<DelayOption>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
pub struct PitchTimeArgs {
    files: Vec<PathBuf>,
    #[arg(long, value_delimiter = ',', num_args = 1)]
    window: Option<Vec<f64>>,
    #[arg(long, default_value = "estimate")]
    delay: DelayOption,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    cols: Columns,
}

#[derive(Debug, Args)]
pub struct TfArgs {
    files: Vec<PathBuf>,
    #[arg(long)]
    poles: usize,
    #[arg(long, default_value_t = 0)]
    zeros: usize,
    #[arg(long, default_value = "none")]
    delay: DelayOption,
    #[arg(long, value_delimiter = ',', num_args = 1)]
    window: Option<Vec<f64>>,
    #[arg(long)]
    reference: Option<crate::log::ReferenceSchedule>,
    #[arg(long)]
    joint: bool,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    cols: Columns,
}

pub fn run(cmd: FitCommand) -> CliResult {
    match cmd {
        FitCommand::Height(a) => height(a),
        FitCommand::PitchSine(a) => pitch_sine(a),
        FitCommand::PitchTable(a) => pitch_table(a),
        FitCommand::PitchTime(a) => pitch_time(a),
        FitCommand::Tf(a) => tf(a),
    }
}

fn load(files: &[PathBuf], time: &str) -> Result<Vec<FlightLog>, Box<dyn std::error::Error>> {
    if files.is_empty() {
        return Err("no log file given".into());
    }
    let read = |f: &PathBuf| FlightLog::from_path(f, time);
    let logs = crate::par::map(files, crate::par::cores(8), read);
    logs.into_iter()
        .collect::<Result<_, _>>()
        .map_err(Into::into)
}

fn window(w: &Option<Vec<f64>>) -> Result<Option<[f64; 2]>, Box<dyn std::error::Error>> {
    match w.as_deref() {
        None => Ok(None),
        Some([a, b]) => Ok(Some([*a, *b])),
        Some(other) => Err(format!("--window takes START,END, got {} values", other.len()).into()),
    }
}

fn freq_kind(s: &str) -> Result<FreqFitKind, Box<dyn std::error::Error>> {
    match s {
        "auto" => Ok(FreqFitKind::Auto),
        "magnitude" => Ok(FreqFitKind::Magnitude),
        "complex" => Ok(FreqFitKind::Complex),
        _ => Err(format!("--fit takes auto, magnitude or complex, got {s:?}").into()),
    }
}

/// One schedule for every log stays a schedule; one per log is sampled onto each log as its
/// input column (which the log must not already have).
fn per_file_reference(
    logs: Vec<FlightLog>,
    schedules: Vec<crate::log::ReferenceSchedule>,
    input: &str,
) -> Result<(Vec<FlightLog>, Option<crate::log::ReferenceSchedule>), Box<dyn std::error::Error>> {
    match schedules.len() {
        0 => Ok((logs, None)),
        1 => Ok((logs, schedules.into_iter().next())),
        n if n == logs.len() => {
            let mut out = Vec::with_capacity(n);
            for (log, s) in logs.into_iter().zip(schedules) {
                if log.column_names().contains(&input) {
                    return Err(format!(
                        "{}: already has a column {input:?}; a --reference per file is sampled onto the input column, so name another with --input",
                        log.name()
                    )
                    .into());
                }
                let r = s.sample(log.time());
                out.push(log.with_column(input, r)?);
            }
            Ok((out, None))
        }
        n => Err(format!(
            "{n} values of --reference for {} files: give one, or one per file",
            logs.len()
        )
        .into()),
    }
}

/// One `--window` for every file, or one per file.
fn per_file_window(
    given: &[String],
    files: usize,
) -> Result<(Option<[f64; 2]>, Vec<[f64; 2]>), Box<dyn std::error::Error>> {
    let windows: Vec<[f64; 2]> = given
        .iter()
        .map(|w| super::validate::parse_window(w))
        .collect::<Result<_, _>>()?;
    match windows.len() {
        0 => Ok((None, Vec::new())),
        1 => Ok((Some(windows[0]), Vec::new())),
        n if n == files => Ok((None, windows)),
        n => Err(
            format!("{n} values of --window for {files} files: give one, or one per file").into(),
        ),
    }
}

fn height(a: HeightArgs) -> CliResult {
    let d = identify::HeightOptions::default();
    let input = a.cols.input.unwrap_or(d.input.clone());
    let (logs, reference) = per_file_reference(load(&a.files, &a.cols.time)?, a.reference, &input)?;
    let (window, windows) = per_file_window(&a.window, logs.len())?;
    let opts = identify::HeightOptions {
        kp: a.kp,
        time: a.cols.time.clone(),
        input,
        output: a.cols.output.unwrap_or(d.output.clone()),
        reference,
        window,
        windows,
        structure: a.structure,
        delay: a.delay,
        joint: a.joint,
        share: Some(a.share),
        vz_max: a.vz_max,
        vz: a.vz,
        vz_ref: a.vz_ref,
        segments: a.segments,
        noise: a.model.noise,
        initial: a.model.initial,
        bootstrap: a.bootstrap,
        ..d
    };
    // Logs fitted each on its own share the cores.
    for fit in identify::fit_height_on(&logs, &opts, crate::par::cores(8))? {
        if a.cols.json {
            print_json(&fit)?;
        } else {
            let mut rows = vec![
                (
                    "data",
                    fit.data
                        .iter()
                        .map(|d| d.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                ),
                ("structure", fit.structure.as_str().to_string()),
                (
                    "H/Href",
                    format!(
                        "{:.4}/(s^2 + {:.4}s + {:.4}), delay {:.3} s ({})",
                        fit.num[0],
                        fit.den[1],
                        fit.den[2],
                        fit.delay_s,
                        fit.delay_placement.as_str()
                    ),
                ),
                ("mass (kg)", interval(&fit, "mass_kg", fit.mass_kg)),
                ("kd", interval(&fit, "kd", fit.kd)),
                ("wn, zeta", format!("{:.4} rad/s, {:.4}", fit.wn, fit.zeta)),
                ("fit %", format!("{:.2}", fit.fit_percent)),
                ("window (s)", format!("{:?}", fit.window)),
                ("saturated", fit.saturated.to_string()),
                ("status", fit.status.to_string()),
                ("structure choice", fit.structure_choice.clone()),
                ("initial", fit.initial_choice.clone()),
                ("noise model", fit.noise_model.clone()),
            ];
            if fit.structure == HeightStructure::LoopLag {
                rows.insert(5, ("lag (s)", interval(&fit, "lag_s", fit.lag_s)));
            }
            print_rows(&rows);
            for a in &fit.alternatives {
                println!(
                    "  alternative {:<7} AIC {:+.1} against the chosen, fit {:.2} %, mass {:.4} kg",
                    a.structure.as_str(),
                    a.delta_aic,
                    a.fit_percent,
                    a.mass_kg
                );
            }
            for s in &fit.segments {
                println!(
                    "  segment {} step at {:.2} s ({:.3} -> {:.3} m): {} {}",
                    s.log,
                    s.step_time_s,
                    s.from_m,
                    s.to_m,
                    if s.kept { "kept" } else { "rejected" },
                    s.reason
                );
            }
            if let Some(c) = &fit.consistency {
                for f in &c.per_flight {
                    let params: Vec<String> = f
                        .params
                        .iter()
                        .map(|p| {
                            format!(
                                "{} {:.4} ({:.4} .. {:.4})",
                                p.name, p.value, p.ci95[0], p.ci95[1]
                            )
                        })
                        .collect();
                    println!(
                        "  alone    {} at kp {}: {}, fit {:.2} %",
                        f.log,
                        f.kp,
                        params.join(", "),
                        f.fit_percent
                    );
                }
                for t in &c.tests {
                    println!(
                        "  shared   {}: joint {:.4}, chi2 {:.2} on {} dof, p = {:.3} ({})",
                        t.parameter,
                        t.joint,
                        t.chi2,
                        t.dof,
                        t.p_value,
                        if t.consistent {
                            "consistent"
                        } else {
                            "not consistent"
                        }
                    );
                }
                if c.consistent {
                    println!("  consistency: {}", c.summary);
                }
                if let Some(r) = &c.richer {
                    let params: Vec<String> = r
                        .params
                        .iter()
                        .map(|p| format!("{} {:.4}", p.name, p.value))
                        .collect();
                    println!(
                        "  richer   {}: AIC {:+.1} against the loop, fit {:.2} %, {}",
                        r.structure,
                        r.delta_aic,
                        r.fit_percent,
                        params.join(", ")
                    );
                }
            }
            for w in &fit.warnings {
                println!("  warning: {w}");
            }
            println!();
        }
    }
    Ok(())
}

/// A value with its interval; a loop fitted per flight gives the first flight's `name[0]`.
fn interval(fit: &identify::HeightFit, name: &str, value: f64) -> String {
    let first = format!("{name}[0]");
    let (label, ci) = match fit.ci95.get(name) {
        Some(ci) => ("", Some(ci)),
        None => (" (first flight)", fit.ci95.get(&first)),
    };
    match ci {
        Some([lo, hi]) => format!("{value:.4}  (95%: {lo:.4} .. {hi:.4}){label}"),
        None => format!("{value:.4}"),
    }
}

fn pitch_sine(a: PitchSineArgs) -> CliResult {
    let logs = load(&a.files, &a.cols.time)?;
    let d = identify::PitchSineOptions::default();
    let opts = identify::PitchSineOptions {
        time: a.cols.time.clone(),
        input: a.cols.input.unwrap_or(d.input),
        output: a.cols.output.unwrap_or(d.output),
        fit: freq_kind(&a.fit)?,
        delay: a.delay,
        settle: a.settle,
        ..d
    };
    print_pitch(&identify::fit_pitch_sine(&logs, &opts)?, a.cols.json)
}

fn pitch_table(a: PitchTableArgs) -> CliResult {
    let bytes = std::fs::read(&a.file).map_err(|e| format!("{}: {e}", a.file.display()))?;
    let table = identify::FrequencyTable::from_csv(&a.file.display().to_string(), &bytes)?;
    let opts = identify::PitchTableOptions {
        fit: freq_kind(&a.fit)?,
        sample_time: a.sample_time,
        sampled: a.sampled,
        delay: a.delay,
        ..Default::default()
    };
    print_pitch(&identify::fit_pitch_table(&table, &opts)?, a.json)
}

fn print_pitch(fit: &identify::PitchFit, json: bool) -> CliResult {
    if json {
        return print_json(fit);
    }
    let mut rows = vec![
        (
            "G(s)",
            format!(
                "{:.4}(s {:+.4})/(s^2 + {:.4}s + {:.4}), delay {:.3} s",
                fit.k,
                fit.a,
                2.0 * fit.zeta * fit.wn,
                fit.wn * fit.wn,
                fit.delay_s
            ),
        ),
        ("k, a", format!("{:.4}, {:.4}", fit.k, fit.a)),
        ("wn, zeta", format!("{:.4} rad/s, {:.4}", fit.wn, fit.zeta)),
        ("zero sign", fit.zero_sign.to_string()),
        ("SSE (meas/ref)", format!("{:.6}", fit.sse)),
        ("points", fit.points.len().to_string()),
        ("status", fit.status.to_string()),
    ];
    if let Some(settle) = &fit.settle {
        rows.push(("settling", settle.clone()));
    }
    for s in &fit.skipped {
        let w = s.w.map_or(String::new(), |w| format!(" ({w:.3} rad/s)"));
        let seg = s.segment.map_or(String::new(), |i| format!(" segment {i}"));
        rows.push(("skipped", format!("{}{seg}{w}: {}", s.file, s.reason)));
    }
    print_rows(&rows);
    Ok(())
}

fn pitch_time(a: PitchTimeArgs) -> CliResult {
    let logs = load(&a.files, &a.cols.time)?;
    let d = identify::PitchTimeOptions::default();
    let opts = identify::PitchTimeOptions {
        time: a.cols.time.clone(),
        input: a.cols.input.unwrap_or(d.input),
        output: a.cols.output.unwrap_or(d.output),
        window: window(&a.window)?,
        delay: a.delay,
        noise: a.model.noise,
        initial: a.model.initial,
        ..d
    };
    print_tf(&identify::fit_pitch_time(&logs, &opts)?, a.cols.json)
}

fn tf(a: TfArgs) -> CliResult {
    let logs = load(&a.files, &a.cols.time)?;
    let opts = identify::TfOptions {
        input: a.cols.input.ok_or("--input is required")?,
        output: a.cols.output.ok_or("--output is required")?,
        time: a.cols.time.clone(),
        poles: a.poles,
        zeros: a.zeros,
        delay: a.delay,
        window: window(&a.window)?,
        reference: a.reference,
        joint: a.joint,
        noise: a.model.noise,
        initial: a.model.initial,
        ..Default::default()
    };
    // Logs fitted each on its own share the cores.
    for fit in identify::fit_tf_on(&logs, &opts, crate::par::cores(8))? {
        print_tf(&fit, a.cols.json)?;
    }
    Ok(())
}

fn print_tf(fit: &identify::TfFit, json: bool) -> CliResult {
    if json {
        return print_json(fit);
    }
    print_rows(&[
        (
            "data",
            fit.data
                .iter()
                .map(|d| d.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        ),
        ("num", super::list(&fit.num)),
        ("den", super::list(&fit.den)),
        ("delay (s)", format!("{:.4}", fit.delay_s)),
        ("fit %", format!("{:.2}", fit.fit_percent)),
        ("status", fit.status.to_string()),
        ("initial", fit.initial_choice.clone()),
        ("noise model", fit.noise_model.clone()),
    ]);
    for w in &fit.warnings {
        println!("  warning: {w}");
    }
    println!();
    Ok(())
}
