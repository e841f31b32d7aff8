//! Records that do not start at rest: a step at the very first sample, and a record cut from
//! the middle of a run. The default initial condition (`auto`) must find the account of the
//! start the data support, and a fit that explains nothing must say so.
//!
//! Tolerances: the true model's own fit % on the noisy samples is the ceiling a fit is held to
//! (within 1 point); the noise-free truth is known, so the fitted models are also held to it by
//! their simulated fit to the noise-free response (≥ 97 %), and the mid-run fit's poles and delay
//! to the truth (1 % output noise over 1 667 samples: a few % on the coefficients).

use quadid::identify::{self, DelayOption, InitialCondition, TfOptions};
use quadid::log::FlightLog;
use quadid::model::pitch::PitchModel;
use quadid::model::TransferFunction;
use quadid::simulate::forced_response;
use quadid::synth::Rng;

fn log(name: &str, t: &[f64], u: &[f64], y: &[f64]) -> FlightLog {
    FlightLog::new(
        name,
        t.to_vec(),
        vec![("u".to_string(), u.to_vec()), ("y".to_string(), y.to_vec())],
    )
    .expect("valid log")
}

fn noisy(y: &[f64], std: f64, seed: u64) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    y.iter().map(|v| v + std * rng.normal()).collect()
}

/// The closed-loop pitch of the report with a 60 ms delay: a 5° reference from the very first
/// sample, the stand at rest at 0 before it.
fn step_at_first_sample() -> (FlightLog, Vec<f64>) {
    let g = PitchModel {
        delay: 0.06,
        ..PitchModel::REPORT
    }
    .transfer_function()
    .expect("valid");
    let t: Vec<f64> = (0..400).map(|k| k as f64 * 0.03).collect();
    let u = vec![5f64.to_radians(); t.len()];
    let y = forced_response(&g, &t, &u, None).expect("simulates").output;
    (log("pitch_step.csv", &t, &u, &noisy(&y, 0.002, 5)), y)
}

fn opts(initial: InitialCondition) -> TfOptions {
    TfOptions {
        poles: 2,
        zeros: 1,
        delay: DelayOption::Estimate,
        initial,
        ..Default::default()
    }
}

fn fit_to_truth(fit: &identify::TfFit, log: &FlightLog, truth: &[f64]) -> f64 {
    // The fitted model from the same initial condition, against the noise-free response.
    let g = fit.model();
    let u = log.column("u").expect("u");
    let y = match fit.initial {
        InitialCondition::Zero => {
            forced_response(&g, log.time(), u, None)
                .expect("sim")
                .output
        }
        _ => return f64::NAN,
    };
    identify::stats::fit_percent(truth, &y, None)
}

#[test]
fn a_step_at_the_first_sample_is_fitted_from_zero_and_rest_is_flagged() {
    let (log, truth) = step_at_first_sample();
    let fit = identify::fit_tf(std::slice::from_ref(&log), &opts(InitialCondition::Auto))
        .expect("fits")
        .remove(0);
    assert_ne!(
        fit.initial,
        InitialCondition::Rest,
        "{}",
        fit.initial_choice
    );
    // The true model's own fit % on these noisy samples is the ceiling (the noise floor).
    let ceiling = identify::stats::fit_percent(log.column("y").expect("y"), &truth, None);
    assert!(
        fit.fit_percent > ceiling - 1.0,
        "{} against the true model's {ceiling} ({})",
        fit.fit_percent,
        fit.initial_choice
    );
    assert!(fit.warnings.is_empty(), "{:?}", fit.warnings);
    if fit.initial == InitialCondition::Zero {
        let f = fit_to_truth(&fit, &log, &truth);
        assert!(f > 97.0, "against the noise-free response: {f}");
    }
    // At rest at the first input, the step is invisible: nothing to explain, and it says so.
    let rest = identify::fit_tf(std::slice::from_ref(&log), &opts(InitialCondition::Rest))
        .expect("fits")
        .remove(0);
    assert!(rest.fit_percent < 20.0, "{}", rest.fit_percent);
    assert!(
        !rest.warnings.is_empty(),
        "a fit that explains nothing must warn"
    );
}

/// A 2-pole, 1-zero system under a random binary input, the record cut 10 s into the run.
#[test]
fn a_record_cut_mid_run_is_fitted_with_its_initial_state_and_beats_the_smaller_model() {
    let g = TransferFunction::with_delay(vec![1.5, 3.0], vec![1.0, 1.2, 4.0], 0.09).expect("valid");
    let dt = 0.03;
    let t_all: Vec<f64> = (0..2000).map(|k| k as f64 * dt).collect();
    let mut rng = Rng::new(17);
    let mut level = 1.0;
    let u_all: Vec<f64> = (0..t_all.len())
        .map(|k| {
            if k % 25 == 0 && rng.uniform() < 0.5 {
                level = -level;
            }
            level
        })
        .collect();
    let y_all = forced_response(&g, &t_all, &u_all, None)
        .expect("sim")
        .output;
    let cut = 333;
    let t: Vec<f64> = t_all[cut..].iter().map(|v| v - t_all[cut]).collect();
    let (u, y) = (&u_all[cut..], &y_all[cut..]);
    let scale = y.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let log = log("midrun.csv", &t, u, &noisy(y, 0.01 * scale, 3));
    let full = identify::fit_tf(std::slice::from_ref(&log), &opts(InitialCondition::Auto))
        .expect("fits")
        .remove(0);
    let smaller = identify::fit_tf(
        std::slice::from_ref(&log),
        &TfOptions {
            zeros: 0,
            ..opts(InitialCondition::Auto)
        },
    )
    .expect("fits")
    .remove(0);
    assert!(
        full.fit_percent >= smaller.fit_percent - 1e-6,
        "the 2-pole 1-zero model contains the 2-pole one: {} < {}",
        full.fit_percent,
        smaller.fit_percent
    );
    // 1 % noise: a right model fits the record to about 100·(1 − 0.01·scale/rms(y − ȳ)) ≈ 97 %.
    assert!(
        full.fit_percent > 90.0,
        "{} ({})",
        full.fit_percent,
        full.initial_choice
    );
    let den = &full.den;
    assert!(
        (den[2] / den[0] - 4.0).abs() < 0.2 && (den[1] / den[0] - 1.2).abs() < 0.1,
        "{den:?}"
    );
    assert!((full.delay_s - 0.09).abs() < 0.01, "{}", full.delay_s);
}

/// A record that starts in hover at 1 m (a height step at 5 s): from rest at zero the first
/// height would be 0, which alone costs more than the rest fit's whole error, so `auto` does
/// not fit the zero start, says so, and gives the rest fit itself. The bound it uses is checked
/// against the zero fit made on request.
#[test]
fn a_record_that_starts_in_hover_is_not_fitted_from_zero_and_says_why() {
    let g = TransferFunction::new(vec![2.4], vec![1.0, 3.1, 2.4]).expect("valid");
    let t: Vec<f64> = (0..400).map(|k| k as f64 * 0.065).collect();
    let u: Vec<f64> = t
        .iter()
        .map(|&t| if t >= 5.0 { 1.5 } else { 1.0 })
        .collect();
    // In hover at 1 m from before the record: the response to the step on top of it.
    let step: Vec<f64> = u.iter().map(|v| v - 1.0).collect();
    let dy = forced_response(&g, &t, &step, None)
        .expect("simulates")
        .output;
    let h: Vec<f64> = dy.iter().map(|v| 1.0 + v).collect();
    let log = log("hover.csv", &t, &u, &noisy(&h, 0.005, 9));
    let o = |initial| TfOptions {
        zeros: 0,
        delay: DelayOption::None,
        ..opts(initial)
    };
    let auto = identify::fit_tf(std::slice::from_ref(&log), &o(InitialCondition::Auto))
        .expect("fits")
        .remove(0);
    assert_eq!(
        auto.initial,
        InitialCondition::Rest,
        "{}",
        auto.initial_choice
    );
    assert!(
        auto.initial_choice.contains("zero not fitted"),
        "{}",
        auto.initial_choice
    );
    let rest = identify::fit_tf(std::slice::from_ref(&log), &o(InitialCondition::Rest))
        .expect("fits")
        .remove(0);
    assert_eq!(auto.den, rest.den, "auto is the rest fit itself");
    // The zero fit, made on request, is no better than the bound said (n·ln(SSE/n) + 2p with
    // SSE at least the first sample's square).
    let zero = identify::fit_tf(std::slice::from_ref(&log), &o(InitialCondition::Zero))
        .expect("fits")
        .remove(0);
    let bound: f64 = auto
        .initial_choice
        .split("AIC >= ")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .and_then(|s| s.parse().ok())
        .expect("the bound is in the text");
    let n = log.time().len() as f64;
    let zero_aic = n * (zero.sse / n).ln() + 2.0 * zero.params.len() as f64;
    assert!(
        zero_aic >= bound - 0.05,
        "zero's AIC {zero_aic} under the bound {bound}"
    );
    assert!(zero.fit_percent < rest.fit_percent);
}

/// A height record cut while the loop is still moving: the drone 8 cm above the level it
/// settles at and sinking at 15 cm/s when the log starts, a 0.3 m step at 2 s (the report's
/// loop, m 0.42 kg, kd 0.9, kp 1, a 0.1 s delay inside; 65 ms samples, 3 mm altimeter noise
/// outside the loop, no speed logged). `auto` must find the start, and the physics with it.
///
/// Tolerances: the noise is white and outside the loop, so the fit's own 95 % intervals are
/// exact to first order: the truth must lie inside the chosen fit's, and the start's estimates
/// within 4 of their standard errors (a 1-in-15 000 miss for one normal estimate). From rest
/// the same record must pin the mass far worse, or it would not test the choice.
#[test]
fn a_height_record_that_starts_in_motion_is_fitted_from_its_estimated_start() {
    use quadid::identify::height::loop_sim::LoopPhysics;
    use quadid::identify::height::HeightStructure;
    use quadid::identify::{fit_height, HeightOptions};
    let (m, kd, kp, delay) = (0.42, 0.9, 1.0, 0.1);
    let start = [0.08, -0.15];
    let t: Vec<f64> = (0..216).map(|k| k as f64 * 0.065).collect();
    let r: Vec<f64> = t
        .iter()
        .map(|&t| if t >= 2.0 { 0.3 } else { 0.0 })
        .collect();
    let (h, _) = LoopPhysics::new(m, kd, delay).simulate_from(&t, &r, kp, start);
    let h_ref: Vec<f64> = r.iter().map(|r| 1.0 + r).collect();
    let mut rng = Rng::new(11);
    let h: Vec<f64> = h.iter().map(|h| 1.0 + h + 0.003 * rng.normal()).collect();
    let log = FlightLog::new(
        "cut_in_motion.csv",
        t.clone(),
        vec![("h_ref".into(), h_ref), ("h".into(), h)],
    )
    .expect("valid log");
    let fit = |initial| {
        let opts = HeightOptions {
            kp: vec![kp],
            structure: HeightStructure::Loop,
            window: Some([t[0], t[t.len() - 1]]),
            initial,
            ..HeightOptions::default()
        };
        fit_height(std::slice::from_ref(&log), &opts)
            .expect("fits")
            .remove(0)
    };
    let auto = fit(InitialCondition::Auto);
    let rest = fit(InitialCondition::Rest);
    eprintln!(
        "auto: {} | m {:.4} {:?}; rest: m {:.4} {:?}",
        auto.initial_choice, auto.mass_kg, auto.ci95["mass_kg"], rest.mass_kg, rest.ci95["mass_kg"]
    );
    assert_eq!(
        auto.initial,
        InitialCondition::Estimate,
        "{}",
        auto.initial_choice
    );
    assert!(auto.initial_choice.starts_with("auto: estimate"));
    for (name, truth) in [("mass_kg", m), ("kd", kd), ("delay_s", delay)] {
        let [lo, hi] = auto.ci95[name];
        assert!(
            lo <= truth && truth <= hi,
            "{name}: {truth} outside {lo} .. {hi}"
        );
    }
    for (i, truth) in start.iter().enumerate() {
        let p = auto
            .param(&format!("x0[0][{i}]"))
            .expect("the start is a parameter");
        assert!(
            (p.value - truth).abs() < 4.0 * p.std_error,
            "x0[0][{i}]: {} ± {} against {truth}",
            p.value,
            p.std_error
        );
    }
    // From rest the start's transient is read as noise: the mass is lost in an interval
    // over ten times as wide.
    let width = |f: &identify::HeightFit| f.ci95["mass_kg"][1] - f.ci95["mass_kg"][0];
    assert!(
        width(&rest) > 10.0 * width(&auto),
        "{} vs {}",
        width(&rest),
        width(&auto)
    );
    assert_eq!(rest.initial, InitialCondition::Rest);
    // Validated on its own record, the model is run from the start fitted there again (as
    // compare estimates an initial condition): its fit % is at least the fit's own, which
    // minimised the prediction errors rather than the simulated output's, and close to it.
    let own = auto.fit_percent;
    let checked = identify::validate(
        &identify::Fit::Height(auto),
        &log,
        &identify::ValidateOptions {
            window: Some([t[0], t[t.len() - 1]]),
            ..Default::default()
        },
    )
    .expect("validates");
    assert!(
        checked.fit_percent >= own - 1e-6 && checked.fit_percent < own + 1.0,
        "validated {} against the fit's {own}",
        checked.fit_percent
    );
}

/// The sample data's height step sampled 20 000 times in 25 s (1.25 ms), the record starting
/// in hover: with the initial states free, the fit must find what the rest fit finds. The
/// state-variable filters then see the hover as a transient from zero, and from their estimate
/// alone (10.6/(s² + 14 s + 10.6)) the fit crawled to its iteration limit at 93.8 % against
/// the rest fit's 97.3 %. Tolerance: `estimate` contains every start `rest` can express up to
/// the offset (here G(0)·h₀, within noise of h₀), so its fit % may differ from rest's only by
/// that offset's share, well under 0.05 points on 20 000 samples of 5 mm noise.
#[test]
fn a_finely_sampled_record_from_hover_fits_as_well_with_its_states_free() {
    use quadid::synth::{height_log, sample_height_truth, HeightTruth};
    let truth = HeightTruth {
        dt: 25.0 / 20_000.0,
        ..sample_height_truth()
    };
    let csv = height_log(&truth).to_csv();
    let log = FlightLog::from_csv("fine.csv", csv.as_bytes(), "t").expect("valid");
    let o = |initial| TfOptions {
        input: "h_ref".into(),
        output: "h".into(),
        noise: identify::NoiseKind::White,
        initial,
        ..Default::default()
    };
    let fit = |initial| {
        identify::fit_tf(std::slice::from_ref(&log), &o(initial))
            .expect("fits")
            .remove(0)
    };
    let (rest, free) = (fit(InitialCondition::Rest), fit(InitialCondition::Estimate));
    assert!(
        matches!(free.status, identify::FitStatus::Converged),
        "{:?} after {} iterations",
        free.status,
        free.iterations
    );
    assert!(
        free.fit_percent > rest.fit_percent - 0.05,
        "estimate {} against rest {}: {:?} {:?}",
        free.fit_percent,
        rest.fit_percent,
        free.num,
        free.den
    );
}
