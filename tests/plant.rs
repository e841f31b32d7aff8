//! The plant structure against the simulator's truth: on whole simulated flights (take-off, a
//! step, landing; 5 mm altimeter and 0.02 m/s speed noise fed back by the controller; 15 % of
//! the logged heights held) whose logs record the command (vz_ref) and the measured speed (vz),
//! the drone's own dynamics fitted to the command have honest intervals and a kd several times
//! more precise than the closed-loop fit's. A reduced Monte Carlo (30 flights per kp); README
//! gives the figures.

use quadid::identify::height::HeightStructure;
use quadid::identify::{fit_height, validate, Fit, HeightFit, HeightOptions, ValidateOptions};
use quadid::log::FlightLog;
use quadid::montecarlo::step_for;
use quadid::synth::{flight_log, FlightTruth, LogFault};

fn flight(kp: f64, seed: u64) -> FlightLog {
    let truth = FlightTruth::lab(kp, step_for(kp), seed);
    let csv = flight_log(&truth).to_csv();
    FlightLog::from_csv("flight.csv", csv.as_bytes(), "t").expect("valid CSV")
}

fn fit(log: &FlightLog, kp: f64, structure: HeightStructure) -> HeightFit {
    let opts = HeightOptions {
        kp: vec![kp],
        structure,
        ..Default::default()
    };
    fit_height(std::slice::from_ref(log), &opts)
        .expect("fits")
        .remove(0)
}

/// (coverage count, RMSE relative to the truth) of `name` over `fits`.
fn score(fits: &[HeightFit], name: &str, truth: f64) -> (usize, f64) {
    let mut inside = 0;
    let mut sq = 0.0;
    for f in fits {
        let p = f.params.iter().find(|p| p.name == name).expect("param");
        inside += usize::from(p.ci95[0] <= truth && truth <= p.ci95[1]);
        sq += ((p.value - truth) / truth).powi(2);
    }
    (inside, (sq / fits.len() as f64).sqrt())
}

#[test]
fn the_plant_fitted_to_the_logged_command_has_honest_intervals() {
    const FLIGHTS: u64 = 30;
    for kp in [0.5, 2.0] {
        let logs: Vec<FlightLog> = (0..FLIGHTS).map(|s| flight(kp, 777 + s)).collect();
        let plant: Vec<HeightFit> = logs
            .iter()
            .map(|l| fit(l, kp, HeightStructure::Plant))
            .collect();
        let mut line = format!("kp {kp}, plant:");
        for (name, truth, least) in [("mass_kg", 0.42, 25), ("kd", 1.3, 25), ("delay_s", 0.1, 25)] {
            let (inside, rmse) = score(&plant, name, truth);
            line.push_str(&format!(
                " {name} covered {inside}/{FLIGHTS}, RMSE {:.2} %;",
                100.0 * rmse
            ));
            // 95 % intervals over 30 flights: fewer than 25 inside has a binomial chance of
            // 0.3 % if the intervals hold 95 % (measured 26-29 of 30 while this was built).
            assert!(inside >= least, "kp {kp} {name}: {inside}/{FLIGHTS}");
        }
        eprintln!("{line}");
        for f in &plant {
            assert_eq!(f.structure, HeightStructure::Plant);
            assert!(f.fit_percent > 80.0, "{}", f.fit_percent);
        }
    }
    // kd against the closed-loop fit on the same flights at kp 0.5 (its worst case: 2.4 % RMSE
    // over 100 flights, README): the plant's is at least twice as precise (0.5 % measured).
    let logs: Vec<FlightLog> = (0..15).map(|s| flight(0.5, 777 + s)).collect();
    let plant: Vec<HeightFit> = logs
        .iter()
        .map(|l| fit(l, 0.5, HeightStructure::Plant))
        .collect();
    let looped: Vec<HeightFit> = logs
        .iter()
        .map(|l| fit(l, 0.5, HeightStructure::Loop))
        .collect();
    let (_, p) = score(&plant, "kd", 1.3);
    let (_, l) = score(&looped, "kd", 1.3);
    eprintln!(
        "kp 0.5 kd RMSE: plant {:.2} %, loop {:.2} %",
        100.0 * p,
        100.0 * l
    );
    assert!(p < 0.5 * l, "plant {p}, loop {l}");
}

#[test]
fn a_log_without_the_command_is_told_to_use_the_loop() {
    let log = FlightLog::from_csv(
        "no_command.csv",
        flight_log(&FlightTruth::lab(1.0, 0.5, 3))
            .to_csv()
            .lines()
            .map(|l| l.split(',').take(3).collect::<Vec<_>>().join(","))
            .collect::<Vec<_>>()
            .join("\n")
            .as_bytes(),
        "t",
    )
    .expect("valid CSV");
    let opts = HeightOptions {
        kp: vec![1.0],
        structure: HeightStructure::Plant,
        ..Default::default()
    };
    let e = fit_height(&[log], &opts).expect_err("no vz_ref or vz");
    let text = e.to_string();
    assert!(
        text.contains("no_command.csv") && text.contains("vz_ref") && text.contains("loop"),
        "{text}"
    );
}

#[test]
fn a_plant_model_validates_on_its_own_drone_at_another_kp_and_not_on_a_heavier_one() {
    // Validation runs the closed loop on the other log, and the plant model keeps the noise
    // model of its own closed-loop errors for it: on the same drone at kp 2 the
    // cross-correlation test (at 1 %) must pass nearly always, on a drone 31 % heavier fail
    // nearly always, as for the loop's models (tests/validation.rs).
    let model = Fit::Height(fit(&flight(1.0, 7), 1.0, HeightStructure::Plant));
    let opts = ValidateOptions {
        kp: Some(2.0),
        ..Default::default()
    };
    let (mut own, mut heavy) = (0, 0);
    for seed in 300..330 {
        let mut t = FlightTruth::lab(2.0, step_for(2.0), seed);
        let log =
            FlightLog::from_csv("a.csv", flight_log(&t).to_csv().as_bytes(), "t").expect("csv");
        own += usize::from(
            !validate(&model, &log, &opts)
                .expect("validates")
                .cross_correlation
                .pass,
        );
        t.mass_kg = 0.55;
        let log =
            FlightLog::from_csv("b.csv", flight_log(&t).to_csv().as_bytes(), "t").expect("csv");
        heavy += usize::from(
            !validate(&model, &log, &opts)
                .expect("validates")
                .cross_correlation
                .pass,
        );
    }
    eprintln!("cross-correlation failed on its own drone {own}/30, on the heavier one {heavy}/30");
    assert!(own <= 3, "own drone: {own}/30");
    assert!(heavy >= 27, "heavier drone: {heavy}/30");
}

#[test]
fn a_log_whose_speed_is_not_what_the_drone_acted_on_is_refused() {
    // data/'s simulator drives its controller with the true speed and logs a noisy reading of
    // it: the command no longer explains the height, and the plant says so rather than fit.
    let log = FlightLog::from_path(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/height_kp1.0.csv"),
        "t",
    )
    .expect("sample log");
    let opts = HeightOptions {
        kp: vec![1.0],
        structure: HeightStructure::Plant,
        ..Default::default()
    };
    let text = fit_height(&[log], &opts).expect_err("refused").to_string();
    assert!(
        text.contains("the speed the drone's own loop acted on"),
        "{text}"
    );
}

#[test]
fn a_plant_model_plans_its_next_flight() {
    // The plant's physics are the loop's, and its rest levels and speeds (h0, v0) are
    // nuisance parameters: the height plan takes it as it takes a loop model.
    let model = Fit::Height(fit(&flight(1.0, 7), 1.0, HeightStructure::Plant));
    let p = quadid::identify::plan::plan(&model, &Default::default()).expect("plans");
    assert_eq!(p.experiments.len(), 6);
    assert!(p.experiments.iter().all(|e| e.mass_shrink < 1.0));
}

#[test]
fn best_takes_the_plant_where_the_logs_bear_its_premise_out_and_only_there() {
    // Default fits of whole flights at kp 1 and 2, ten each: as flown (the logged command and
    // speed are what the loop acted on) and with each way a logger can break that. Measured
    // over 50 flights per kp (README, `cargo run --release --example premise`): as flown the
    // plant is taken in 92 of 100 at kp 1-2, broken in 0 of 300. Bounds with a binomial
    // chance under 1 % at those rates: at least 14 of 20 taken as flown, at most 2 broken.
    let default_fit = |kp: f64, seed: u64, fault: Option<LogFault>| {
        let truth = FlightTruth::lab(kp, step_for(kp), seed);
        let mut table = flight_log(&truth);
        if let Some(f) = fault {
            f.apply(&mut table, truth.dt, seed + 1);
        }
        let log = FlightLog::from_csv("f.csv", table.to_csv().as_bytes(), "t").expect("valid CSV");
        fit(&log, kp, HeightStructure::Best)
    };
    for fault in std::iter::once(None).chain(LogFault::ALL.map(Some)) {
        let (mut taken, mut covered) = (0, 0);
        for kp in [1.0, 2.0] {
            for seed in 900..910 {
                let f = default_fit(kp, seed, fault);
                let plant = f.structure == HeightStructure::Plant;
                taken += usize::from(plant);
                let [lo, hi] = f.ci95["mass_kg"];
                covered += usize::from(lo <= 0.42 && 0.42 <= hi);
                // Whichever is reported, the choice says what became of the plant.
                assert!(
                    f.structure_choice.starts_with("plant: ") == plant
                        && (plant || f.structure_choice.contains("the plant was not used: ")),
                    "{fault:?} kp {kp}: {}",
                    f.structure_choice
                );
            }
        }
        eprintln!("{fault:?}: plant taken {taken}/20, mass covered {covered}/20");
        match fault {
            None => {
                assert!(taken >= 14, "as flown: {taken}/20");
                // 95 % intervals: fewer than 15 of 20 inside has a binomial chance of 0.03 %.
                assert!(covered >= 15, "as flown: mass covered {covered}/20");
            }
            Some(f) => assert!(taken <= 2, "{f:?}: {taken}/20"),
        }
    }
}

#[test]
fn a_joint_default_fit_takes_the_plant_only_when_it_shares_what_the_plant_shares() {
    // Two flights of one drone at kp 1 and 2, logged as flown. Sharing m, kd and the delay
    // (what a joint plant fit shares), best takes the plant and tests the flights' agreement
    // with it; sharing the mass alone (the default), the plant is not used and the choice says
    // what sharing it needs.
    let logs: Vec<FlightLog> = [(1.0, 901), (2.0, 902)]
        .iter()
        .map(|&(kp, seed)| flight(kp, seed))
        .collect();
    let joint = |share: &str| {
        let opts = HeightOptions {
            kp: vec![1.0, 2.0],
            joint: true,
            share: Some(share.parse().expect("share")),
            ..Default::default()
        };
        fit_height(&logs, &opts).expect("fits").remove(0)
    };
    let all = joint("m,kd,delay");
    assert_eq!(
        all.structure,
        HeightStructure::Plant,
        "{}",
        all.structure_choice
    );
    let [lo, hi] = all.ci95["mass_kg"];
    assert!(
        lo <= 0.42 && 0.42 <= hi,
        "mass {} [{lo}, {hi}]",
        all.mass_kg
    );
    let c = all
        .consistency
        .as_ref()
        .expect("a joint fit of two flights is tested");
    assert_eq!(c.per_flight.len(), 2);
    assert_eq!(c.structure, "plant");
    let mass_only = joint("m");
    assert_ne!(mass_only.structure, HeightStructure::Plant);
    assert!(
        mass_only.structure_choice.contains("--share m,kd,delay"),
        "{}",
        mass_only.structure_choice
    );
}
