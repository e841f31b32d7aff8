//! `quadid fit ...` as a lab script runs it: JSON keys, one object per fit, and clear errors.

use serde_json::Value;
use std::process::Command;

fn quadid(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadid"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn lines(out: &str) -> Vec<Value> {
    out.lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect()
}

#[test]
fn height_fit_prints_one_object_per_file_with_the_documented_keys() {
    let (code, out, err) = quadid(&[
        "fit",
        "height",
        "data/height_kp1.0.csv",
        "data/height_kp2.4.csv",
        "--kp",
        "1.0,2.4",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let fits = lines(&out);
    assert_eq!(fits.len(), 2);
    for f in &fits {
        for key in [
            "num",
            "den",
            "kp_over_m",
            "kd_over_m",
            "mass_kg",
            "kd",
            "delay_s",
            "fit_percent",
            "ci95",
            "window",
            "saturated",
            "status",
        ] {
            assert!(f.get(key).is_some(), "missing {key}");
        }
        assert!(f["ci95"]["mass_kg"].as_array().expect("interval").len() == 2);
    }
}

#[test]
fn joint_height_fit_prints_one_object() {
    let (code, out, err) = quadid(&[
        "fit",
        "height",
        "data/height_kp1.0.csv",
        "data/height_kp2.4.csv",
        "--kp",
        "1.0,2.4",
        "--joint",
        "--structure",
        "loop",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let fits = lines(&out);
    assert_eq!(fits.len(), 1);
    assert_eq!(fits[0]["window"].as_array().expect("windows").len(), 2);
    let m = fits[0]["mass_kg"].as_f64().expect("mass");
    assert!((m - 0.42).abs() < 0.42 * 0.04, "{m}");
}

#[test]
fn pitch_fits_print_their_keys() {
    for args in [
        vec!["fit", "pitch-sine", "data/pitch_sines.csv", "--json"],
        vec!["fit", "pitch-time", "data/pitch_pulse.csv", "--json"],
    ] {
        let (code, out, err) = quadid(&args);
        assert_eq!(code, 0, "{err}");
        let f = &lines(&out)[0];
        for key in ["num", "den", "delay_s"] {
            assert!(f.get(key).is_some(), "{args:?}: missing {key}");
        }
    }
    let (_, out, _) = quadid(&["fit", "pitch-sine", "data/pitch_sines.csv", "--json"]);
    let f = &lines(&out)[0];
    for key in ["k", "a", "wn", "zeta", "sse", "points"] {
        assert!(f.get(key).is_some(), "missing {key}");
    }
}

#[test]
fn tf_fit_of_a_log_recovers_a_second_order_model() {
    let dir = tempfile::tempdir().expect("tempdir");
    let g = quadid::model::TransferFunction::new(vec![4.0], vec![1.0, 1.6, 4.0]).expect("valid");
    let t = quadid::simulate::time_grid(10.0, 0.02);
    let u: Vec<f64> = t.iter().map(|&t| if t > 1.0 { 1.0 } else { 0.0 }).collect();
    let y = quadid::simulate::forced_response(&g, &t, &u, None)
        .expect("sim")
        .output;
    let csv: String = std::iter::once("t,u,y\n".to_string())
        .chain((0..t.len()).map(|k| format!("{},{},{}\n", t[k], u[k], y[k])))
        .collect();
    let path = dir.path().join("step.csv");
    std::fs::write(&path, csv).expect("write");
    let (code, out, err) = quadid(&[
        "fit",
        "tf",
        path.to_str().expect("utf8"),
        "--input",
        "u",
        "--output",
        "y",
        "--poles",
        "2",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let f = &lines(&out)[0];
    let den: Vec<f64> = serde_json::from_value(f["den"].clone()).expect("den");
    // Noise-free data of the model's own structure: the optimum is exact to the LM tolerance.
    assert!(
        (den[1] - 1.6).abs() < 1e-4 && (den[2] - 4.0).abs() < 1e-4,
        "{den:?}"
    );
    assert!(f["fit_percent"].as_f64().expect("fit") > 99.9);
}

#[test]
fn bad_logs_get_an_error_naming_file_row_and_column() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cases = [
        ("ragged.csv", "t,h_ref,h\n0,1,1\n0.1,1\n", "line 3"),
        ("text.csv", "t,h_ref,h\n0,1,1\n0.1,1,abc\n", "abc"),
        ("nan.csv", "t,h_ref,h\n0,1,1\n0.1,1,NaN\n", "h"),
        ("time.csv", "t,h_ref,h\n0,1,1\n0.2,1,1\n0.1,1,1\n", "row 4"),
        ("empty.csv", "", "empty.csv"),
    ];
    for (name, body, needle) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, body).expect("write");
        let (code, _, err) = quadid(&["fit", "height", path.to_str().expect("utf8"), "--kp", "1"]);
        assert_ne!(code, 0, "{name} accepted");
        assert!(err.contains(name) && err.contains(needle), "{name}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let (code, _, err) = quadid(&[
        "fit",
        "height",
        "data/height_kp1.0.csv",
        "--kp",
        "1",
        "--output",
        "altitude",
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains("altitude") && err.contains("h_ref"),
        "names the column and what exists: {err}"
    );
    let (code, _, err) = quadid(&["fit", "height", "no/such/file.csv", "--kp", "1"]);
    assert_ne!(code, 0);
    assert!(err.contains("no/such/file.csv"), "{err}");
}

#[test]
fn the_real_mat_logs_fit_from_the_command_line() {
    let dir =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/ardrone-ist2018");
    if !dir.is_dir() {
        eprintln!("skipped: {} does not exist", dir.display());
        return;
    }
    let file = dir.join("height_step_2_4_0_25.mat");
    let (code, out, err) = quadid(&[
        "fit",
        "height",
        file.to_str().expect("utf8"),
        "--kp",
        "2.4",
        "--output",
        "states:9",
        "--reference",
        "0@0,1@5,1.25@15",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let f = &lines(&out)[0];
    assert_eq!(f["status"], "converged");
    // The command line gives what the library gives for the same options.
    let log = quadid::log::FlightLog::from_path(&file, "t").expect("reads");
    let opts = quadid::identify::HeightOptions {
        kp: vec![2.4],
        output: "states:9".into(),
        reference: Some("0@0,1@5,1.25@15".parse().expect("a schedule")),
        ..Default::default()
    };
    let lib = quadid::identify::fit_height(&[log], &opts)
        .expect("fits")
        .remove(0);
    assert_eq!(f["fit_percent"].as_f64().expect("fit"), lib.fit_percent);
    assert_eq!(f["mass_kg"].as_f64().expect("mass"), lib.mass_kg);
}

#[test]
fn a_height_fit_takes_its_start_as_asked_and_refuses_zero_with_the_reason() {
    let loop_fit = |initial: &str| {
        quadid(&[
            "fit",
            "height",
            "data/height_kp1.0.csv",
            "--kp",
            "1",
            "--structure",
            "loop",
            "--initial",
            initial,
            "--json",
        ])
    };
    let (code, _, err) = loop_fit("zero");
    assert_ne!(code, 0);
    assert!(
        err.contains("initial") && err.contains("not zero"),
        "the error names the option and the value: {err}"
    );
    let (code, out, err) = loop_fit("estimate");
    assert_eq!(code, 0, "{err}");
    let fit = &lines(&out)[0];
    assert_eq!(fit["initial"], "estimate");
    assert!(fit["initial_choice"]
        .as_str()
        .is_some_and(|c| c.starts_with("estimate, as asked")));
    let names: Vec<&str> = fit["params"]
        .as_array()
        .expect("params")
        .iter()
        .filter_map(|p| p["name"].as_str())
        .collect();
    assert!(
        names.contains(&"x0[0][0]") && names.contains(&"x0[0][1]"),
        "{names:?}"
    );
    // The sample log starts in the rest before its step (its simulator flies it from rest
    // with the noise outside the loop), so the start fitted there is rest within its
    // intervals, and the mass is the truth's 0.42 kg within its own.
    for p in fit["params"].as_array().expect("params") {
        let name = p["name"].as_str().unwrap_or_default();
        let interval = |i: usize| p["ci95"][i].as_f64().expect("a bound");
        let (lo, hi) = (interval(0), interval(1));
        if name.starts_with("x0[") {
            assert!(lo <= 0.0 && 0.0 <= hi, "{name}: {lo} .. {hi}");
        }
        if name == "mass_kg" {
            assert!(lo <= 0.42 && 0.42 <= hi, "mass {lo} .. {hi}");
        }
    }
    // Asked for rest, the result leaves `initial` out, as results written before it did.
    let (code, out, err) = loop_fit("rest");
    assert_eq!(code, 0, "{err}");
    let fit = &lines(&out)[0];
    assert!(fit.get("initial").is_none());
    assert!(fit["initial_choice"]
        .as_str()
        .is_some_and(|c| c.starts_with("rest, as asked")));
}
