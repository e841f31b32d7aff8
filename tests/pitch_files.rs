//! Pitch sinusoid tests recorded as the lab records them, one file per frequency (20 s each,
//! 30 ms sampling, 5 mrad noise, the report's model behind a 0.1 s delay), held to the
//! simulator's ground truth; and frequency tables as analysers export them.
//!
//! Tolerances. At 5 mrad over the ~560 samples left once settled, a point's ratio is known to
//! σ·√(2/N)/A_ref ≈ 0.3 mrad/A_ref, about 0.3 % of the 1 rad/s point's ratio and 0.65 % of the
//! 20 rad/s one's. Through the fit that puts k, ωn and ζ at ±0.3–0.45 % (their 95 % intervals)
//! and the delay at ±0.5 ms: they are held to 1 % and 5 ms (over ten seeds the largest errors
//! were 0.62 %, 0.40 %, 0.29 % and 0.41 ms). The zero a is the least determined parameter: its
//! own 95 % interval is ±1.3 % at this noise (a time-domain fit of every sample does little
//! better), and over ten seeds its error passed 1 % three times, reaching 1.65 %. So at 5 mrad
//! it is held to 2 % and to its own interval, and at 2 mrad (the noise of data/), where the
//! data allow it, to 1 % with the others. Noise-free, what is left is rounding and the residual
//! transient (the model comes back to 0.01 %), so those tests hold 0.1 %.

use quadid::identify::{self, FrequencyTable, PitchFit, PitchSineOptions, PitchTableOptions};
use quadid::log::FlightLog;
use quadid::model::pitch::PitchModel;
use quadid::synth::{pitch_files_truth, pitch_sine_files, PitchFilesTruth};

fn logs(truth: &PitchFilesTruth) -> Vec<FlightLog> {
    pitch_sine_files(truth)
        .into_iter()
        .map(|(name, table)| {
            FlightLog::from_csv(&name, table.to_csv().as_bytes(), "t").expect("valid CSV")
        })
        .collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// The largest relative error of k, a, ωn, ζ, and the delay error (s).
fn errors(fit: &PitchFit, truth: &PitchModel) -> (f64, f64) {
    let worst = [
        rel(fit.k, truth.k),
        rel(fit.a, truth.a),
        rel(fit.wn, truth.wn),
        rel(fit.zeta, truth.zeta),
    ]
    .into_iter()
    .fold(0.0, f64::max);
    (worst, (fit.delay_s - truth.delay).abs())
}

fn fit(logs: &[FlightLog]) -> PitchFit {
    identify::fit_pitch_sine(logs, &PitchSineOptions::default()).expect("fits")
}

fn check(fit: &PitchFit, truth: &PitchModel, tol: f64, tol_a: f64, what: &str) {
    for (name, got, want, tol) in [
        ("k", fit.k, truth.k, tol),
        ("a", fit.a, truth.a, tol_a),
        ("wn", fit.wn, truth.wn, tol),
        ("zeta", fit.zeta, truth.zeta, tol),
    ] {
        assert!(rel(got, want) < tol, "{what}: {name} {got} vs {want}");
    }
    assert!(
        (fit.delay_s - truth.delay).abs() < 0.005,
        "{what}: delay {}",
        fit.delay_s
    );
}

#[test]
fn seven_files_of_twenty_seconds_give_the_model_over_several_seeds() {
    for seed in 1..=3 {
        let truth = PitchFilesTruth {
            seed,
            ..pitch_files_truth()
        };
        let f = fit(&logs(&truth));
        assert_eq!(f.points.len(), 7, "seed {seed}: skipped {:?}", f.skipped);
        assert!(f.skipped.is_empty());
        let (worst, d) = errors(&f, &truth.model);
        eprintln!(
            "seed {seed}: worst {:.3} %, delay {:.2} ms",
            100.0 * worst,
            1e3 * d
        );
        check(&f, &truth.model, 0.01, 0.02, &format!("seed {seed}"));
        let a = f.params.iter().find(|p| p.name == "a").expect("a");
        assert!(
            a.ci95[0] <= truth.model.a && truth.model.a <= a.ci95[1],
            "{a:?}"
        );
        // The 1 rad/s file (3.2 periods) gives its point, read after the loop's own settling
        // time: the delay and 5 time constants of 1/(ζωn) = 0.60 s, about 3.1 s.
        let r = &f.readings[0];
        assert!((r.w - 1.0).abs() < 1e-3 && r.periods > 2.0, "{r:?}");
        assert!((r.settle_s - 3.11).abs() < 0.1, "{r:?}");
        assert!(f
            .settle
            .as_deref()
            .is_some_and(|s| s.contains("slowest pole")));
        assert!(f.response.starts_with("exact discrete-time"));
    }
}

#[test]
fn at_two_mrad_every_parameter_is_within_one_percent() {
    for seed in 1..=2 {
        let truth = PitchFilesTruth {
            seed,
            noise_std_rad: 0.002,
            ..pitch_files_truth()
        };
        check(
            &fit(&logs(&truth)),
            &truth.model,
            0.01,
            0.01,
            &format!("seed {seed}"),
        );
    }
}

#[test]
fn files_that_start_mid_sinusoid_with_the_loop_unsettled_fit_as_well() {
    // The sinusoid had run 0.75 s from rest when each file starts: neither the reference nor
    // the loop is at rest at t = 0.
    for seed in 1..=2 {
        let truth = PitchFilesTruth {
            seed,
            lead_s: 0.75,
            ..pitch_files_truth()
        };
        let f = fit(&logs(&truth));
        assert_eq!(f.points.len(), 7, "{:?}", f.skipped);
        check(
            &f,
            &truth.model,
            0.01,
            0.02,
            &format!("seed {seed}, mid-sinusoid"),
        );
    }
}

#[test]
fn three_periods_at_one_rad_s_give_a_point() {
    let truth = PitchFilesTruth {
        duration_s: 3.0 * std::f64::consts::TAU,
        sines: vec![(1.0, 0.2), (3.0, 0.3), (10.0, 0.5), (20.0, 0.5)],
        ..pitch_files_truth()
    };
    let f = fit(&logs(&truth));
    assert_eq!(f.points.len(), 4, "{:?}", f.skipped);
    assert!((f.readings[0].w - 1.0).abs() < 1e-3 && f.readings[0].periods > 2.0);
}

/// A 2 s file at 1 rad/s (a third of a period) and a file whose reference is a step.
fn bad_logs() -> Vec<FlightLog> {
    let short = PitchFilesTruth {
        duration_s: 2.0,
        sines: vec![(1.0, 0.2)],
        ..pitch_files_truth()
    };
    let (_, table) = pitch_sine_files(&short).remove(0);
    let short = FlightLog::from_csv("short.csv", table.to_csv().as_bytes(), "t").expect("valid");
    let t: Vec<f64> = (0..400).map(|k| k as f64 * 0.03).collect();
    let step: Vec<f64> = t.iter().map(|&t| if t > 2.0 { 0.2 } else { 0.0 }).collect();
    let cols = vec![
        ("theta_ref".to_string(), step.clone()),
        ("theta".to_string(), step),
    ];
    let step = FlightLog::new("step.csv", t, cols).expect("valid");
    vec![short, step]
}

#[test]
fn a_file_too_short_or_without_a_sinusoid_is_skipped_with_its_reason() {
    let mut all = logs(&pitch_files_truth());
    all.extend(bad_logs());
    let f = fit(&all);
    assert_eq!(f.points.len(), 7);
    let files: Vec<&str> = f.skipped.iter().map(|s| s.file.as_str()).collect();
    assert_eq!(files, ["short.csv", "step.csv"], "{:?}", f.skipped);
    assert!(
        f.skipped
            .iter()
            .all(|s| s.reason.contains("not a sinusoid")),
        "{:?}",
        f.skipped
    );
    check(&f, &pitch_files_truth().model, 0.01, 0.02, "with bad files");
}

#[test]
fn fewer_usable_points_than_parameters_is_a_clear_error() {
    // Two good files (4 residuals) for 5 parameters, and two that give nothing.
    let truth = PitchFilesTruth {
        sines: vec![(2.0, 0.2), (5.0, 0.5)],
        ..pitch_files_truth()
    };
    let mut some = logs(&truth);
    some.extend(bad_logs());
    let e = identify::fit_pitch_sine(&some, &PitchSineOptions::default()).expect_err("too few");
    let msg = e.to_string();
    assert_eq!(e.code(), "no_experiment");
    assert!(
        msg.contains("2 usable sinusoid point(s)") && msg.contains("at least 3"),
        "{msg}"
    );
    assert!(
        msg.contains("short.csv segment 1") && msg.contains("step.csv"),
        "{msg}"
    );
}

#[test]
fn analyser_tables_in_decibels_degrees_and_hertz_give_the_same_fit() {
    let g = PitchModel {
        delay: 0.1,
        ..PitchModel::REPORT
    };
    let tf = g.transfer_function().expect("valid");
    let (mut amps, mut db_deg, mut hz) = (
        String::from("w,ref_amp,meas_amp,phase\n"),
        String::from("w,magnitude_db,phase_deg\n"),
        String::from("f_hz,magnitude_db,phase_deg\n"),
    );
    let ws = [1.0, 2.0, 3.0, 5.0, 10.0, 15.0, 20.0];
    let phases = quadid::model::tf::unwrap(
        &ws.iter()
            .map(|&w| tf.eval(faer::c64::new(0.0, w)).arg())
            .collect::<Vec<_>>(),
    );
    for (&w, ph) in ws.iter().zip(phases) {
        let h = tf.eval(faer::c64::new(0.0, w)).norm();
        let (db, deg) = (20.0 * h.log10(), ph.to_degrees());
        amps.push_str(&format!("{w},0.5,{},{ph}\n", 0.5 * h));
        db_deg.push_str(&format!("{w},{db},{deg}\n"));
        hz.push_str(&format!("{},{db},{deg}\n", w / std::f64::consts::TAU));
    }
    let opts = PitchTableOptions::default();
    let fits: Vec<PitchFit> = [("amps.csv", &amps), ("db.csv", &db_deg), ("hz.csv", &hz)]
        .iter()
        .map(|(n, csv)| {
            let t = FrequencyTable::from_csv(n, csv.as_bytes()).expect("valid");
            identify::fit_pitch_table(&t, &opts).expect("fits")
        })
        .collect();
    for f in &fits {
        check(f, &g, 1e-4, 1e-4, "exact table");
        for (x, y) in [
            (f.k, fits[0].k),
            (f.a, fits[0].a),
            (f.wn, fits[0].wn),
            (f.zeta, fits[0].zeta),
        ] {
            assert!(rel(x, y) < 1e-6, "{x} vs {y}");
        }
    }
}

#[test]
fn bad_analyser_tables_are_located_by_row_and_column() {
    for (csv, row, col) in [
        (
            "f_hz,magnitude_db\n0.2,-6\n0.3,x\n0.5,-3\n",
            3,
            "magnitude_db",
        ),
        ("f_hz,magnitude_db\n0.2,-6\n-0.3,-4\n0.5,-3\n", 3, "f_hz"),
        (
            "w,magnitude_db,phase_deg\n1,-6,-30\n2,-4,inf\n3,-3,-90\n",
            3,
            "phase_deg",
        ),
        ("w,f_hz,magnitude_db\n1,0.2,-6\n", 1, "w, f_hz"),
        (
            "w,ref_amp,meas_amp,magnitude_db\n1,1,1,0\n",
            1,
            "magnitude_db",
        ),
        ("f_hz,phase_deg\n1,-6\n", 1, "magnitude_db"),
    ] {
        let e = FrequencyTable::from_csv("a.csv", csv.as_bytes()).expect_err("bad");
        let msg = e.to_string();
        assert!(
            msg.contains("a.csv") && msg.contains(&format!("row {row}")) && msg.contains(col),
            "{msg}"
        );
    }
}

#[test]
fn the_exact_discrete_time_fit_leaves_no_aliasing_bias() {
    let truth = PitchFilesTruth {
        noise_std_rad: 0.0,
        ..pitch_files_truth()
    };
    let f = fit(&logs(&truth));
    check(&f, &truth.model, 1e-3, 1e-3, "noise-free");
    let g = truth.model.transfer_function().expect("valid");
    let held = quadid::identify::sine::HeldResponse::new(&g, truth.dt);
    let last = f.points.last().expect("points");
    assert!((last.w - 20.0).abs() < 1e-6);
    // The noise-free 20 rad/s point is the held input's discrete-time response to < 0.1 %
    // (rounding to the CSV's 6 decimals and the residual transient are all that is left) ...
    let h = held.eval(last.w).norm();
    assert!(rel(last.magnitude, h) < 1e-3, "{} vs {h}", last.magnitude);
    // ... while G(jω) with the hold's sinc correction is off by the folded harmonics (1.0 %
    // here; how much depends on the loop's response at 2π/dt ± ω and the phase they fold
    // back with).
    let half = 0.5 * last.w * truth.dt;
    let sinc = truth.model.magnitude(last.w) * half.sin() / half;
    assert!(
        rel(last.magnitude, sinc) > 0.005,
        "{} vs {sinc}",
        last.magnitude
    );
}

#[test]
fn the_command_line_fits_one_file_per_frequency_and_names_what_it_skipped() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut paths = Vec::new();
    let short = PitchFilesTruth {
        duration_s: 2.0,
        sines: vec![(1.0, 0.2)],
        ..pitch_files_truth()
    };
    let short = pitch_sine_files(&short)
        .into_iter()
        .map(|(_, t)| ("short.csv".to_string(), t));
    for (name, table) in pitch_sine_files(&pitch_files_truth())
        .into_iter()
        .chain(short)
    {
        let path = dir.path().join(&name);
        std::fs::write(&path, table.to_csv()).expect("write");
        paths.push(path.display().to_string());
    }
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_quadid"))
        .args(["fit", "pitch-sine", "--json"])
        .args(&paths)
        .output()
        .expect("binary runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["points"].as_array().map(Vec::len), Some(7));
    assert_eq!(v["readings"].as_array().map(Vec::len), Some(7));
    assert_eq!(v["skipped"][0]["file"], "short.csv");
    assert!(v["settle"]
        .as_str()
        .is_some_and(|s| s.contains("slowest pole")));
    let truth = pitch_files_truth().model;
    assert!(
        rel(v["k"].as_f64().expect("k"), truth.k) < 0.01,
        "{}",
        v["k"]
    );
}

#[test]
fn a_table_of_sampled_points_is_fitted_against_the_held_response_when_it_says_so() {
    // The noise-free files' points, exported as a table and read back: with `sampled` they give
    // the model back; taken as G(jω) they carry the held reference's bias.
    let truth = PitchFilesTruth {
        noise_std_rad: 0.0,
        ..pitch_files_truth()
    };
    let f = fit(&logs(&truth));
    let mut csv = String::from("w,ref_amp,meas_amp,phase\n");
    for p in &f.points {
        let phase = p.phase.expect("phase");
        csv.push_str(&format!("{},1,{},{phase}\n", p.w, p.magnitude));
    }
    let table = FrequencyTable::from_csv("sampled.csv", csv.as_bytes()).expect("valid");
    let sampled = PitchTableOptions {
        sample_time: Some(truth.dt),
        sampled: true,
        ..Default::default()
    };
    let exact = identify::fit_pitch_table(&table, &sampled).expect("fits");
    check(&exact, &truth.model, 1e-3, 1e-3, "sampled table");
    let continuous = identify::fit_pitch_table(&table, &Default::default()).expect("fits");
    let (worst, _) = errors(&continuous, &truth.model);
    assert!(worst > 2e-3, "G(jω) on sampled points: {worst}");
    let no_dt = PitchTableOptions {
        sampled: true,
        ..Default::default()
    };
    let e = identify::fit_pitch_table(&table, &no_dt).expect_err("needs sample_time");
    assert_eq!(e.code(), "invalid_option");
}
