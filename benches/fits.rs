//! Benchmarks of each fit on the sample data (data/), and of the simulation underneath.
//! Run with `cargo bench`; `python3 benches/scipy_height.py` runs the same height fit in scipy
//! beside `cargo bench -- height` for the speed ratio.

use quadid::identify::{self, height::HeightStructure, DelayOption, FrequencyTable, HeightOptions};
use quadid::log::FlightLog;
use std::path::Path;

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
