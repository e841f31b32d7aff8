//! Writes copies of the benchmarks' height record (the sample flight's 25 s step at kp 1,
//! sampled into SAMPLES samples, benches/fits.rs `height_record`) into DIR as h001.csv,
//! h002.csv, ..., for timing the command line on many files (benches/cli_marginal.sh).
//!
//!     cargo run --release --example height_records DIR COPIES [SAMPLES]

use quadid::synth::{height_log, sample_height_truth, HeightTruth};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let usage = "usage: height_records DIR COPIES [SAMPLES]";
    let dir = PathBuf::from(args.next().ok_or(usage)?);
    let copies: usize = args.next().ok_or(usage)?.parse()?;
    let samples: usize = args.next().map_or(Ok(866), |s| s.parse())?;
    let truth = HeightTruth {
        dt: 25.0 / samples as f64,
        ..sample_height_truth()
    };
    let csv = height_log(&truth).to_csv();
    std::fs::create_dir_all(&dir)?;
    for i in 1..=copies {
        std::fs::write(dir.join(format!("h{i:03}.csv")), &csv)?;
    }
    Ok(())
}
