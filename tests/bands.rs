//! Uncertainty bands on a model's responses, checked by coverage over simulated flights: how
//! often the true noise-free response lies inside the 95 % band over at least 90 % of its
//! samples. The aim is 90 % of flights; pitch models reach it, height loops reach 80-93 %
//! (the bands are as honest as the intervals they are drawn from, whose coverage over such
//! flights is 84-94 %, README).

use quadid::identify::bands::{bode_band, response_band, BandError};
use quadid::identify::height::{loop_sim, HeightStructure};
use quadid::identify::{fit_height, fit_pitch_sine, Fit, HeightOptions, PitchSineOptions};
use quadid::log::FlightLog;
use quadid::montecarlo::step_for;
use quadid::simulate::{forced_response, time_grid};
use quadid::synth::{flight_log, pitch_files_truth, pitch_sine_files, FlightTruth};

/// The share of samples where `truth` lies in [lower, upper], to rounding: where every draw
/// agrees (a height loop's unit steady state, the zero before the delay) the band has no
/// width, and the truth is inside it to 1e-9.
fn inside(truth: &[f64], lower: &[f64], upper: &[f64]) -> f64 {
    let n = truth
        .iter()
        .zip(lower.iter().zip(upper))
        .filter(|(t, (l, u))| {
            let eps = 1e-9 * t.abs().max(1.0);
            *l - eps <= **t && **t <= *u + eps
        })
        .count();
    n as f64 / truth.len() as f64
}

fn height_fit(kp: f64, seed: u64) -> Fit {
    height_fit_with(kp, seed, HeightStructure::Loop)
}

fn height_fit_with(kp: f64, seed: u64, structure: HeightStructure) -> Fit {
    let t = FlightTruth::lab(kp, step_for(kp), seed);
    let csv = flight_log(&t).to_csv();
    let log = FlightLog::from_csv("flight.csv", csv.as_bytes(), "t").expect("valid CSV");
    let opts = HeightOptions {
        kp: vec![kp],
        structure,
        ..Default::default()
    };
    Fit::Height(fit_height(&[log], &opts).expect("fits").remove(0))
}

#[test]
fn the_step_band_of_a_plant_model_covers_the_true_response_in_nine_flights_of_ten() {
    // The same flights fitted by the plant structure on their logged command, whose intervals
    // hold (README: 92-97 % over 100 flights per kp): the band then meets the aim at every kp
    // (29, 29, 30, 30 of 30 while this was built).
    let time = time_grid(8.0, 0.02);
    let unit = vec![1.0; time.len()];
    for kp in [0.5, 1.0, 2.0, 3.0] {
        let g = loop_sim::padé_closed_loop(0.42, 1.3, kp, 0.1 + 0.0325).expect("valid");
        let truth = forced_response(&g, &time, &unit, None)
            .expect("simulates")
            .output;
        let flights = 30;
        let covered = (0..flights)
            .filter(|&seed| {
                let fit = height_fit_with(kp, 500 + seed, HeightStructure::Plant);
                let band = response_band(&fit, &time, &unit, 95.0).expect("a band");
                inside(&truth, &band.lower, &band.upper) >= 0.9
            })
            .count();
        eprintln!("kp {kp}: the plant's step band held the truth in {covered}/{flights}");
        assert!(covered >= 27, "kp {kp}: {covered}/{flights}");
    }
}

#[test]
fn the_step_band_of_a_loop_model_covers_the_true_response() {
    // The truth: the loop at the simulator's m, kd and T, the controller's hold adding half a
    // sample to the delay as the model's own does (dt = 0.065 s).
    let time = time_grid(8.0, 0.02);
    let unit = vec![1.0; time.len()];
    let mut results = Vec::new();
    for kp in [0.5, 1.0, 2.0, 3.0] {
        let g = loop_sim::padé_closed_loop(0.42, 1.3, kp, 0.1 + 0.0325).expect("valid");
        let truth = forced_response(&g, &time, &unit, None)
            .expect("simulates")
            .output;
        let mut covered = 0;
        let flights = 30;
        for seed in 0..flights {
            let fit = height_fit(kp, 500 + seed);
            let band =
                response_band(&fit, &time, &unit, 95.0).expect("the loop keeps its correlations");
            assert_eq!(band.lower.len(), time.len());
            assert!(band.failed_draws < 20, "{} draws failed", band.failed_draws);
            assert!(band.lower.iter().zip(&band.upper).all(|(l, u)| l <= u));
            covered += usize::from(inside(&truth, &band.lower, &band.upper) >= 0.9);
        }
        eprintln!("kp {kp}: the true step inside the band over 90 % of samples in {covered}/{flights} flights");
        results.push((kp, covered));
    }
    // The aim is the band over 90 % of the samples in 9 flights of 10: 27 of 30. With the
    // loop's intervals taking its own noise fed back (coverage 92–99 %) it is met at every kp
    // (measured 29, 30, 29 and 30 of 30; before, with the prediction errors' intervals alone,
    // 24, 26, 26 and 28).
    assert!(results.iter().all(|(_, c)| *c >= 27), "{results:?} of 30");
}

#[test]
fn the_bode_band_of_a_pitch_model_covers_the_true_response() {
    let omega: Vec<f64> = (0..60).map(|k| 0.5 * 1.06f64.powi(k)).collect();
    let mut truth_files = pitch_files_truth();
    let g = truth_files.model.transfer_function().expect("valid");
    let truth = g.frequency_response(&omega);
    let (mut mag_ok, mut phase_ok, flights) = (0, 0, 20);
    for seed in 0..flights {
        truth_files.seed = 900 + seed;
        let logs: Vec<FlightLog> = pitch_sine_files(&truth_files)
            .into_iter()
            .map(|(name, t)| FlightLog::from_csv(&name, t.to_csv().as_bytes(), "t").expect("csv"))
            .collect();
        let fit =
            Fit::PitchSine(fit_pitch_sine(&logs, &PitchSineOptions::default()).expect("fits"));
        let b = bode_band(&fit, &omega, 95.0).expect("a sine fit keeps its correlations");
        mag_ok +=
            usize::from(inside(&truth.magnitude, &b.magnitude.lower, &b.magnitude.upper) >= 0.9);
        phase_ok += usize::from(inside(&truth.phase, &b.phase.lower, &b.phase.upper) >= 0.9);
    }
    eprintln!("pitch: magnitude covered in {mag_ok}/{flights}, phase in {phase_ok}/{flights}");
    // 90 % of flights: 18 of 20 (measured 19 and 20).
    assert!(
        mag_ok >= 18 && phase_ok >= 18,
        "{mag_ok}, {phase_ok} of {flights}"
    );
}

#[test]
fn a_band_needs_correlations_and_a_sensible_level() {
    let fit = height_fit(1.0, 1);
    let t = time_grid(1.0, 0.1);
    let u = vec![1.0; t.len()];
    assert_eq!(
        response_band(&fit, &t, &u, 20.0).unwrap_err(),
        BandError::Level(20.0)
    );
    let mut stripped = fit.clone();
    if let Fit::Height(f) = &mut stripped {
        f.correlation.clear();
    }
    assert!(matches!(
        response_band(&stripped, &t, &u, 95.0),
        Err(BandError::NoCovariance(_))
    ));
    // The same model gives the same band (the draws are seeded).
    let a = response_band(&fit, &t, &u, 95.0).expect("band");
    let b = response_band(&fit, &t, &u, 95.0).expect("band");
    assert_eq!(a, b);
}

/// Whether `p` lies inside the closed polygon `outline` (even-odd rule).
fn in_polygon(p: [f64; 2], outline: &[[f64; 2]]) -> bool {
    let mut inside = false;
    for w in outline.windows(2) {
        let ([x1, y1], [x2, y2]) = (w[0], w[1]);
        if (y1 > p[1]) != (y2 > p[1]) && p[0] < x1 + (p[1] - y1) * (x2 - x1) / (y2 - y1) {
            inside = !inside;
        }
    }
    inside
}

#[test]
fn the_pole_regions_of_a_loop_model_hold_the_true_poles() {
    use quadid::identify::bands::pole_regions;
    // kp 2: s² + (1.3/0.42)s + 2/0.42 has a complex pair; its upper pole.
    let (a1, a0): (f64, f64) = (1.3 / 0.42, 2.0 / 0.42);
    let truth = [-a1 / 2.0, (a0 - a1 * a1 / 4.0).sqrt()];
    let (mut held, flights) = (0, 30);
    for seed in 0..flights {
        let fit = height_fit(2.0, 700 + seed);
        let regions = pole_regions(&fit, 95.0).expect("the loop keeps its correlations");
        // Both poles of the pair, each with its outline, mirror images of each other.
        assert_eq!(regions.len(), 2);
        assert!((regions[0].pole[1] + regions[1].pole[1]).abs() < 1e-12);
        let upper = regions
            .iter()
            .find(|r| r.pole[1] > 0.0)
            .expect("upper pole");
        assert!(
            in_polygon(upper.pole, &upper.outline),
            "the estimate is inside its region"
        );
        held += usize::from(in_polygon(truth, &upper.outline));
    }
    eprintln!("the true pole inside its 95 % region in {held}/{flights} flights");
    // As honest as the intervals of m and kd at kp 2 (86 and 89 % coverage, README): 26 of 30
    // while this was built; the bound is 24, 80 %.
    assert!(held >= 24, "{held}/{flights}");
}

/// A log of the rational height model itself: (kp/m)/(s² + (kd/m)s + kp/m) with a 0.1 s dead
/// time on its output, a step of 0.5 m at 5 s, white height noise of 5 mm.
fn rational_log(seed: u64) -> FlightLog {
    let (m, kd, kp, delay, dt) = (0.42, 1.3, 1.0, 0.1, 0.05);
    let g =
        quadid::model::TransferFunction::with_delay(vec![kp / m], vec![1.0, kd / m, kp / m], delay)
            .expect("valid");
    let time = time_grid(25.0, dt);
    let r: Vec<f64> = time
        .iter()
        .map(|&t| if t >= 5.0 { 0.5 } else { 0.0 })
        .collect();
    let y = forced_response(&g, &time, &r, None)
        .expect("simulates")
        .output;
    let mut rng = quadid::synth::Rng::new(seed);
    let mut csv = String::from("t,h_ref,h\n");
    for k in 0..time.len() {
        let h = 1.0 + y[k] + 0.005 * rng.normal();
        csv.push_str(&format!("{},{},{h}\n", time[k], 1.0 + r[k]));
    }
    FlightLog::from_csv("rational.csv", csv.as_bytes(), "t").expect("valid CSV")
}

#[test]
fn the_rational_height_structures_have_bands_that_cover_their_own_truth() {
    // free and theory keep the correlations of their coefficients (and, by the delta method,
    // of the m and kd derived from them); on logs of exactly their model the true step lies
    // inside the 95 % band over 90 % of its samples in at least 90 % of flights (20 of 20 for
    // each while this was built).
    let g = quadid::model::TransferFunction::with_delay(
        vec![1.0 / 0.42],
        vec![1.0, 1.3 / 0.42, 1.0 / 0.42],
        0.1,
    )
    .expect("valid");
    let time = time_grid(10.0, 0.02);
    let unit = vec![1.0; time.len()];
    let truth = forced_response(&g, &time, &unit, None)
        .expect("simulates")
        .output;
    for structure in [HeightStructure::Theory, HeightStructure::Free] {
        let mut covered = 0;
        let flights = 20;
        for seed in 0..flights {
            let opts = HeightOptions {
                kp: vec![1.0],
                structure,
                ..Default::default()
            };
            let fit = Fit::Height(
                fit_height(&[rational_log(seed)], &opts)
                    .expect("fits")
                    .remove(0),
            );
            let Fit::Height(f) = &fit else { unreachable!() };
            assert_eq!(f.correlation.len(), f.params.len(), "{structure:?}");
            let band = response_band(&fit, &time, &unit, 95.0).expect("a band");
            covered += usize::from(inside(&truth, &band.lower, &band.upper) >= 0.9);
        }
        eprintln!("{structure:?}: the true step inside the band in {covered}/{flights}");
        assert!(covered >= 18, "{structure:?}: {covered}/{flights}");
    }
}
