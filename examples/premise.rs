//! How `best` takes the plant in place of the closed loop, over simulated whole flights: logs
//! as flown, whose command and speed are what the loop acted on (the premise holds), and logs
//! with each [`LogFault`] (it does not). Per case and kp: how often the plant was taken, and
//! the default result's mass (coverage of its 95 % interval, RMSE). README gives the figures.
//!
//!     cargo run --release --example premise [FLIGHTS]

use quadid::identify::height::HeightStructure;
use quadid::identify::{fit_height, HeightOptions};
use quadid::log::FlightLog;
use quadid::montecarlo::step_for;
use quadid::synth::{flight_log, FlightTruth, LogFault};

fn main() {
    let flights: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(20);
    let verbose = std::env::var_os("PREMISE_VERBOSE").is_some();
    println!("| logs | kp | plant taken | mass covered (95 %) | mass RMSE |");
    println!("|---|---|---|---|---|");
    let cases = std::iter::once(None).chain(LogFault::ALL.map(Some));
    for fault in cases {
        let label = fault.map_or("as flown".to_string(), |f| format!("{f:?}"));
        for kp in [0.5, 1.0, 2.0, 3.0] {
            let (mut taken, mut covered, mut sq, mut n) = (0, 0, 0.0, 0);
            for f in 0..flights {
                let seed = 50_000 + 1000 * (kp * 2.0) as u64 + f;
                let truth = FlightTruth::lab(kp, step_for(kp), seed);
                let mut table = flight_log(&truth);
                if let Some(fault) = fault {
                    fault.apply(&mut table, truth.dt, seed ^ 0x5eed);
                }
                let csv = table.to_csv();
                let log = FlightLog::from_csv("flight.csv", csv.as_bytes(), "t").expect("valid");
                let opts = HeightOptions {
                    kp: vec![kp],
                    ..Default::default()
                };
                let Ok(mut fits) = fit_height(std::slice::from_ref(&log), &opts) else {
                    continue;
                };
                let fit = fits.remove(0);
                if verbose {
                    eprintln!(
                        "{label} kp {kp} seed {seed}: {:?} m {:.3}: {}",
                        fit.structure, fit.mass_kg, fit.structure_choice
                    );
                }
                n += 1;
                taken += usize::from(fit.structure == HeightStructure::Plant);
                let m = fit
                    .params
                    .iter()
                    .find(|p| p.name == "mass_kg")
                    .expect("mass");
                covered += usize::from(m.ci95[0] <= truth.mass_kg && truth.mass_kg <= m.ci95[1]);
                sq += ((m.value - truth.mass_kg) / truth.mass_kg).powi(2);
            }
            println!(
                "| {label} | {kp} | {taken}/{n} | {covered}/{n} | {:.2} % |",
                100.0 * (sq / n.max(1) as f64).sqrt()
            );
        }
    }
}
