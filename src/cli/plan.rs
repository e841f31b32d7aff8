//! `quadid plan MODEL.json`: the experiments that would shrink a model's intervals most: height
//! flights for a loop model, sinusoid tests for a pitch-sine model.

use super::validate::read_model;
use super::{print_json, CliResult};
use crate::identify::pitch::{plan_pitch, PitchPlanOptions};
use crate::identify::plan::{plan, PlanOptions};
use crate::identify::Fit;
use clap::Args;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct PlanArgs {
    /// A height loop or pitch-sine fit's own `--json` output.
    model: PathBuf,
    /// The gains to consider, separated by commas.
    #[arg(long, value_delimiter = ',', default_value = "0.5,1,1.5,2,2.5,3")]
    kps: Vec<f64>,
    /// The largest step the room allows, m.
    #[arg(long, default_value_t = 1.0)]
    max_step: f64,
    /// The vertical-speed reference limit, m/s.
    #[arg(long, default_value_t = 1.0)]
    vz_max: f64,
    /// Pitch: candidate frequencies, rad/s, separated by commas (default 12 from 0.5 to 20).
    #[arg(long, value_delimiter = ',')]
    frequencies: Vec<f64>,
    /// Pitch: the attitude limit, rad.
    #[arg(long, default_value_t = 0.3)]
    max_angle: f64,
    /// The response recorded after the step (height) or the test's length (pitch), s.
    #[arg(long, default_value_t = 20.0)]
    duration: f64,
    /// Print the plan as one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(a: PlanArgs) -> CliResult {
    let model = read_model(&a.model)?;
    if let Fit::PitchSine(f) = &model {
        return pitch(&a, f);
    }
    let opts = PlanOptions {
        kps: a.kps,
        max_step_m: a.max_step,
        vz_max: a.vz_max,
        duration_s: a.duration,
        ..Default::default()
    };
    let p = plan(&model, &opts).map_err(|e| format!("{}: {e}", a.model.display()))?;
    if a.json {
        return print_json(&p);
    }
    let present = |n: &str| {
        p.present_ci95
            .get(n)
            .map_or(String::new(), |[lo, hi]| format!("{lo:.4} .. {hi:.4}"))
    };
    println!(
        "present mass 95 %: {}   kd: {}   delay: {}",
        present("mass_kg"),
        present("kd"),
        present("delay_s")
    );
    println!(
        "{:<5} {:>6} {:>8}  {:<22} {:<20} {:<20} schedule",
        "rank", "kp", "step m", "mass 95 % after", "kd 95 % after", "delay 95 % after"
    );
    for (i, e) in p.experiments.iter().enumerate() {
        let after = |n: &str| {
            e.predicted_ci95
                .get(n)
                .map_or(String::new(), |[lo, hi]| format!("{lo:.4} .. {hi:.4}"))
        };
        println!(
            "{:<5} {:>6} {:>8.3}  {:<22} {:<20} {:<20} {}",
            i + 1,
            e.kp,
            e.step_m,
            format!("{} (x{:.2})", after("mass_kg"), e.mass_shrink),
            after("kd"),
            after("delay_s"),
            e.schedule
        );
    }
    println!("{}", p.method);
    Ok(())
}

fn pitch(a: &PlanArgs, f: &crate::identify::PitchFit) -> CliResult {
    let d = PitchPlanOptions::default();
    let opts = PitchPlanOptions {
        frequencies: if a.frequencies.is_empty() {
            d.frequencies
        } else {
            a.frequencies.clone()
        },
        max_angle_rad: a.max_angle,
        duration_s: a.duration,
    };
    let p = plan_pitch(f, &opts).map_err(|e| format!("{}: {e}", a.model.display()))?;
    if a.json {
        return print_json(&p);
    }
    let names: Vec<&String> = p.present_ci95.keys().collect();
    let interval = |m: &std::collections::BTreeMap<String, [f64; 2]>, n: &str| {
        m.get(n)
            .map_or(String::new(), |[lo, hi]| format!("{lo:.4} .. {hi:.4}"))
    };
    let present: Vec<String> = names
        .iter()
        .map(|n| format!("{n} {}", interval(&p.present_ci95, n)))
        .collect();
    println!("present 95 %: {}", present.join("   "));
    println!(
        "{:<5} {:>9} {:>9} {:>7}  predicted 95 % after",
        "rank", "w rad/s", "amp rad", "shrink"
    );
    for (i, e) in p.experiments.iter().enumerate() {
        let after: Vec<String> = names
            .iter()
            .map(|n| format!("{n} {}", interval(&e.predicted_ci95, n)))
            .collect();
        println!(
            "{:<5} {:>9.3} {:>9.4} {:>7.3}  {}",
            i + 1,
            e.frequencies[0],
            e.amplitudes[0],
            e.shrink,
            after.join("   ")
        );
    }
    println!("(--json gives each test's sampled reference, value@time,...)");
    println!("{}", p.method);
    Ok(())
}
