//! The real AR.Drone height flights of `../shared/data/ardrone-ist2018/` (read in place, never
//! copied): quadid's fits against the published `tfest` models on the same samples.
//!
//! The published models were fitted by hand-cut windows in MATLAB; their fit % there is not
//! comparable sample for sample, so each published model is simulated here on the very window
//! and weights quadid used (with its best constant output offset, the most favourable reading
//! of MATLAB's estimated initial condition), and quadid must fit at least as well.

use quadid::identify::{fit_height, height::HeightStructure, stats, FitStatus, HeightOptions};
use quadid::log::{FlightLog, ReferenceSchedule};
use quadid::model::StateSpace;
use quadid::model::TransferFunction;
use quadid::simulate::simulate_ss;
use std::path::PathBuf;

fn data_dir() -> Option<PathBuf> {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/ardrone-ist2018");
    if d.is_dir() {
        Some(d)
    } else {
        eprintln!("skipped: {} does not exist on this machine", d.display());
        None
    }
}

/// (file, kp, step, published num, published a1, published a0, published fit %)
const FLIGHTS: [(&str, f64, f64, f64, f64, f64, f64); 4] = [
    (
        "height_step_0_5_1_0.mat",
        0.5,
        1.0,
        2.052,
        5.418,
        2.061,
        94.9,
    ),
    (
        "height_step_1_0_0_5.mat",
        1.0,
        0.5,
        3.018,
        3.426,
        3.043,
        91.55,
    ),
    (
        "height_step_2_4_0_25.mat",
        2.4,
        0.25,
        5.74,
        1.692,
        5.757,
        86.71,
    ),
    (
        "height_step_3_2_0_2.mat",
        3.2,
        0.2,
        7.499,
        0.8165,
        7.518,
        73.97,
    ),
];

/// Fit % of a fixed model on an experiment's samples, with the offset that suits it best.
fn fit_of(
    g: &TransferFunction,
    time: &[f64],
    input: &[f64],
    output: &[f64],
    weight: &[f64],
) -> f64 {
    let u0 = input[0];
    let du: Vec<f64> = input.iter().map(|u| u - u0).collect();
    let y = simulate_ss(&StateSpace::from_tf(g), time, &du, 0.0, None).expect("simulates");
    let (mut s, mut n) = (0.0, 0.0);
    for k in 0..y.len() {
        s += weight[k] * (output[k] - y[k]);
        n += weight[k];
    }
    let yhat: Vec<f64> = y.iter().map(|v| v + s / n).collect();
    stats::fit_percent(output, &yhat, Some(weight))
}

#[test]
fn height_fits_of_the_real_flights_beat_the_published_models_on_the_same_samples() {
    let Some(dir) = data_dir() else { return };
    for (file, kp, step, b0, a1, a0, _published_fit) in FLIGHTS {
        let log = FlightLog::from_path(&dir.join(file), "t").expect("real log reads");
        // Like for like: tfest's models are output-error fits, so quadid's is too here
        // (`noise: white`); the default prediction-error fit trades some simulation fit for
        // efficient estimates and honest intervals, and is printed beside it.
        let opts = HeightOptions {
            kp: vec![kp],
            output: "states:9".into(),
            reference: Some(
                format!("0@0,1@5,{}@15", 1.0 + step)
                    .parse()
                    .expect("a schedule"),
            ),
            noise: quadid::identify::NoiseKind::White,
            ..HeightOptions::default()
        };
        let pem = fit_height(
            &[log.clone()],
            &HeightOptions {
                noise: Default::default(),
                ..opts.clone()
            },
        )
        .expect("fits")
        .remove(0);
        eprintln!(
            "{file}: default (AR noise model) {:?} {:.2} % (mass {:.3} kg [{:.3}, {:.3}], kd {:.3}, delay {:.3} s); {}",
            pem.structure, pem.fit_percent, pem.mass_kg, pem.ci95["mass_kg"][0], pem.ci95["mass_kg"][1], pem.kd, pem.delay_s, pem.structure_choice
        );
        // These logs have no speed column, so the default's intervals rest on the speed
        // noise's level read off the heights. At kp 0.5 (a slow loop over a 23 s window) that
        // reading has under 1 degree of freedom (the intervals' multiplier is above Student's t
        // of 2, 4.3), and the fit says so; at kp 1 and faster it has 3 to 9, and nothing to
        // warn of.
        let barely = pem
            .warnings
            .iter()
            .any(|w| w.contains("speed noise's level read off the heights is barely determined"));
        assert_eq!(barely, kp == 0.5, "{file}: {:?}", pem.warnings);
        // However barely the level is read, the mass's interval holds only masses: drawn on
        // the log scale it is positive (at kp 0.5 the linear one, 0.5 ± 0.93 kg, crossed 0),
        // and it still holds the estimate.
        let [lo, hi] = pem.ci95["mass_kg"];
        assert!(
            0.0 < lo && lo < pem.mass_kg && pem.mass_kg < hi,
            "{file}: {lo} {hi}"
        );
        let fit = fit_height(&[log.clone()], &opts).expect("fits").remove(0);
        assert_eq!(fit.status, FitStatus::Converged, "{file}");
        let (exp, _) = quadid::identify::experiment::select(
            &log,
            "h_ref",
            "states:9",
            opts.reference.as_ref(),
            Some(fit.window[0]),
        )
        .expect("window");
        let published = TransferFunction::new(vec![b0], vec![1.0, a1, a0]).expect("valid");
        let theirs = fit_of(&published, &exp.time, &exp.input, &exp.output, &exp.weight);
        eprintln!("{file}: quadid {:?} {:.2} % (mass {:.3} kg, delay {:.3} s), published model {theirs:.2} %", fit.structure, fit.fit_percent, fit.mass_kg, fit.delay_s);
        assert!(
            fit.fit_percent >= theirs,
            "{file}: {} < {theirs}",
            fit.fit_percent
        );
        // The window starts 0.2 s before the step (the report's 14.8 s) and stops before landing.
        assert!(
            (fit.window[0][0] - 14.8).abs() < 0.07,
            "{file}: {:?}",
            fit.window
        );
        assert!(!fit.saturated, "{file}: kp·Δh = {} < 1 m/s", kp * step);
    }
}

/// The four flights, each with its own step's reference as a column.
fn four_flights(dir: &std::path::Path) -> Vec<FlightLog> {
    FLIGHTS
        .iter()
        .map(|f| {
            let log = FlightLog::from_path(&dir.join(f.0), "t").expect("reads");
            let r = ReferenceSchedule::parse(&format!("0@0,1@5,{}@15", 1.0 + f.2))
                .expect("schedule")
                .sample(log.time());
            log.with_column("h_ref", r).expect("same length")
        })
        .collect()
}

#[test]
fn a_joint_fit_of_the_four_flights_gives_one_mass_with_its_interval() {
    let Some(dir) = data_dir() else { return };
    let logs = four_flights(&dir);
    let opts = HeightOptions {
        kp: FLIGHTS.iter().map(|f| f.1).collect(),
        output: "states:9".into(),
        structure: HeightStructure::Loop,
        joint: true,
        ..HeightOptions::default()
    };
    let fits = fit_height(&logs, &opts).expect("fits");
    assert_eq!(fits.len(), 1);
    let f = &fits[0];
    let [lo, hi] = f.ci95["mass_kg"];
    eprintln!(
        "joint: mass {:.4} kg (95 %: {lo:.4} .. {hi:.4}), kd {:.4}, delay {:.3} s, fit {:.2} %; initial {}",
        f.mass_kg, f.kd, f.delay_s, f.fit_percent, f.initial_choice
    );
    assert_eq!(f.status, FitStatus::Converged);
    assert_eq!(f.window.len(), 4);
    // One interval that contains the estimate and is narrower than the spread of the four
    // single-flight masses (0.42 to 0.61 kg): the point of fitting jointly.
    assert!(
        lo < f.mass_kg && f.mass_kg < hi && hi - lo < 0.19,
        "{lo} {hi}"
    );
}

#[test]
fn the_four_flights_share_their_mass_and_a_lag_of_the_speed_loop_not_their_kd() {
    let Some(dir) = data_dir() else { return };
    let logs = four_flights(&dir);
    let fit = |structure: HeightStructure, share: &str| {
        let opts = HeightOptions {
            kp: FLIGHTS.iter().map(|f| f.1).collect(),
            output: "states:9".into(),
            structure,
            joint: true,
            share: Some(share.parse().expect("share")),
            ..HeightOptions::default()
        };
        fit_height(&logs, &opts).expect("fits").remove(0)
    };
    let mut aic = std::collections::BTreeMap::new();
    for structure in [HeightStructure::Loop, HeightStructure::LoopLag] {
        for share in ["m", "m,kd", "m,delay", "m,kd,delay"] {
            let f = fit(structure, share);
            let c = f.consistency.as_ref().expect("a joint loop fit is tested");
            let tests: Vec<String> = c
                .tests
                .iter()
                .map(|t| format!("{} p={:.2e}", t.parameter, t.p_value))
                .collect();
            eprintln!(
                "{:<8} share {:<10} AIC {:9.1}  m {:.3} kg  lag {:.3} s  fit {:.2} %  {}  {}",
                structure.as_str(),
                share,
                f.aic,
                f.mass_kg,
                f.lag_s,
                f.fit_percent,
                if c.consistent {
                    "consistent"
                } else {
                    "not consistent"
                },
                tests.join(", ")
            );
            aic.insert((structure.as_str(), share), (f.aic, c.consistent, f));
        }
    }
    // Sharing everything, the report's loop is rejected: the delay differs between flights
    // (p about 1e-5). The lag it is offered lowers the AIC by more than the margin and its
    // flights are consistent at the 1 % verdict; kd's homogeneity is rejected at 5 % (p about
    // 0.03), not at 1 %. With intervals that account for the speed noise these logs leave out
    // (its level read off the heights) that verdict turned on kd's p-value moving between
    // 0.003 and 0.03, so it is printed and not asserted; the rejection at 5 % is.
    let (_, consistent, all) = &aic[&("loop", "m,kd,delay")];
    assert!(!consistent);
    let delay = all
        .consistency
        .as_ref()
        .and_then(|c| c.tests.iter().find(|t| t.parameter == "delay_s"))
        .expect("the delay is tested");
    assert!(delay.p_value < 1e-4, "{delay:?}");
    let richer = all
        .consistency
        .as_ref()
        .and_then(|c| c.richer.as_ref())
        .expect("the lag is offered");
    eprintln!("offered: {}", richer.summary);
    assert!(richer.delta_aic < -10.0, "{}", richer.summary);
    for share in ["m,kd", "m,kd,delay"] {
        let c = aic[&("loop_lag", share)]
            .2
            .consistency
            .as_ref()
            .expect("tested");
        let kd = c
            .tests
            .iter()
            .find(|t| t.parameter == "kd")
            .expect("kd is tested");
        assert!(kd.p_value < 0.05, "{share}: {kd:?}");
    }
    // kd and the delay per flight, one mass and one lag: the lowest AIC of all eight, and
    // consistent flights.
    let (best, consistent, f) = &aic[&("loop_lag", "m")];
    assert!(*consistent, "{:?}", f.consistency);
    for (key, (other, _, _)) in &aic {
        assert!(
            key == &("loop_lag", "m") || best < other,
            "{key:?}: {other} against {best}"
        );
    }
    assert!(*best < aic[&("loop", "m")].0 - 10.0);
}
