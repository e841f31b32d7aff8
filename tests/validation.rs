//! Validation on other flights (MATLAB's compare and resid as one report), checked against
//! flights whose truth the test knows: the same drone at another kp must pass, a drone of
//! another mass must fail, and a white residual must read as white.

use quadid::identify::{self, validate, Fit, HeightOptions, ValidateOptions};
use quadid::log::FlightLog;
use quadid::montecarlo::step_for;
use quadid::synth::{flight_log, FlightTruth};

fn log_of(truth: &FlightTruth) -> FlightLog {
    let csv = flight_log(truth).to_csv();
    FlightLog::from_csv("flight.csv", csv.as_bytes(), "t").expect("valid CSV")
}

fn fitted(truth: &FlightTruth) -> Fit {
    let opts = HeightOptions {
        kp: vec![truth.kp],
        ..Default::default()
    };
    Fit::Height(
        identify::fit_height(&[log_of(truth)], &opts)
            .expect("fits")
            .remove(0),
    )
}

fn at_kp(kp: f64) -> ValidateOptions {
    ValidateOptions {
        kp: Some(kp),
        ..Default::default()
    }
}

/// The model of a kp 1 flight, with its parameters set to the simulator's truth: what the
/// tests' null hypothesis (the model is right) needs exactly.
fn true_model() -> Fit {
    let mut model = fitted(&FlightTruth::lab(1.0, step_for(1.0), 7));
    if let Fit::Height(f) = &mut model {
        (f.mass_kg, f.kd, f.delay_s) = (0.42, 1.3, 0.1);
    }
    model
}

/// Over 60 flights each: how often each test fails.
fn failures(model: &Fit, kp: f64, mass: f64) -> (usize, usize) {
    let (mut white, mut cross) = (0, 0);
    for seed in 300..360 {
        let mut t = FlightTruth::lab(kp, step_for(kp), seed);
        t.mass_kg = mass;
        let v = validate(model, &log_of(&t), &at_kp(kp)).expect("validates");
        assert_eq!(v.pass, v.whiteness.pass && v.cross_correlation.pass);
        assert_eq!(v.whiteness.lags.len(), 25);
        assert_eq!(v.cross_correlation.lags.len(), 51);
        white += usize::from(!v.whiteness.pass);
        cross += usize::from(!v.cross_correlation.pass);
    }
    (white, cross)
}

#[test]
fn the_cross_correlation_test_holds_its_level_on_the_right_physics_at_every_kp() {
    // The cross-correlation test is at 1 %: over 60 flights, 4 or more failures of a right
    // model has probability 0.3 % (binomial), so 3 is the most a calibrated test may show.
    // (Over 100 flights per kp it failed 2 % at kp 1 and 1 % at kp 2.)
    let model = true_model();
    for kp in [0.5, 1.0, 2.0, 3.0] {
        let (_, cross) = failures(&model, kp, 0.42);
        assert!(cross <= 3, "kp {kp}: the right physics failed {cross}/60");
    }
}

#[test]
fn another_drone_fails_the_cross_correlation_test() {
    // A drone 31 % heavier than the model, flown at kp 2: the model's step is too fast and
    // the residuals follow the input. (Over 100 flights it failed every time.)
    let (_, cross) = failures(&true_model(), 2.0, 0.55);
    assert!(cross >= 57, "a 31 % mass error failed only {cross}/60");
    // A fitted model is judged the same way as the true one on its own drone.
    let model = fitted(&FlightTruth::lab(1.0, step_for(1.0), 7));
    let (_, cross) = failures(&model, 2.0, 0.42);
    assert!(
        cross <= 3,
        "the fitted model failed {cross}/60 on its own drone"
    );
}

#[test]
fn a_loop_model_carries_its_physics_to_another_kp_and_a_free_one_says_it_cannot() {
    let truth = FlightTruth::lab(1.0, step_for(1.0), 7);
    let loop_model = fitted(&truth);
    let free = Fit::Height(
        identify::fit_height(
            &[log_of(&truth)],
            &HeightOptions {
                kp: vec![1.0],
                structure: identify::height::HeightStructure::Free,
                ..Default::default()
            },
        )
        .expect("fits")
        .remove(0),
    );
    let other = log_of(&FlightTruth::lab(3.0, step_for(3.0), 8));
    let own_fit = fitted(&FlightTruth::lab(3.0, step_for(3.0), 8));
    let own = validate(&own_fit, &other, &at_kp(3.0)).expect("validates");
    let v = validate(&loop_model, &other, &at_kp(3.0)).expect("validates");
    // The loop fitted at kp 1 predicts the kp 3 flight within 1 point of the model fitted
    // on that flight itself (the mass RMSE at kp 1 is 2.5 %: worth about a point of fit).
    assert!(
        (v.fit_percent - own.fit_percent).abs() < 1.0,
        "{} vs {}",
        v.fit_percent,
        own.fit_percent
    );
    assert!(v.cross_correlation.pass, "{}", v.verdict);
    assert_eq!(v.kp, Some(3.0));
    assert!(
        v.notes.iter().any(|n| n.contains("kp = 3")),
        "{:?}",
        v.notes
    );
    // The segment is found as the fit finds it: the take-off and landing rejected.
    assert_eq!(v.segments.len(), 3);
    assert!(v.segments[1].used && !v.segments[0].kept && !v.segments[2].kept);
    let step_time = v.segments[1].step_time_s;
    assert!(
        (v.windows[0][0] - (step_time - 1.0)).abs() < 0.07,
        "{:?}",
        v.windows
    );
    // The free model's closed loop belongs to kp 1: it does not predict kp 3, and says why.
    let f = validate(&free, &other, &at_kp(3.0)).expect("validates");
    assert!(
        f.fit_percent < v.fit_percent - 20.0,
        "{} vs {}",
        f.fit_percent,
        v.fit_percent
    );
    assert!(!f.cross_correlation.pass);
    assert!(
        f.notes.iter().any(|n| n.contains("no physics")),
        "{:?}",
        f.notes
    );
}

#[test]
fn white_residuals_read_as_white_and_coloured_ones_do_not() {
    use quadid::identify::{fit_tf, TfOptions};
    use quadid::model::TransferFunction;
    use quadid::simulate::forced_response;
    use quadid::synth::Rng;
    // y = G·u + white noise, u a random binary signal: a tf model with no noise model, whose
    // output errors are white exactly when the model is right. At 1 %, 4 or more failures in
    // 60 records has probability 0.3 %.
    let g = TransferFunction::new(vec![2.0], vec![1.0, 1.2, 4.0]).expect("valid");
    let record = |seed: u64, colour: f64| {
        let mut rng = Rng::new(seed);
        let time: Vec<f64> = (0..400).map(|k| k as f64 * 0.05).collect();
        let mut level = 0.0;
        let u: Vec<f64> = (0..400)
            .map(|k| {
                if k % 8 == 0 {
                    level = if rng.uniform() < 0.5 { -0.2 } else { 0.2 };
                }
                level
            })
            .collect();
        let y = forced_response(&g, &time, &u, None)
            .expect("simulates")
            .output;
        let mut prev = 0.0;
        let mut csv = String::from("t,u,y\n");
        for k in 0..400 {
            let w = 0.01 * rng.normal();
            prev = colour * prev + w;
            csv.push_str(&format!("{},{},{}\n", time[k], u[k], y[k] + prev));
        }
        FlightLog::from_csv("rbs.csv", csv.as_bytes(), "t").expect("valid CSV")
    };
    let opts = TfOptions {
        input: "u".into(),
        output: "y".into(),
        poles: 2,
        zeros: 0,
        noise: identify::NoiseKind::White,
        ..Default::default()
    };
    let model = Fit::Tf(fit_tf(&[record(1, 0.0)], &opts).expect("fits").remove(0));
    let (mut white_fail, mut coloured_fail, mut cross_fail) = (0, 0, 0);
    for seed in 10..70 {
        let v = validate(&model, &record(seed, 0.0), &ValidateOptions::default()).expect("ok");
        white_fail += usize::from(!v.whiteness.pass);
        cross_fail += usize::from(!v.cross_correlation.pass);
        let c = validate(&model, &record(seed, 0.8), &ValidateOptions::default()).expect("ok");
        coloured_fail += usize::from(!c.whiteness.pass);
    }
    assert!(white_fail <= 3, "white residuals failed {white_fail}/60");
    assert!(
        cross_fail <= 3,
        "the right model failed the cross test {cross_fail}/60"
    );
    // AR(1) noise with a = 0.8 over 400 samples: ρ(1) = 0.8 against a band of 0.13.
    assert_eq!(coloured_fail, 60);
}
