//! The full Monte Carlo of the height fits' intervals: 100 simulated whole flights at each of
//! four kp, the noise inside the loop, fitted with the AR noise model (quadid's default) and
//! with white noise (plain output error with `nlparci`'s intervals, as MATLAB reports them).
//!
//!     cargo run --release --example coverage [FLIGHTS]

use quadid::identify::NoiseKind;
use quadid::montecarlo::height_coverage;

fn main() {
    let flights: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(100);
    let kps = [0.5, 1.0, 2.0, 3.0];
    println!(
        "| noise model | kp | parameter | coverage | bias | RMSE | mean se | CRB | RMSE/CRB |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for noise in [NoiseKind::Ar, NoiseKind::White] {
        for r in height_coverage(&kps, flights, noise, 10_000) {
            println!(
                "| {:?} | {} | {} | {:.1} % | {:+.2} % | {:.2} % | {:.2} % | {:.2} % | {:.2} |",
                noise,
                r.kp,
                r.parameter,
                100.0 * r.coverage,
                100.0 * r.bias / r.truth,
                100.0 * r.rmse / r.truth,
                100.0 * r.mean_std_error / r.truth,
                100.0 * r.crb / r.truth,
                r.rmse / r.crb
            );
        }
    }
}
