//! Whole simulated flights, shaped unlike data/: on the ground, take-off, a step, landing with
//! the reference back to 0 and the motors cut, the noise inside the loop. The default height
//! fit must find the step, reject the rest with its reasons, and give the physics back.

use quadid::identify::{self, height::HeightStructure, HeightOptions, NoiseKind};
use quadid::log::FlightLog;
use quadid::synth::{flight_log, FlightTruth};

fn log_of(truth: &FlightTruth, name: &str) -> FlightLog {
    let csv = flight_log(truth).to_csv();
    FlightLog::from_csv(name, csv.as_bytes(), "t").expect("valid CSV")
}

#[test]
fn diag_whole_flights() {
    for kp in [0.5, 2.0] {
        for noise in [NoiseKind::White, NoiseKind::Ar] {
        let mut cover = 0; let mut errs = Vec::new(); let mut ses = Vec::new();
        for seed in 1..13 {
            let truth = FlightTruth::lab(kp, 0.3, seed);
            let log = log_of(&truth, "flight.csv");
            let fit = identify::fit_height(&[log], &HeightOptions { kp: vec![kp], structure: HeightStructure::Loop, noise, ..Default::default() })
                .expect("fits")
                .remove(0);
            let [lo, hi] = fit.ci95["mass_kg"];
            if lo <= 0.42 && 0.42 <= hi { cover += 1; }
            errs.push(fit.mass_kg - 0.42); ses.push((hi - lo) / 3.92);
        }
        let rmse = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
        let mse = ses.iter().sum::<f64>() / ses.len() as f64;
        println!("kp {kp} {noise:?}: cover {cover}/12 rmse {rmse:.4} mean se {mse:.4} bias {:.4}", errs.iter().sum::<f64>() / 12.0);
        }
    }
}
