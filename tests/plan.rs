//! The next experiment, checked by flying it: a loop model of one simulated flight proposes
//! the flight that shrinks its mass interval most; the simulator flies that proposal and a
//! joint fit of both flights gives the interval the plan predicted.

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
}
