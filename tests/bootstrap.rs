//! The parametric bootstrap of the loop structure's intervals (`bootstrap: N`) against the
//! simulator's truth and against the default intervals' linearised form of it: whole flights
//! with the noise inside the loop, where the prediction-error intervals alone are too narrow
//! (kd at kp 0.5 covered 71 % over 100 flights, README). A reduced Monte Carlo; `cargo run
//! --release --example coverage` gives the full one.

use quadid::identify::height::HeightStructure;
use quadid::identify::{fit_height, HeightFit, HeightOptions};
use quadid::log::FlightLog;
use quadid::montecarlo::step_for;
use quadid::synth::{flight_log, FlightTruth};

fn log_of(truth: &FlightTruth) -> FlightLog {
    FlightLog::from_csv("f.csv", flight_log(truth).to_csv().as_bytes(), "t").expect("valid")
}

fn fit(log: &FlightLog, kp: f64, structure: HeightStructure, bootstrap: usize) -> HeightFit {
    let opts = HeightOptions {
        kp: vec![kp],
        structure,
        bootstrap,
        ..Default::default()
    };
    fit_height(std::slice::from_ref(log), &opts)
        .expect("fits")
        .remove(0)
}

#[test]
fn the_refits_spread_agrees_with_the_default_intervals_linearised_bootstrap() {
    // kp 0.5, where the loop's kd interval from the prediction errors alone was the most
    // overconfident (71 % coverage over 100 flights). The default intervals already take the
    // larger of those and of the noise fed back through the loop, linearised at the estimate
    // (200 draws); `bootstrap: 20` refits 20 noisy copies in full and widens further only
    // where their spread is larger. Both estimate the same spread: twelve flights.
    const FLIGHTS: u64 = 12;
    let (mut plain_in, mut boot_in, mut ratio) = (0, 0, 0.0);
    for seed in 0..FLIGHTS {
        let truth = FlightTruth::lab(0.5, step_for(0.5), 3_000 + seed);
        let log = log_of(&truth);
        let plain = fit(&log, 0.5, HeightStructure::Loop, 0);
        let boot = fit(&log, 0.5, HeightStructure::Loop, 20);
        assert!(
            plain.method.contains("linearised at the estimate"),
            "{}",
            plain.method
        );
        assert!(
            boot.method.contains("parametric bootstrap"),
            "{}",
            boot.method
        );
        let kd = |f: &HeightFit| {
            f.params
                .iter()
                .find(|p| p.name == "kd")
                .cloned()
                .expect("kd")
        };
        let (p, b) = (kd(&plain), kd(&boot));
        // The same estimate; an interval never narrower than the default one.
        assert_eq!(p.value, b.value);
        assert!(b.std_error >= p.std_error);
        assert_eq!(boot.ci95["kd"], b.ci95);
        plain_in += usize::from(p.ci95[0] <= truth.kd && truth.kd <= p.ci95[1]);
        boot_in += usize::from(b.ci95[0] <= truth.kd && truth.kd <= b.ci95[1]);
        ratio += b.std_error / p.std_error / FLIGHTS as f64;
    }
    eprintln!("kd covered: default {plain_in}/{FLIGHTS}, bootstrap {boot_in}/{FLIGHTS}; mean se ratio {ratio:.2}");
    // At 95 % coverage, 10 or more of 12 inside has a binomial chance of 98 %, for each.
    // The refits' standard error scatters by 1/√(2·20) = 16 % about the spread the
    // linearisation estimates (itself within 5 %), and widens only where it comes out
    // larger: the mean of max(1, 1 ± 0.16) is about 1.06. A mean ratio of 1.3 or more would
    // mean the linearisation misses a fifth of the spread.
    assert!(plain_in >= 10, "{plain_in}/{FLIGHTS}");
    assert!(boot_in >= 10, "{boot_in}/{FLIGHTS}");
    assert!(ratio < 1.3, "{ratio}");
}

#[test]
fn the_bootstrap_is_reproducible_and_says_where_it_does_not_apply() {
    let truth = FlightTruth::lab(1.0, step_for(1.0), 77);
    let log = log_of(&truth);
    let a = fit(&log, 1.0, HeightStructure::Loop, 12);
    let b = fit(&log, 1.0, HeightStructure::Loop, 12);
    assert_eq!(a.params, b.params, "the same refits, the same intervals");
    // The plant's errors are the altimeter's own: nothing to widen, and the result says so.
    let plant = fit(&log, 1.0, HeightStructure::Plant, 12);
    assert!(
        plant
            .method
            .contains("no bootstrap: it applies to the loop structure"),
        "{}",
        plant.method
    );
    let too_many = HeightOptions {
        kp: vec![1.0],
        bootstrap: 1001,
        ..Default::default()
    };
    let e = fit_height(std::slice::from_ref(&log), &too_many).expect_err("over the limit");
    assert!(e.to_string().contains("at most 1000"), "{e}");
}
