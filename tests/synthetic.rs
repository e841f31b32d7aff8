//! Fits of quadid's own synthetic logs (data/) held to their ground truth.
//!
//! Tolerances: the height logs carry 5 mm altimeter noise and 15 % held samples over ~300 used
//! samples of a 0.5 m (or 0.25 m) step; the loop fit's 95 % intervals on the mass are ±3 %, so
//! the mass is held to 4 % and to its own interval, kd to 4 %, the delay to 10 ms (the sample
//! time is 65 ms). The pitch sinusoids carry 2 mrad noise over 7 frequencies; the frequency fit
//! is held to 2 % on k, a, ωn, ζ and 5 ms on the delay.

use quadid::identify::{
    self, height::HeightStructure, DelayOption, FitStatus, FrequencyTable, HeightOptions,
};
use quadid::log::FlightLog;
use serde_json::Value;

fn sample(name: &str) -> (FlightLog, Value) {
    let (_, csv, truth) = quadid::synth::sample_data()
        .into_iter()
        .find(|(n, _, _)| n == name)
        .expect("sample exists");
    (
        FlightLog::from_csv(name, csv.as_bytes(), "t").expect("valid CSV"),
        serde_json::from_str(&truth).expect("JSON"),
    )
}

/// The log with only its reference and height, as a log without speed columns would be.
fn heights_only(log: &FlightLog) -> FlightLog {
    keep("bare.csv", log, &["h_ref", "h"])
}

/// The log, named `name`, with only the columns named.
fn keep(name: &str, log: &FlightLog, columns: &[&str]) -> FlightLog {
    let cols = columns
        .iter()
        .map(|c| (c.to_string(), log.column(c).expect("column").to_vec()))
        .collect();
    FlightLog::new(name, log.time().to_vec(), cols).expect("valid")
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn committed_sample_data_is_what_make_data_writes() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
    for (name, csv, truth) in quadid::synth::sample_data() {
        let path = dir.join(&name);
        assert_eq!(
            std::fs::read_to_string(&path).expect("committed"),
            csv,
            "{name}: run `quadid make-data`"
        );
        assert_eq!(
            std::fs::read_to_string(path.with_extension("truth.json")).expect("committed"),
            truth
        );
    }
}

#[test]
fn loop_height_fit_recovers_mass_kd_and_delay_of_the_synthetic_flights() {
    for name in ["height_kp1.0.csv", "height_kp2.4.csv"] {
        let (log, truth) = sample(name);
        let kp = truth["kp"].as_f64().expect("kp");
        let opts = HeightOptions {
            kp: vec![kp],
            structure: HeightStructure::Loop,
            ..Default::default()
        };
        let fit = identify::fit_height(&[log], &opts).expect("fits").remove(0);
        let (m, kd, t) = (
            truth["mass_kg"].as_f64().expect("m"),
            truth["kd"].as_f64().expect("kd"),
            truth["delay_s"].as_f64().expect("T"),
        );
        assert_eq!(fit.status, FitStatus::Converged);
        assert!(rel(fit.mass_kg, m) < 0.04, "{name}: mass {}", fit.mass_kg);
        let [lo, hi] = fit.ci95["mass_kg"];
        assert!(lo <= m && m <= hi, "{name}: {m} outside [{lo}, {hi}]");
        assert!(rel(fit.kd, kd) < 0.04, "{name}: kd {}", fit.kd);
        assert!(
            (fit.delay_s - t).abs() < 0.01,
            "{name}: delay {}",
            fit.delay_s
        );
        assert!(!fit.saturated);
        assert!(
            fit.data[0].held_samples > 0,
            "held samples are weighted out"
        );
    }
}

#[test]
fn a_two_pole_model_with_an_output_dead_time_puts_the_mass_low_and_the_loop_does_not() {
    let (log, truth) = sample("height_kp1.0.csv");
    let m = truth["mass_kg"].as_f64().expect("m");
    let fit = |structure| {
        let opts = HeightOptions {
            kp: vec![1.0],
            structure,
            ..Default::default()
        };
        identify::fit_height(&[log.clone()], &opts)
            .expect("fits")
            .remove(0)
    };
    let (free, looped) = (fit(HeightStructure::Free), fit(HeightStructure::Loop));
    // The free model imitates the in-loop delay with its poles: its fit is as good, its mass is
    // far too low (13 % at least), while the loop's is within 4 %.
    assert!((free.fit_percent - looped.fit_percent).abs() < 1.0);
    assert!(free.mass_kg < 0.87 * m, "free mass {}", free.mass_kg);
    assert!(rel(looped.mass_kg, m) < 0.04);
}

#[test]
fn the_default_structure_is_chosen_by_the_data_and_names_the_alternatives() {
    let (log, _) = sample("height_kp2.4.csv");
    let fit = identify::fit_height(
        &[log],
        &HeightOptions {
            kp: vec![2.4],
            ..Default::default()
        },
    )
    .expect("fits")
    .remove(0);
    assert_eq!(fit.alternatives.len(), 3);
    let best = fit
        .alternatives
        .iter()
        .map(|a| a.aic)
        .fold(f64::INFINITY, f64::min);
    // The chosen one is within 2 AIC units of the best, and no more physical structure is.
    assert!(fit.aic <= best + 2.0);
    if fit.structure != HeightStructure::Loop {
        let looped = fit
            .alternatives
            .iter()
            .find(|a| a.structure == HeightStructure::Loop)
            .expect("tried");
        assert!(looped.aic > best + 2.0);
    }
    assert!(
        fit.window[0][0] > 4.7 && fit.window[0][0] < 4.9,
        "window {:?}",
        fit.window
    );
}

#[test]
fn a_saturating_step_is_flagged_with_its_interval() {
    let (log, truth) = sample("height_kp2.0_saturating.csv");
    assert_eq!(truth["saturates"], true);
    let opts = HeightOptions {
        kp: vec![2.0],
        structure: HeightStructure::Loop,
        ..Default::default()
    };
    let fit = identify::fit_height(&[log.clone()], &opts)
        .expect("fits")
        .remove(0);
    assert!(fit.saturated);
    // The log has the speed reference the drone was sent: it is what gets checked, and it sits
    // at the limit (clamped) from the step on.
    let s = &fit.saturation[0];
    assert_eq!(s.source, "logged vz_ref");
    assert!(s.peak_speed_reference_m_s >= 1.0 - 1e-9 && !s.intervals.is_empty());
    assert!(
        s.intervals[0][0] >= 5.0 - 1e-9 && s.intervals[0][0] < 5.2,
        "{:?}",
        s.intervals
    );
    // Without that column, kp·(h_ref − h) tells the same story and peaks at kp·Δh = 2 m/s.
    let bare = heights_only(&log);
    let fit = identify::fit_height(&[bare], &opts)
        .expect("fits")
        .remove(0);
    let s = &fit.saturation[0];
    assert!(fit.saturated && s.source == "kp*(h_ref - h)");
    assert!(
        (s.peak_speed_reference_m_s - 2.0).abs() < 0.05,
        "{}",
        s.peak_speed_reference_m_s
    );
}

#[test]
fn a_fixed_or_absent_delay_is_respected() {
    let (log, _) = sample("height_kp1.0.csv");
    for (delay, expect) in [(DelayOption::None, 0.0), (DelayOption::Fixed(0.1), 0.1)] {
        for structure in [
            HeightStructure::Free,
            HeightStructure::Theory,
            HeightStructure::Loop,
        ] {
            let opts = HeightOptions {
                kp: vec![1.0],
                structure,
                delay,
                ..Default::default()
            };
            let fit = identify::fit_height(&[log.clone()], &opts)
                .expect("fits")
                .remove(0);
            assert_eq!(fit.delay_s, expect, "{structure:?}");
            assert!(!fit.ci95.contains_key("delay_s"));
        }
    }
}

#[test]
fn pitch_sine_fit_recovers_the_ground_truth_model() {
    let (log, truth) = sample("pitch_sines.csv");
    let fit = identify::fit_pitch_sine(&[log], &Default::default()).expect("fits");
    let t = &truth["model"];
    for (name, v) in [
        ("k", fit.k),
        ("a", fit.a),
        ("wn", fit.wn),
        ("zeta", fit.zeta),
    ] {
        assert!(
            rel(v, t[name].as_f64().expect("truth")) < 0.02,
            "{name}: {v}"
        );
    }
    assert!(
        (fit.delay_s - t["delay"].as_f64().expect("T")).abs() < 0.005,
        "delay {}",
        fit.delay_s
    );
    assert_eq!(fit.points.len(), 7);
    assert_eq!(fit.zero_sign, "fitted from the phase");
    // Every frequency, 20 rad/s included, is measured within 1 % of what the same sampled
    // test gives without noise (2 mrad noise over hundreds of samples moves an amplitude by
    // well under 1 %). Against |G(jω)| itself the sampled test is biased by aliasing of the
    // held reference's harmonics (about 3 % at 20 rad/s with dt = 0.03 s), a property of the
    // experiment, not of the sine fit.
    let clean = quadid::synth::PitchTruth {
        noise_std_rad: 0.0,
        ..quadid::synth::report_pitch_truth()
    };
    let csv = quadid::synth::pitch_sine_log(&clean).to_csv();
    let clean_log = FlightLog::from_csv("clean.csv", csv.as_bytes(), "t").expect("valid");
    let reference = identify::fit_pitch_sine(&[clean_log], &Default::default()).expect("fits");
    for (p, q) in fit.points.iter().zip(&reference.points) {
        assert!(
            rel(p.magnitude, q.magnitude) < 0.01,
            "w {}: {} vs {}",
            p.w,
            p.magnitude,
            q.magnitude
        );
        assert!((p.phase.expect("phase") - q.phase.expect("phase")).abs() < 0.01);
    }
}

#[test]
fn magnitude_fit_of_table_3_is_at_least_as_good_as_the_report() {
    let csv = "w,ref_amp,meas_amp\n1,0.2,0.101\n2,0.2,0.131\n3,0.3,0.225\n5,0.5,0.255\n10,0.5,0.118\n15,0.5,0.055\n20,0.5,0.028\n";
    let table = FrequencyTable::from_csv("table3.csv", csv.as_bytes()).expect("valid");
    let fit = identify::fit_pitch_table(&table, &Default::default()).expect("fits");
    let report = quadid::model::pitch::PitchModel::REPORT;
    let report_sse: f64 = table
        .points
        .iter()
        .map(|p| (report.magnitude(p.w) - p.meas_amp / p.ref_amp).powi(2))
        .sum();
    assert!(fit.sse <= report_sse, "{} > {report_sse}", fit.sse);
    assert!(fit.zero_sign.starts_with("ambiguous"));
    assert!(fit
        .params
        .iter()
        .all(|p| p.ci95[0] <= p.value && p.value <= p.ci95[1]));
}

#[test]
fn frequencies_above_nyquist_are_refused() {
    // Table 3 with a sample time of 0.03 s (Nyquist 104.7 rad/s) and one point at 120 rad/s.
    let csv =
        "w,ref_amp,meas_amp\n1,0.2,0.101\n2,0.2,0.131\n3,0.3,0.225\n5,0.5,0.255\n120,0.5,0.001\n";
    let table = FrequencyTable::from_csv("t.csv", csv.as_bytes()).expect("valid");
    let opts = quadid::identify::PitchTableOptions {
        sample_time: Some(0.03),
        ..Default::default()
    };
    let e = identify::fit_pitch_table(&table, &opts).expect_err("above Nyquist");
    assert_eq!(e.code(), "above_nyquist");
    assert!(e.to_string().contains("120"), "{e}");
    let fine = quadid::identify::PitchTableOptions {
        sample_time: Some(0.005),
        ..Default::default()
    };
    assert!(identify::fit_pitch_table(&table, &fine).is_ok());
}

#[test]
fn bad_tables_are_refused_with_row_and_column() {
    for (csv, row, col) in [
        ("w,ref_amp\n1,0.2\n", 1, "w, ref_amp, meas_amp"),
        (
            "w,ref_amp,meas_amp\n1,0.2,0.1\n2,x,0.1\n3,0.2,0.1\n",
            3,
            "ref_amp",
        ),
        (
            "w,ref_amp,meas_amp\n1,0.2,0.1\n2,0.2,-1\n3,0.2,0.1\n",
            3,
            "meas_amp",
        ),
        (
            "w,ref_amp,meas_amp\n1,0.2,0.1\n2,0.2,NaN\n3,0.2,0.1\n",
            3,
            "meas_amp",
        ),
    ] {
        let e = FrequencyTable::from_csv("t.csv", csv.as_bytes()).expect_err("bad");
        let msg = e.to_string();
        assert!(
            msg.contains(&format!("row {row}")) && msg.contains(col),
            "{msg}"
        );
    }
}

#[test]
fn pitch_time_fit_of_the_pulse_finds_the_delay_and_fits_well() {
    let (log, truth) = sample("pitch_pulse.csv");
    let fit = identify::fit_pitch_time(&[log.clone()], &Default::default()).expect("fits");
    assert!(fit.fit_percent > 90.0, "{}", fit.fit_percent);
    // The pulse of eq 50 (20 s to 23 s) is found: 2 s before it to 6 s after it.
    let w = fit.data[0].window;
    assert!(
        (w[0] - 18.0).abs() < 0.031 && (w[1] - 29.0).abs() < 0.031,
        "{w:?}"
    );
    // With the sinusoid log beside it: two experiments, one model, the same delay.
    let (sines, _) = sample("pitch_sines.csv");
    let both = identify::fit_pitch_time(&[sines, log], &Default::default()).expect("fits");
    assert_eq!(both.data.len(), 2);
    assert!((both.delay_s - truth["model"]["delay"].as_f64().expect("T")).abs() < 0.01);
    assert!((fit.delay_s - truth["model"]["delay"].as_f64().expect("T")).abs() < 0.01);
    let wn = fit.den[2].sqrt();
    assert!(rel(wn, 3.4057) < 0.05, "wn {wn}");
}

#[test]
fn bad_options_are_refused_with_their_name() {
    let (log, _) = sample("height_kp1.0.csv");
    let e =
        identify::fit_height(&[log.clone()], &HeightOptions::default()).expect_err("kp missing");
    assert_eq!(e.code(), "invalid_option");
    let e = identify::fit_height(
        &[log.clone()],
        &HeightOptions {
            kp: vec![1.0, 2.0],
            ..Default::default()
        },
    )
    .expect_err("2 gains, 1 log");
    assert!(e.to_string().contains("2 gains for 1 logs"));
    let e = identify::fit_height(
        &[log.clone()],
        &HeightOptions {
            kp: vec![1.0],
            output: "nope".into(),
            ..Default::default()
        },
    )
    .expect_err("column");
    assert!(e.to_string().contains("nope"), "{e}");
    let e = identify::fit_height(
        &[log],
        &HeightOptions {
            kp: vec![1.0],
            window: Some([9.0, 3.0]),
            ..Default::default()
        },
    )
    .expect_err("window");
    assert!(e.to_string().contains("window"));
}

#[test]
fn a_fit_stopped_by_its_iteration_limit_is_a_result_with_that_status() {
    let (log, _) = sample("height_kp1.0.csv");
    let opts = HeightOptions {
        kp: vec![1.0],
        structure: HeightStructure::Loop,
        max_iterations: 1,
        ..Default::default()
    };
    let fit = identify::fit_height(&[log], &opts)
        .expect("a result, not an error")
        .remove(0);
    assert_eq!(fit.status, FitStatus::IterationLimit);
    assert!(fit.mass_kg.is_finite() && fit.fit_percent.is_finite());
}

#[test]
fn a_measured_vertical_speed_is_fitted_beside_the_height_by_the_loop() {
    let (log, truth) = sample("height_kp1.0.csv");
    let m = truth["mass_kg"].as_f64().expect("m");
    let opts = HeightOptions {
        kp: vec![1.0],
        structure: HeightStructure::Loop,
        ..Default::default()
    };
    let with = identify::fit_height(&[log.clone()], &opts)
        .expect("fits")
        .remove(0);
    assert!(
        with.method.contains("measured vertical speed"),
        "{}",
        with.method
    );
    assert!(rel(with.mass_kg, m) < 0.03, "mass {}", with.mass_kg);
    // Without the column the loop fits the heights alone, and says nothing of a speed.
    let bare = heights_only(&log);
    let alone = identify::fit_height(&[bare], &opts)
        .expect("fits")
        .remove(0);
    assert!(!alone.method.contains("vertical speed"));
    assert!(rel(alone.mass_kg, m) < 0.04, "mass {}", alone.mass_kg);
    // The speed narrows the mass interval: it carries information about kd and m.
    let width = |f: &quadid::identify::HeightFit| f.ci95["mass_kg"][1] - f.ci95["mass_kg"][0];
    assert!(
        width(&with) < width(&alone),
        "{} vs {}",
        width(&with),
        width(&alone)
    );
}

/// The logs fitted each on its own, shared among threads, give the results one thread gives,
/// in log order (`fit_height` is `fit_height_on` one thread), and a log that cannot be
/// fitted is reported as one thread reports it.
#[test]
fn logs_fitted_in_parallel_give_what_one_thread_gives() {
    let names = [
        "height_kp1.0.csv",
        "height_kp2.4.csv",
        "height_kp2.0_saturating.csv",
    ];
    let (logs, kps): (Vec<FlightLog>, Vec<f64>) = names
        .iter()
        .map(|n| {
            let (log, truth) = sample(n);
            (log, truth["kp"].as_f64().expect("kp"))
        })
        .unzip();
    let opts = HeightOptions {
        kp: kps,
        ..Default::default()
    };
    // The second log without its height: the error one thread gives.
    let mut broken = logs.clone();
    broken[1] = keep("no_height.csv", &logs[1], &["h_ref"]);
    same_on_every_thread_count(&logs, &broken, |logs, threads| {
        identify::fit_height_on(logs, &opts, threads)
    });
}

/// `on(logs, threads)` on 2, 3 and 8 threads gives the results (as JSON) it gives on one, and
/// on `broken` the error it gives on one.
fn same_on_every_thread_count<T: serde::Serialize, E: std::fmt::Display>(
    logs: &[FlightLog],
    broken: &[FlightLog],
    on: impl Fn(&[FlightLog], usize) -> Result<Vec<T>, E>,
) {
    let json = |fits: Result<Vec<T>, E>| match fits {
        Ok(fits) => serde_json::to_value(&fits).expect("JSON"),
        Err(e) => panic!("{e}"),
    };
    let error = |fits: Result<Vec<T>, E>| match fits {
        Ok(_) => panic!("the broken logs fitted"),
        Err(e) => e.to_string(),
    };
    let one = json(on(logs, 1));
    assert_eq!(one.as_array().map(Vec::len), Some(logs.len()));
    let one_error = error(on(broken, 1));
    for threads in [2, 3, 8] {
        assert_eq!(json(on(logs, threads)), one, "{threads} threads");
        assert_eq!(error(on(broken, threads)), one_error, "{threads} threads");
    }
}

/// `fit tf` of logs each on its own, shared among threads: the results one thread gives, in
/// log order, and a log without the output is refused as one thread refuses it.
#[test]
fn tf_fits_in_parallel_give_what_one_thread_gives() {
    let logs: Vec<FlightLog> = ["height_kp1.0.csv", "height_kp2.4.csv", "pitch_pulse.csv"]
        .iter()
        .map(|n| sample(n).0)
        .collect();
    let pitch = &logs[2];
    let names = pitch.column_names();
    let (input, output) = (names[0].to_string(), names[1].to_string());
    // The same two column names in every log: the height logs' own under the pitch log's.
    let logs: Vec<FlightLog> = logs
        .iter()
        .take(2)
        .map(|l| {
            let cols = [(input.clone(), "h_ref"), (output.clone(), "h")]
                .into_iter()
                .map(|(to, from)| (to, l.column(from).expect("column").to_vec()))
                .collect();
            FlightLog::new(l.name(), l.time().to_vec(), cols).expect("valid")
        })
        .chain([pitch.clone()])
        .collect();
    let opts = identify::TfOptions {
        input: input.clone(),
        output: output.clone(),
        poles: 2,
        zeros: 1,
        ..Default::default()
    };
    let mut broken = logs.clone();
    broken[1] = keep("no_output.csv", &logs[1], &[&input]);
    same_on_every_thread_count(&logs, &broken, |logs, threads| {
        identify::fit_tf_on(logs, &opts, threads)
    });
}
