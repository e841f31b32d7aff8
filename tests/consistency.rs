//! Whether one drone's flights at several kp agree on its physics: the joint loop fit's
//! consistency test against sets of simulated flights whose truth the test knows (one physics
//! at every kp, or a mass that grows with kp as on the real drone).

use quadid::identify::height::{HeightStructure, Share};
use quadid::identify::{fit_height, HeightOptions};
use quadid::log::FlightLog;
use quadid::montecarlo::step_for;
use quadid::synth::{flight_log, FlightTruth};

const KPS: [f64; 4] = [0.5, 1.0, 2.0, 3.0];

fn joint(masses: [f64; 4], seed: u64) -> quadid::identify::HeightFit {
    let logs: Vec<FlightLog> = KPS
        .iter()
        .zip(masses)
        .enumerate()
        .map(|(i, (&kp, m))| {
            let mut t = FlightTruth::lab(kp, step_for(kp), seed * 10 + i as u64);
            t.mass_kg = m;
            let csv = flight_log(&t).to_csv();
            FlightLog::from_csv(&format!("kp{kp}.csv"), csv.as_bytes(), "t").expect("valid CSV")
        })
        .collect();
    let opts = HeightOptions {
        kp: KPS.to_vec(),
        joint: true,
        structure: HeightStructure::Loop,
        // One physics at every kp: the mass, kd and the delay shared, and all three tested.
        share: Some(Share::ALL),
        ..Default::default()
    };
    fit_height(&logs, &opts).expect("fits").remove(0)
}

/// Over 20 sets of four flights: how many the test calls inconsistent, and for which
/// parameters.
fn rejections(masses: [f64; 4]) -> (usize, usize) {
    let (mut any, mut mass) = (0, 0);
    for seed in 0..20 {
        let f = joint(masses, seed);
        let c = f
            .consistency
            .expect("a joint loop fit has a consistency report");
        assert_eq!(c.per_flight.len(), 4);
        assert_eq!(c.tests.len(), 3);
        assert_eq!(c.consistent, c.tests.iter().all(|t| t.consistent));
        assert_eq!(!c.consistent, f.warnings.contains(&c.summary));
        any += usize::from(!c.consistent);
        mass += usize::from(
            c.tests
                .iter()
                .any(|t| t.parameter == "mass_kg" && !t.consistent),
        );
    }
    eprintln!("masses {masses:?}: {any}/20 sets inconsistent, {mass}/20 on the mass");
    (any, mass)
}

#[test]
fn a_mass_that_grows_with_kp_is_found_inconsistent() {
    // The real drone's per-flight loop masses rise with kp; flights simulated so (0.42 to
    // 0.61 kg at kp 0.5 to 3) are called inconsistent on the mass in every set (30 of 30 while
    // this was built).
    let (any, mass) = rejections([0.42, 0.48, 0.55, 0.61]);
    assert!(mass >= 19 && any >= 19, "mass {mass}/20, any {any}/20");
}

#[test]
fn one_physics_at_every_kp_is_mostly_found_consistent() {
    // The test is only as good as the per-flight intervals. With the prediction errors'
    // alone (coverage 84-94 %) it rejected 11 of 30 sets of one physics; with the loop's own
    // noise fed back in them (coverage 92-99 %, README) it rejects none of these 20. At the
    // test's 1 %, 3 or more of 20 has a chance of 0.1 %: at most 2.
    let (any, mass) = rejections([0.42; 4]);
    assert!(any <= 2, "{any}/20 sets of one physics called inconsistent");
    assert!(
        mass <= 2,
        "{mass}/20 sets of one mass called inconsistent on the mass"
    );
}
