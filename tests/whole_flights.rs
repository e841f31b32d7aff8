//! Whole simulated flights, shaped unlike data/: on the ground, take-off, a step, landing with
//! the reference back to 0 and the motors cut, the noise inside the loop (the controller acts on
//! the measured height and speed). The default height fit must find the step, reject the rest
//! with its reasons, choose the loop's physics, and give the physics back with intervals that
//! cover it.

use quadid::identify::{
    self, height::HeightStructure, FitStatus, HeightOptions, NoiseKind, SegmentChoice,
};
use quadid::log::FlightLog;
use quadid::montecarlo::{height_coverage, step_for};
use quadid::synth::{flight_log, FlightTruth};

fn log_of(truth: &FlightTruth) -> FlightLog {
    let csv = flight_log(truth).to_csv();
    FlightLog::from_csv("flight.csv", csv.as_bytes(), "t").expect("valid CSV")
}

fn default_fit(truth: &FlightTruth) -> identify::HeightFit {
    let opts = HeightOptions {
        kp: vec![truth.kp],
        ..Default::default()
    };
    identify::fit_height(&[log_of(truth)], &opts)
        .expect("fits")
        .remove(0)
}

#[test]
fn the_default_fit_of_whole_flights_uses_the_mid_flight_step_and_the_loops_physics() {
    // Four flights at kp 0.5, 1, 2 and 3 (the seeds fixed): take-off at 2 s, the step at 20 s,
    // landing at 40 s with the motors cut near the ground.
    for kp in [0.5, 1.0, 2.0, 3.0] {
        let truth = FlightTruth::lab(kp, step_for(kp), 41);
        let fit = default_fit(&truth);
        let segs = &fit.segments;
        assert_eq!(segs.len(), 3, "kp {kp}: {segs:?}");
        assert!(
            !segs[0].kept && segs[0].reason.contains("from the ground"),
            "{:?}",
            segs[0]
        );
        assert!(
            segs[1].used && (segs[1].step_time_s - 20.0).abs() < 0.07,
            "{:?}",
            segs[1]
        );
        assert!(
            !segs[2].kept && segs[2].reason.contains("to the ground"),
            "{:?}",
            segs[2]
        );
        // The loop's physics: the closed loop, or (these logs record the command and the speed
        // the loop acted on) the plant in its place, which `structure_choice` accounts for.
        assert!(
            matches!(
                fit.structure,
                HeightStructure::Loop | HeightStructure::Plant
            ),
            "kp {kp}: {:?}: {}",
            fit.structure,
            fit.structure_choice
        );
        assert!(
            fit.structure_choice.contains("plant"),
            "kp {kp}: {}",
            fit.structure_choice
        );
        assert_eq!(fit.status, FitStatus::Converged);
        // The mass is held to its own 95 % interval widened by half (a single flight: the
        // Monte Carlo below checks the coverage itself) and to 15 % (kp 0.5's interval is ±10 %).
        let [lo, hi] = fit.ci95["mass_kg"];
        let half = 0.75 * (hi - lo);
        assert!(
            (fit.mass_kg - 0.42).abs() < half,
            "kp {kp}: {} [{lo}, {hi}]",
            fit.mass_kg
        );
        assert!(
            (fit.mass_kg - 0.42).abs() < 0.15 * 0.42,
            "kp {kp}: {}",
            fit.mass_kg
        );
        assert!(fit.warnings.is_empty(), "{:?}", fit.warnings);
    }
}

#[test]
fn steps_cut_short_too_small_or_saturated_are_rejected_with_their_reason() {
    // A flight with four steps after take-off: a good one, one too small against the noise,
    // a saturating one (kp·Δh = 2 m/s), and one cut short by the landing 2 s after it.
    let truth = FlightTruth {
        schedule: vec![
            (2.0, 1.0),
            (12.0, 1.3),
            (24.0, 1.302),
            (34.0, 0.302),
            (46.0, 1.0),
            (48.0, 0.0),
        ],
        duration_s: 56.0,
        ..FlightTruth::lab(2.0, 0.3, 7)
    };
    let fit = default_fit(&truth);
    let reasons: Vec<(f64, bool, &str)> = fit
        .segments
        .iter()
        .map(|s| (s.step_time_s, s.used, s.reason.as_str()))
        .collect();
    let find = |t: f64| {
        fit.segments
            .iter()
            .find(|s| (s.step_time_s - t).abs() < 0.07)
            .unwrap_or_else(|| panic!("no segment at {t}: {reasons:?}"))
    };
    assert!(find(12.0).used, "{reasons:?}");
    assert!(find(24.0).reason.contains("noise"), "{reasons:?}");
    assert!(find(34.0).reason.contains("saturates"), "{reasons:?}");
    assert!(find(46.0).reason.contains("cut short"), "{reasons:?}");
    assert!(find(48.0).reason.contains("ground"), "{reasons:?}");
    assert!(!fit.saturated);
}

#[test]
fn only_a_saturated_step_gives_a_fit_with_a_warning() {
    let truth = FlightTruth::lab(2.0, 1.0, 9);
    let fit = default_fit(&truth);
    assert!(fit.segments.iter().any(|s| s.used && s.saturated));
    assert!(
        fit.warnings.iter().any(|w| w.contains("saturated")),
        "{:?}",
        fit.warnings
    );
}

#[test]
fn all_clean_steps_can_be_fitted_jointly() {
    let truth = FlightTruth {
        schedule: vec![(2.0, 1.0), (12.0, 1.3), (26.0, 1.0), (40.0, 0.0)],
        duration_s: 48.0,
        ..FlightTruth::lab(1.0, 0.3, 12)
    };
    let opts = HeightOptions {
        kp: vec![1.0],
        segments: SegmentChoice::All,
        structure: HeightStructure::Loop,
        ..Default::default()
    };
    let fit = identify::fit_height(&[log_of(&truth)], &opts)
        .expect("fits")
        .remove(0);
    assert_eq!(fit.window.len(), 2, "{:?}", fit.segments);
    assert!((fit.mass_kg - 0.42).abs() < 0.1 * 0.42, "{}", fit.mass_kg);
}

#[test]
fn a_given_window_still_overrides_the_segments() {
    let truth = FlightTruth::lab(1.0, 0.5, 3);
    let opts = HeightOptions {
        kp: vec![1.0],
        window: Some([19.8, 39.0]),
        ..Default::default()
    };
    let fit = identify::fit_height(&[log_of(&truth)], &opts)
        .expect("fits")
        .remove(0);
    assert!(fit.segments.is_empty());
    assert!((fit.window[0][0] - 19.8).abs() < 0.07);
}

/// The reduced Monte Carlo (the full one, 100 flights at each of four kp, is
/// `cargo run --release --example coverage`, its figures in the README). Over 24 flights at
/// each of two kp the 95 % intervals must cover the truth in at least 20 (83 %): with a true
/// coverage of 95 % that fails with probability under 1 % (binomial), while the white-noise
/// intervals (coverage 46–62 % on such data) fail it; the intervals are no wider than they
/// need be (the mean standard error at most 1.6× the RMSE: over 24 flights the RMSE itself
/// scatters by about 1/√48 = 14 %, so 1.6 is over 3 of those); and the mass RMSE is held to 2×
/// its Cramér–Rao bound.
#[test]
fn intervals_cover_the_truth_over_many_flights_and_the_mass_is_efficient() {
    let rows = height_coverage(&[1.0, 3.0], 24, HeightStructure::Loop, NoiseKind::Ar, 500);
    check_24_flights(&rows, 20);
}

/// The reduced Monte Carlos' bounds over 24 flights per kp: at least 23 fitted, each interval
/// covering the truth in at least `covered` of them, the mean standard error at most 1.6× the
/// RMSE, and the mass RMSE at most 2× its Cramér–Rao bound.
fn check_24_flights(rows: &[quadid::montecarlo::CoverageRow], covered: usize) {
    for r in rows {
        eprintln!(
            "kp {} {}: coverage {:.2}, bias {:+.4}, rmse {:.4}, mean se {:.4}, crb {:.4}",
            r.kp, r.parameter, r.coverage, r.bias, r.rmse, r.mean_std_error, r.crb
        );
        assert!(r.flights >= 23, "{r:?}");
        assert!(r.coverage >= covered as f64 / 24.0, "{r:?}");
        assert!(r.mean_std_error <= 1.6 * r.rmse, "{r:?}");
        if r.parameter == "mass_kg" {
            assert!(r.rmse <= 2.0 * r.crb, "{r:?}");
        }
    }
}

/// The same on logs without the command and the speed (t, h_ref and h, as the kit's logs are),
/// where the level of the speed noise the loop acts on is read off the heights: at kp 0.5 and 2
/// (the slowest loop and a fast one), 24 flights each. The full run measured 93.7–96.7 % here
/// (README, 300 flights per kp), and on other flights down to 90.7 % (the mass at kp 0.5), so
/// the bound is 19 of 24 (79 %), which a true 90.7 % misses with probability 2.0 % (binomial);
/// before that level was read these intervals covered kd in 63 % of flights at kp 0.5, which
/// passes it with probability 7 %. The
/// mass RMSE is held to 2× the Cramér–Rao bound of the heights alone (the full run: 1.0–1.2×).
#[test]
fn intervals_cover_the_truth_on_logs_without_the_speed() {
    let rows = quadid::montecarlo::height_coverage_of(
        &[0.5, 2.0],
        24,
        HeightStructure::Loop,
        NoiseKind::Ar,
        0,
        700,
        quadid::montecarlo::World::HEIGHTS_ONLY,
    );
    check_24_flights(&rows, 19);
}

/// Such a fit says where its intervals' level comes from; with the full bootstrap asked for, the
/// refits draw at the level read off the heights.
#[test]
fn a_fit_of_a_log_without_the_speed_says_where_its_speed_noise_level_comes_from() {
    let truth = FlightTruth::lab(0.5, step_for(0.5), 42);
    let table = flight_log(&truth).heights_only();
    let log = FlightLog::from_csv("bare.csv", table.to_csv().as_bytes(), "t").expect("valid CSV");
    let opts = HeightOptions {
        kp: vec![0.5],
        structure: HeightStructure::Loop,
        ..Default::default()
    };
    let fit = identify::fit_height(std::slice::from_ref(&log), &opts)
        .expect("fits")
        .remove(0);
    assert!(
        fit.method.contains("read off the heights"),
        "{}",
        fit.method
    );
    let checked = identify::fit_height(
        &[log],
        &HeightOptions {
            bootstrap: 40,
            ..opts
        },
    )
    .expect("fits")
    .remove(0);
    assert!(
        checked.method.contains("in full; altimeter sigma")
            && checked.method.contains("m/s read off the heights)"),
        "{}",
        checked.method
    );
    assert!(checked.warnings.is_empty(), "{:?}", checked.warnings);
    // The full bootstrap only widens.
    let (a, b) = (
        fit.param("mass_kg").unwrap(),
        checked.param("mass_kg").unwrap(),
    );
    assert!(
        b.std_error >= a.std_error,
        "{} {}",
        b.std_error,
        a.std_error
    );
}

/// With a gust force on the flights (0.01 N, 1 s correlation: a disturbance the logged speed
/// does not hold and no fit models) the residuals exceed the noise, and the excess is read off
/// the heights as a disturbance the loop acts on. Over 300 flights per kp the mass was then
/// covered 94.0–97.3 % (96.7 % at kp 1), and 84–89 % (84.0 % at kp 1) before it was read
/// (README). Here 36 flights at kp 1: at least 31 covered (86 %), which a true 96.7 % misses
/// with probability 0.1 % and a true 84 % passes with probability 47 % (binomial): a reduced
/// check of the reading, not of the figure. kd, the least covered under a gust (93 % at kp 1),
/// and the delay are held to 29 and 31 of 36 (a true 93 % misses 29 with probability 0.3 %).
#[test]
fn a_gust_the_logged_speed_does_not_hold_is_read_off_the_heights() {
    let world = quadid::montecarlo::World {
        gust_std_n: 0.01,
        gust_tau_s: 1.0,
        ..quadid::montecarlo::World::LAB
    };
    let rows = quadid::montecarlo::height_coverage_of(
        &[1.0],
        36,
        HeightStructure::Loop,
        NoiseKind::Ar,
        0,
        900,
        world,
    );
    for r in &rows {
        eprintln!(
            "kp {} {}: coverage {:.2}, rmse {:.4}, mean se {:.4}",
            r.kp, r.parameter, r.coverage, r.rmse, r.mean_std_error
        );
        assert!(r.flights >= 35, "{r:?}");
        let bound = match r.parameter.as_str() {
            "kd" => 29.0,
            _ => 31.0,
        };
        assert!(r.coverage >= bound / 36.0, "{r:?}");
    }
}
