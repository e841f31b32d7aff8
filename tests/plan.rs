//! The next experiment, checked by flying it: a loop model of one simulated flight proposes
//! the flight that shrinks its mass interval most; the simulator flies that proposal and a
//! joint fit of both flights gives the interval the plan predicted. Likewise a pitch-sine
//! model of six sinusoid files proposes a seventh.

use quadid::identify::height::HeightStructure;
use quadid::identify::plan::{plan, PlanOptions};
use quadid::identify::{fit_height, Fit, HeightFit, HeightOptions};
use quadid::log::FlightLog;
use quadid::montecarlo::step_for;
use quadid::synth::{flight_log, FlightTruth};

fn log_of(t: &FlightTruth, name: &str) -> FlightLog {
    FlightLog::from_csv(name, flight_log(t).to_csv().as_bytes(), "t").expect("valid CSV")
}

fn loop_fit(logs: &[FlightLog], kps: Vec<f64>) -> HeightFit {
    let opts = HeightOptions {
        kp: kps,
        structure: HeightStructure::Loop,
        joint: logs.len() > 1,
        ..Default::default()
    };
    fit_height(logs, &opts).expect("fits").remove(0)
}

fn half_width(f: &HeightFit) -> f64 {
    let [lo, hi] = f.ci95["mass_kg"];
    (hi - lo) / 2.0
}

#[test]
fn flying_the_top_proposal_shrinks_the_mass_interval_as_predicted() {
    let mut ratios = Vec::new();
    for seed in 0..8u64 {
        let first = FlightTruth::lab(1.0, step_for(1.0), 2000 + seed);
        let first_log = log_of(&first, "first.csv");
        let model = loop_fit(std::slice::from_ref(&first_log), vec![1.0]);
        let p = plan(&Fit::Height(model.clone()), &PlanOptions::default()).expect("plans");
        assert_eq!(p.experiments.len(), 6);
        // Best first, each within the limits: kp·Δh under the speed limit, Δh at most 1 m.
        for w in p.experiments.windows(2) {
            assert!(w[0].mass_shrink <= w[1].mass_shrink);
        }
        for e in &p.experiments {
            assert!(
                e.kp * e.step_m <= 0.95 + 1e-9 && e.step_m <= 1.0 + 1e-12,
                "{e:?}"
            );
            assert!(
                e.mass_shrink < 1.0,
                "another flight always adds information: {e:?}"
            );
        }
        let top = &p.experiments[0];
        let [lo, hi] = top.predicted_ci95["mass_kg"];
        let predicted = (hi - lo) / 2.0;
        // Fly it: the lab's flight with the proposed gain and step (the schedule's shape).
        assert!(top.schedule.starts_with("0@0,1@2,"), "{}", top.schedule);
        let second = FlightTruth::lab(top.kp, top.step_m, 3000 + seed);
        let joint = loop_fit(
            &[first_log, log_of(&second, "second.csv")],
            vec![1.0, top.kp],
        );
        let actual = half_width(&joint);
        eprintln!(
            "seed {seed}: present ±{:.4} kg, top kp {} step {:.3} m, predicted ±{predicted:.4}, flown ±{actual:.4}",
            half_width(&model),
            top.kp,
            top.step_m
        );
        ratios.push(actual / predicted);
    }
    ratios.sort_by(f64::total_cmp);
    let median = 0.5 * (ratios[3] + ratios[4]);
    // "At least as much as predicted, within 20 %": the flown half-width at most 1.2 times
    // the predicted one, in the median over eight pairs of flights (single flights scatter:
    // an interval's half-width is itself an estimate).
    assert!(median <= 1.2, "flown/predicted half-widths {ratios:?}");
    assert!(median >= 0.6, "the plan is far too pessimistic: {ratios:?}");
}

#[test]
fn a_plan_needs_a_loop_model_and_sane_limits() {
    let t = FlightTruth::lab(1.0, step_for(1.0), 1);
    let model = Fit::Height(loop_fit(&[log_of(&t, "a.csv")], vec![1.0]));
    let bad = PlanOptions {
        kps: vec![-1.0],
        ..Default::default()
    };
    let e = plan(&model, &bad).expect_err("a negative gain");
    assert!(e.to_string().contains("kps"), "{e}");
    let bad = PlanOptions {
        max_step_m: 0.0,
        ..Default::default()
    };
    assert!(plan(&model, &bad)
        .expect_err("no step")
        .to_string()
        .contains("max_step_m"));
    // A joint model with kd and the delay per flight (the default share): a new flight would
    // bring its own, which this plan cannot weigh.
    let other = FlightTruth::lab(2.0, step_for(2.0), 2);
    let joint = loop_fit(
        &[log_of(&t, "a.csv"), log_of(&other, "b.csv")],
        vec![1.0, 2.0],
    );
    assert!(joint.params.iter().any(|p| p.name == "kd[1]"));
    let e = plan(&Fit::Height(joint), &PlanOptions::default()).expect_err("per-flight kd");
    assert!(e.to_string().contains("per flight"), "{e}");
}

mod pitch {
    use quadid::identify::pitch::{plan_pitch, PitchPlanOptions};
    use quadid::identify::{fit_pitch_sine, PitchFit, PitchSineOptions};
    use quadid::log::FlightLog;
    use quadid::synth::{pitch_files_truth, pitch_sine_files, PitchFilesTruth};

    fn logs(truth: &PitchFilesTruth, prefix: &str) -> Vec<FlightLog> {
        pitch_sine_files(truth)
            .into_iter()
            .map(|(name, t)| {
                FlightLog::from_csv(&format!("{prefix}{name}"), t.to_csv().as_bytes(), "t")
                    .expect("csv")
            })
            .collect()
    }

    fn fit(logs: &[FlightLog]) -> PitchFit {
        fit_pitch_sine(logs, &PitchSineOptions::default()).expect("fits")
    }

    fn half_widths(f: &PitchFit) -> Vec<(String, f64)> {
        f.params
            .iter()
            .map(|p| (p.name.clone(), (p.ci95[1] - p.ci95[0]) / 2.0))
            .collect()
    }

    #[test]
    fn flying_the_top_pitch_proposal_shrinks_the_intervals_as_predicted() {
        let mut ratios = Vec::new();
        for seed in 0..8u64 {
            // Six sinusoid files at 1 to 15 rad/s (Table 3's but 20); the plan proposes a
            // seventh.
            let mut first = pitch_files_truth();
            first.sines = vec![
                (1.0, 0.2),
                (2.0, 0.2),
                (3.0, 0.3),
                (5.0, 0.3),
                (10.0, 0.3),
                (15.0, 0.3),
            ];
            first.seed = 4000 + seed;
            let first_logs = logs(&first, "");
            let model = fit(&first_logs);
            let opts = PitchPlanOptions::default();
            let p = plan_pitch(&model, &opts).expect("plans");
            for w in p.experiments.windows(2) {
                assert!(w[0].shrink <= w[1].shrink);
            }
            for e in &p.experiments {
                // Below Nyquist (dt = 0.03 s: 105 rad/s), the reference inside the limit.
                assert!(e.frequencies[0] < 0.8 * std::f64::consts::PI / 0.03);
                assert!(e.amplitudes[0] <= opts.max_angle_rad + 1e-9, "{e:?}");
                assert!(
                    e.shrink < 1.0,
                    "another test always adds information: {e:?}"
                );
            }
            let top = &p.experiments[0];
            let mut next = first.clone();
            next.sines = vec![(top.frequencies[0], top.amplitudes[0])];
            next.seed = 5000 + seed;
            let mut all = first_logs.clone();
            all.extend(logs(&next, "next_"));
            let flown = fit(&all);
            let before = half_widths(&model);
            let after = half_widths(&flown);
            let mut line = format!(
                "seed {seed}: top {:.3} rad/s at {:.3} rad:",
                top.frequencies[0], top.amplitudes[0]
            );
            for ((name, present), (_, actual)) in before.iter().zip(&after) {
                let [lo, hi] = top.predicted_ci95[name];
                let predicted = (hi - lo) / 2.0;
                line.push_str(&format!(
                    " {name} ±{present:.4} -> predicted ±{predicted:.4}, flown ±{actual:.4};"
                ));
                ratios.push(actual / predicted);
            }
            eprintln!("{line}");
        }
        ratios.sort_by(f64::total_cmp);
        let median = ratios[ratios.len() / 2];
        eprintln!("flown/predicted half-widths: median {median:.3}, {ratios:?}");
        // As for height: the flown half-widths at most 1.2 times the predicted in the median
        // over every parameter of eight pairs (0.93 while this was built; from four files the
        // fit's noise scale rests on 3 degrees of freedom and the median was 1.30, README).
        assert!(median <= 1.2, "flown/predicted half-widths {ratios:?}");
        assert!(median >= 0.6, "the plan is far too pessimistic: {ratios:?}");
    }
}
