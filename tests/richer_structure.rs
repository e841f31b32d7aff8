//! Flights whose physics differ from the report's loop, against the truth of the simulator:
//! a lag of the drone's own vertical-speed loop between the command and the thrust (found,
//! measured, and not found where there is none), an inner gain kd that differs per flight (what
//! `share` is for), and a mass that grows with kp (which the lag does not explain).

use quadid::identify::height::{HeightStructure, Share};
use quadid::identify::{fit_height, HeightFit, HeightOptions};
use quadid::log::FlightLog;
use quadid::montecarlo::step_for;
use quadid::synth::{flight_log, FlightTruth};

const KPS: [f64; 4] = [0.5, 1.0, 2.0, 3.0];
const SETS: u64 = 6;

/// Four flights at KPS, each truth as `shape` makes it from the lab's.
fn flights(seed: u64, shape: impl Fn(usize, &mut FlightTruth)) -> Vec<FlightLog> {
    KPS.iter()
        .enumerate()
        .map(|(i, &kp)| {
            let mut t = FlightTruth::lab(kp, step_for(kp), seed * 10 + i as u64);
            shape(i, &mut t);
            let csv = flight_log(&t).to_csv();
            FlightLog::from_csv(&format!("kp{kp}.csv"), csv.as_bytes(), "t").expect("valid CSV")
        })
        .collect()
}

fn joint(logs: &[FlightLog], structure: HeightStructure, share: Share) -> HeightFit {
    let opts = HeightOptions {
        kp: KPS.to_vec(),
        joint: true,
        structure,
        share: Some(share),
        ..Default::default()
    };
    fit_height(logs, &opts).expect("fits").remove(0)
}

fn param<'a>(f: &'a HeightFit, name: &str) -> &'a quadid::identify::Param {
    f.params
        .iter()
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("{name} in {:?}", f.params))
}

/// The lagged loop's AIC minus the loop's, both fitted jointly sharing everything, and the
/// lagged fit.
fn lag_against_loop(logs: &[FlightLog]) -> (f64, HeightFit) {
    let simple = joint(logs, HeightStructure::Loop, Share::ALL);
    let lagged = joint(logs, HeightStructure::LoopLag, Share::ALL);
    (lagged.aic - simple.aic, lagged)
}

#[test]
fn a_lag_of_the_speed_loop_is_found_where_there_is_one_and_not_where_there_is_none() {
    // With a 0.15 s lag the lagged loop lowered the AIC by 40 to 100 in 6 of 6 sets while this
    // was built; without one it raised it by 0.2 to 2.2 (one parameter more, nothing gained)
    // in 6 of 6. The margin is the structure choice's own (10).
    let (mut found, mut false_alarms, mut mass_covered) = (0, 0, 0);
    for seed in 0..SETS {
        let (delta, lagged) = lag_against_loop(&flights(seed, |_, t| t.lag_s = 0.15));
        found += usize::from(delta < -10.0);
        let m = lagged.ci95["mass_kg"];
        mass_covered += usize::from(m[0] <= 0.42 && 0.42 <= m[1]);
        // The lag and the delay trade off, and with the height noise fed back through the
        // loop the fit settles on a somewhat longer lag and shorter delay (0.16 to 0.21 s and
        // 0.055 to 0.09 s, truth 0.15 and 0.1; README): measured to within that.
        assert!(
            (0.1..0.25).contains(&lagged.lag_s),
            "seed {seed}: tau {}",
            lagged.lag_s
        );
        let (delta, lagged) = lag_against_loop(&flights(seed, |_, _| {}));
        false_alarms += usize::from(delta < -10.0);
        assert!(lagged.lag_s < 0.1, "seed {seed}: tau {}", lagged.lag_s);
    }
    // The lagged loop's mass is biased along the lag-delay ridge (README): its interval's
    // coverage is printed for the README, not held.
    eprintln!("lag found in {found}/{SETS} sets, claimed without one in {false_alarms}/{SETS}; the lagged loop's mass interval held 0.42 kg in {mass_covered}/{SETS}");
    assert!(found >= 5, "found in {found}/{SETS}");
    assert!(false_alarms <= 1, "claimed in {false_alarms}/{SETS}");
}

#[test]
fn on_flights_without_noise_the_lagged_loop_gives_back_its_truth() {
    // Height and speed noise of 0.1 mm and 0.1 mm/s: what is left is the fit's own accuracy.
    // Within 1 % for the mass and 3 % for the lag, 5 ms for the delay (0.3 %, 1.6 % and
    // 1.7 ms while this was built).
    let logs = flights(0, |_, t| {
        t.lag_s = 0.15;
        t.noise_std_m = 1e-4;
        t.speed_noise_std_m_s = 1e-4;
        t.held_fraction = 0.0;
    });
    let f = joint(&logs, HeightStructure::LoopLag, Share::ALL);
    assert!((f.mass_kg / 0.42 - 1.0).abs() < 0.01, "m {}", f.mass_kg);
    assert!((f.lag_s / 0.15 - 1.0).abs() < 0.03, "tau {}", f.lag_s);
    assert!((f.delay_s - 0.1).abs() < 0.005, "T {}", f.delay_s);
    assert!((f.kd / 1.3 - 1.0).abs() < 0.02, "kd {}", f.kd);
}

#[test]
fn an_inner_gain_that_differs_per_flight_is_what_share_m_is_for() {
    // kd 1.1 to 1.7 over the four flights, one mass. Sharing kd, the flights are found to
    // disagree on it; sharing the mass alone, each flight's kd is fitted and the mass is right.
    let kds = [1.1, 1.3, 1.5, 1.7];
    let (mut kd_rejected, mut covered, mut mass_consistent) = (0, 0, 0);
    for seed in 0..SETS {
        let logs = flights(seed, |i, t| t.kd = kds[i]);
        let all = joint(&logs, HeightStructure::Loop, Share::ALL);
        let c = all
            .consistency
            .as_ref()
            .expect("a joint loop fit is tested");
        kd_rejected += usize::from(c.tests.iter().any(|t| t.parameter == "kd" && !t.consistent));
        let per = joint(&logs, HeightStructure::Loop, Share::default());
        let c = per
            .consistency
            .as_ref()
            .expect("a joint loop fit is tested");
        assert_eq!(
            c.tests
                .iter()
                .map(|t| t.parameter.as_str())
                .collect::<Vec<_>>(),
            ["mass_kg"],
            "share m tests the mass alone"
        );
        mass_consistent += usize::from(c.consistent);
        for (e, kd) in kds.iter().enumerate() {
            let p = param(&per, &format!("kd[{e}]"));
            covered += usize::from(p.ci95[0] <= *kd && *kd <= p.ci95[1]);
        }
        assert_eq!(per.kd, param(&per, "kd[0]").value);
        assert!((per.mass_kg - 0.42).abs() < 0.015, "m {}", per.mass_kg);
    }
    eprintln!(
        "kd rejected when shared in {kd_rejected}/{SETS}; per-flight kd covered {covered}/{}; mass consistent {mass_consistent}/{SETS}",
        4 * SETS
    );
    // Measured: 6/6, 23/24 and 6/6 (with the prediction errors' intervals alone, whose
    // coverage was 84-94 %: 19/24 and 5/6). At 95 % coverage 19 or fewer of 24 has a chance
    // of 0.7 %; at the consistency test's 1 %, two sets of six rejected 0.15 %.
    assert!(kd_rejected >= 5, "{kd_rejected}/{SETS}");
    assert!(covered >= 20, "{covered}/{}", 4 * SETS);
    assert!(mass_consistent >= 5, "{mass_consistent}/{SETS}");
}

#[test]
fn a_mass_that_grows_with_kp_is_offered_the_lag_which_does_not_explain_it() {
    let masses = [0.42, 0.48, 0.55, 0.61];
    let mut supported = 0;
    for seed in 0..SETS {
        let logs = flights(seed, |i, t| t.mass_kg = masses[i]);
        let f = joint(&logs, HeightStructure::Loop, Share::ALL);
        let c = f.consistency.as_ref().expect("a joint loop fit is tested");
        assert!(!c.consistent, "seed {seed}: {}", c.summary);
        let r = c
            .richer
            .as_ref()
            .expect("disagreeing flights are offered the lag");
        assert_eq!(r.structure, "loop_lag");
        assert_eq!(r.consistency.structure, "loop_lag");
        assert_eq!(r.consistency.per_flight.len(), 4);
        assert!(r.params.iter().any(|p| p.name == "lag_s"));
        assert!(f.warnings.contains(&r.summary), "{:?}", f.warnings);
        supported += usize::from(r.supported);
    }
    eprintln!("the lag called the explanation of a growing mass in {supported}/{SETS} sets");
    assert!(supported <= 1, "{supported}/{SETS}");
}
