//! The full Monte Carlo of the height fits' intervals: 100 simulated whole flights at each of
//! four kp, the noise inside the loop, fitted by the loop structure with the AR noise model
//! (quadid's default) and with white noise (plain output error with `nlparci`'s intervals, as
//! MATLAB reports them), by the plant structure on the logged command, and by the default
//! (`best`, which takes the plant where the data bear its premise out).
//!
//! The last two rows are the joint fit of one flight at each kp, sharing the mass, over the
//! same flights in sets.
//!
//!     [COVERAGE_ONLY=LABEL] [SEED0=N] [GUST=N[,TAU]] cargo run --release --example coverage [FLIGHTS]
//!
//! `GUST` flies the flights (single and in sets) with a gust force of that standard deviation (N) and
//! correlation time (s, 1 by default), which no fit models.

use quadid::identify::height::HeightStructure;
use quadid::identify::NoiseKind;
use quadid::montecarlo::{height_coverage_of, joint_mass_coverage, CoverageRow, World};

fn main() {
    let flights: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(100);
    let kps = [0.5, 1.0, 2.0, 3.0];
    println!("| fit | kp | parameter | coverage | bias | RMSE | mean se | CRB | RMSE/CRB |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let only = std::env::var("COVERAGE_ONLY").ok();
    let gust: (f64, f64) = std::env::var("GUST").ok().map_or((0.0, 1.0), |g| {
        let mut parts = g.split(',').map(|x| x.trim().parse::<f64>());
        match (parts.next(), parts.next()) {
            (Some(Ok(n)), None) => (n, 1.0),
            (Some(Ok(n)), Some(Ok(tau))) => (n, tau),
            _ => {
                eprintln!("GUST is N or N,TAU (newtons, seconds), not {g:?}");
                std::process::exit(2)
            }
        }
    });
    if gust.0 > 0.0 {
        println!(
            "(flights with a gust force of {} N, correlation time {} s; the CRB counts them in the noise spectrum)",
            gust.0, gust.1
        );
    }
    // The world every row flies in, its logs with the speed or heights alone.
    let world_of = |heights_only: bool| World {
        heights_only,
        gust_std_n: gust.0,
        gust_tau_s: gust.1,
    };
    let mut notes = Vec::new();
    // Other flights: SEED0 moves every row's seeds (10 000 by default, the README's tables).
    let seed0: u64 = std::env::var("SEED0")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000);
    for (structure, noise, bootstrap, label) in [
        (HeightStructure::Loop, NoiseKind::Ar, 0, "loop, Ar"),
        (
            HeightStructure::Loop,
            NoiseKind::Ar,
            0,
            "loop, Ar, heights only",
        ),
        (HeightStructure::Loop, NoiseKind::White, 0, "loop, White"),
        (HeightStructure::Plant, NoiseKind::Ar, 0, "plant"),
        (HeightStructure::Best, NoiseKind::Ar, 0, "default (best)"),
        (
            HeightStructure::Loop,
            NoiseKind::Ar,
            40,
            "loop, Ar, bootstrap 40",
        ),
        (
            HeightStructure::Loop,
            NoiseKind::Ar,
            40,
            "loop, Ar, heights only, bootstrap 40",
        ),
    ] {
        if only.as_deref().is_some_and(|o| o != label) {
            continue;
        }
        let world = world_of(label.contains("heights only"));
        let rows = height_coverage_of(&kps, flights, structure, noise, bootstrap, seed0, world);
        for r in &rows {
            print_row(label, &r.kp.to_string(), r);
        }
        // One line a kp, below the table: how often `--initial auto` took the start.
        for r in rows.iter().filter(|r| r.parameter == "mass_kg") {
            notes.push(format!(
                "{label}, kp {}: the start estimated on {} of {} flights",
                r.kp, r.started, r.flights
            ));
        }
    }
    // The joint fit of one flight at each kp, sharing the mass: the flights above, in sets.
    for (heights_only, label) in [
        (false, "joint loop, Ar"),
        (true, "joint loop, Ar, heights only"),
    ] {
        if only.as_deref().is_some_and(|o| o != label) {
            continue;
        }
        let world = world_of(heights_only);
        if let Some(r) = joint_mass_coverage(&kps, flights, seed0, world) {
            print_row(label, "0.5, 1, 2, 3", &r);
            notes.push(format!(
                "{label}: the start estimated on {} of {} sets",
                r.started, r.flights
            ));
        }
    }
    println!();
    for n in notes {
        println!("{n}");
    }
}

/// One row of the table, the figures relative to the truth.
fn print_row(label: &str, kp: &str, r: &CoverageRow) {
    println!(
        "| {label} | {kp} | {} | {:.1} % | {:+.2} % | {:.2} % | {:.2} % | {:.2} % | {:.2} |",
        r.parameter,
        100.0 * r.coverage,
        100.0 * r.bias / r.truth,
        100.0 * r.rmse / r.truth,
        100.0 * r.mean_std_error / r.truth,
        100.0 * r.crb / r.truth,
        r.rmse / r.crb
    );
}
