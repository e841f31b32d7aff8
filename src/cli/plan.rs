//! `quadid plan MODEL.json`: the height flights that would shrink a loop model's intervals most.

use super::validate::read_model;
use super::{print_json, CliResult};
use crate::identify::plan::{plan, PlanOptions};
use clap::Args;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct PlanArgs {
    /// A height loop fit's own `--json` output.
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
    /// Print the plan as one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(a: PlanArgs) -> CliResult {
    let model = read_model(&a.model)?;
    let opts = PlanOptions {
        kps: a.kps,
        max_step_m: a.max_step,
        vz_max: a.vz_max,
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
