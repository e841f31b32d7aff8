//! Benchmarks of each fit on the sample data (data/), and of the simulation underneath.
//! Run with `cargo bench`; `python3 benches/scipy_height.py` runs the same height fit in scipy
//! beside `cargo bench -- height` for the speed ratio.

use quadid::identify::{self, height::HeightStructure, DelayOption, FrequencyTable, HeightOptions};
use quadid::log::FlightLog;
use std::path::Path;

/// The allocator the `quadid` binary runs on (src/main.rs), so that the figures are the CLI's
/// and the service's.
#[cfg(feature = "mimalloc")]
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    divan::main();
}

fn log(name: &str) -> FlightLog {
    FlightLog::from_path(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("data")
            .join(name),
        "t",
    )
    .expect("sample data")
}

fn height(structure: HeightStructure, delay: DelayOption) -> HeightOptions {
    HeightOptions {
        kp: vec![1.0],
        structure,
        delay,
        window: Some([4.8, 24.935]),
        ..Default::default()
    }
}

#[divan::bench]
fn height_free_no_delay(b: divan::Bencher) {
    let l = log("height_kp1.0.csv");
    let o = height(HeightStructure::Free, DelayOption::None);
    b.bench(|| identify::fit_height(std::slice::from_ref(&l), &o).expect("fits"));
}

#[divan::bench]
fn height_free_with_delay(b: divan::Bencher) {
    let l = log("height_kp1.0.csv");
    let o = height(HeightStructure::Free, DelayOption::Estimate);
    b.bench(|| identify::fit_height(std::slice::from_ref(&l), &o).expect("fits"));
}

#[divan::bench]
fn height_loop_with_delay(b: divan::Bencher) {
    let l = log("height_kp1.0.csv");
    let o = height(HeightStructure::Loop, DelayOption::Estimate);
    b.bench(|| identify::fit_height(std::slice::from_ref(&l), &o).expect("fits"));
}

#[divan::bench]
fn height_best_of_three(b: divan::Bencher) {
    let l = log("height_kp1.0.csv");
    let o = height(HeightStructure::Best, DelayOption::Estimate);
    b.bench(|| identify::fit_height(std::slice::from_ref(&l), &o).expect("fits"));
}

/// A whole simulated flight at kp 1 whose log records the command and the speed, fitted with
/// the default options but `structure`.
fn whole_flight(b: divan::Bencher, structure: HeightStructure) {
    use quadid::synth::{flight_log, FlightTruth};
    let csv = flight_log(&FlightTruth::lab(1.0, 0.5, 7)).to_csv();
    let l = FlightLog::from_csv("flight.csv", csv.as_bytes(), "t").expect("valid");
    let o = HeightOptions {
        kp: vec![1.0],
        structure,
        ..Default::default()
    };
    b.bench(|| identify::fit_height(std::slice::from_ref(&l), &o).expect("fits"));
}

/// `best` finds the step, fits free, theory and loop, then the plant with its two premise
/// checks.
#[divan::bench]
fn height_best_whole_flight_with_the_command(b: divan::Bencher) {
    whole_flight(b, HeightStructure::Best);
}

/// The same flight with the plant alone.
#[divan::bench]
fn height_plant_whole_flight(b: divan::Bencher) {
    whole_flight(b, HeightStructure::Plant);
}

/// The loop on a whole flight logged as the kit logs it (t, h_ref and h alone), sampled at
/// 65 ms (about 310 samples in its window) and at 5 ms (about 4 000): the speed noise's level
/// is read off the heights.
#[divan::bench(args = [0.065, 0.005])]
fn height_loop_whole_flight_heights_only(b: divan::Bencher, dt: f64) {
    use quadid::synth::{flight_log, FlightTruth};
    let truth = FlightTruth {
        dt,
        ..FlightTruth::lab(1.0, 0.5, 7)
    };
    let table = flight_log(&truth).heights_only();
    let l = FlightLog::from_csv("bare.csv", table.to_csv().as_bytes(), "t").expect("valid");
    let o = HeightOptions {
        kp: vec![1.0],
        structure: HeightStructure::Loop,
        ..Default::default()
    };
    b.bench(|| identify::fit_height(std::slice::from_ref(&l), &o).expect("fits"));
}

/// A height step of 0.5 m at kp 1 in `samples` samples: the sample data's flight (5 s before
/// the step, 20 s after it) sampled finer, so the cost can be read against the record's length.
fn height_record(samples: usize) -> FlightLog {
    use quadid::synth::{height_log, sample_height_truth, HeightTruth};
    let truth = HeightTruth {
        dt: 25.0 / samples as f64,
        ..sample_height_truth()
    };
    let csv = height_log(&truth).to_csv();
    FlightLog::from_csv("height.csv", csv.as_bytes(), "t").expect("valid")
}

fn sized(b: divan::Bencher, samples: usize, structure: HeightStructure, delay: DelayOption) {
    let l = height_record(samples);
    let o = HeightOptions {
        kp: vec![1.0],
        structure,
        delay,
        ..Default::default()
    };
    b.bench(|| identify::fit_height(std::slice::from_ref(&l), &o).expect("fits"));
}

/// The whole record (step found, 20 s after it fitted), 866 and 20 000 samples.
#[divan::bench(args = [866, 20_000])]
fn sized_height_free_no_delay(b: divan::Bencher, samples: usize) {
    sized(b, samples, HeightStructure::Free, DelayOption::None);
}

#[divan::bench(args = [866, 20_000])]
fn sized_height_free_with_delay(b: divan::Bencher, samples: usize) {
    sized(b, samples, HeightStructure::Free, DelayOption::Estimate);
}

#[divan::bench(args = [866, 20_000])]
fn sized_height_loop_with_delay(b: divan::Bencher, samples: usize) {
    sized(b, samples, HeightStructure::Loop, DelayOption::Estimate);
}

#[divan::bench(args = [866, 20_000])]
fn sized_height_best(b: divan::Bencher, samples: usize) {
    sized(b, samples, HeightStructure::Best, DelayOption::Estimate);
}

/// `quadid fit tf` with its defaults (2 poles, no zero, no delay, the initial condition
/// chosen among rest, zero and estimate) from h_ref to h.
#[divan::bench(args = [866, 20_000])]
fn sized_tf_default(b: divan::Bencher, samples: usize) {
    let l = height_record(samples);
    let o = identify::TfOptions {
        input: "h_ref".into(),
        output: "h".into(),
        ..Default::default()
    };
    b.bench(|| identify::fit_tf(std::slice::from_ref(&l), &o).expect("fits"));
}

/// The pulse of eq 50 in `samples` samples.
#[divan::bench(args = [866, 20_000])]
fn sized_pitch_time_pulse(b: divan::Bencher, samples: usize) {
    use quadid::synth::{pitch_pulse_log, report_pitch_truth, PitchTruth};
    let truth = PitchTruth {
        dt: 35.0 / samples as f64,
        ..report_pitch_truth()
    };
    let csv = pitch_pulse_log(&truth).to_csv();
    let l = FlightLog::from_csv("pulse.csv", csv.as_bytes(), "t").expect("valid");
    b.bench(|| {
        identify::fit_pitch_time(std::slice::from_ref(&l), &Default::default()).expect("fits")
    });
}

#[divan::bench]
fn pitch_sine_seven_frequencies(b: divan::Bencher) {
    let l = log("pitch_sines.csv");
    b.bench(|| {
        identify::fit_pitch_sine(std::slice::from_ref(&l), &Default::default()).expect("fits")
    });
}

#[divan::bench]
fn pitch_table_3(b: divan::Bencher) {
    let csv = "w,ref_amp,meas_amp\n1,0.2,0.101\n2,0.2,0.131\n3,0.3,0.225\n5,0.5,0.255\n10,0.5,0.118\n15,0.5,0.055\n20,0.5,0.028\n";
    let t = FrequencyTable::from_csv("table3.csv", csv.as_bytes()).expect("valid");
    b.bench(|| identify::fit_pitch_table(&t, &Default::default()).expect("fits"));
}

#[divan::bench]
fn pitch_time_pulse(b: divan::Bencher) {
    let l = log("pitch_pulse.csv");
    b.bench(|| {
        identify::fit_pitch_time(std::slice::from_ref(&l), &Default::default()).expect("fits")
    });
}

#[divan::bench]
fn step_response_900_samples(b: divan::Bencher) {
    let g = quadid::model::TransferFunction::with_delay(vec![2.38], vec![1.0, 3.1, 2.38], 0.1)
        .expect("valid");
    let t = quadid::simulate::time_grid(900.0 * 0.065, 0.065);
    b.bench(|| quadid::simulate::step_response(&g, &t).expect("simulates"));
}

/// Parsing and validating a large CSV: 760 000 rows of 7 columns (64 MB), as a long log at
/// 200 Hz would be.
#[divan::bench(sample_count = 10)]
fn csv_760_000_rows(b: divan::Bencher) {
    use std::fmt::Write;
    let mut s = String::from("t,h_ref,h,vz_ref,vz,extra1,extra2\n");
    for k in 0..760_000 {
        let t = k as f64 * 0.005;
        let _ = writeln!(
            s,
            "{:.6},{:.6},{:.9},{:.9},{:.9},{:.9},{:.9}",
            t,
            1.0 + (t * 0.1).sin(),
            (t * 0.3).cos(),
            (t * 0.7).sin() * 0.1,
            (t * 1.1).cos() * 0.2,
            (t * 0.01).sin(),
            t.sqrt()
        );
    }
    if let Ok(path) = std::env::var("QUADID_BENCH_CSV") {
        // The same bytes for a side-by-side run of another reader.
        std::fs::write(path, &s).expect("writable");
    }
    b.bench(|| FlightLog::from_csv("big.csv", s.as_bytes(), "t").expect("valid"));
}

/// Parsing and validating the 866-sample height record (five columns): the share of reading
/// one file in the command line's cost per file (benches/cli_marginal.sh).
#[divan::bench]
fn csv_866_rows(b: divan::Bencher) {
    use quadid::synth::{height_log, sample_height_truth, HeightTruth};
    let truth = HeightTruth {
        dt: 25.0 / 866.0,
        ..sample_height_truth()
    };
    let s = height_log(&truth).to_csv();
    b.bench(|| FlightLog::from_csv("height.csv", s.as_bytes(), "t").expect("valid"));
}
