//! `quadid validate` (a fit's own `--json` output judged on other logs) and the consistency of a
//! joint height fit with a reference per file, through the binary.

use std::process::Command;

fn quadid(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadid"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_fits_json_output_is_validated_on_other_logs_at_their_kp() {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = dir.path().join("kp1.json");
    let (code, out, err) = quadid(&[
        "fit",
        "height",
        "data/height_kp1.0.csv",
        "--kp",
        "1",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    std::fs::write(&model, &out).expect("write");
    let m = model.to_str().expect("utf-8 path");
    let (code, out, err) = quadid(&[
        "validate",
        m,
        "data/height_kp2.4.csv",
        "data/height_kp1.0.csv",
        "--kp",
        "2.4,1",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per log"))
        .collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["log"], "height_kp2.4.csv");
    assert_eq!(lines[0]["kp"], 2.4);
    // data/ is simulated with the same drone at both gains (m 0.42 kg, kd 1.3, T 0.1 s): the
    // loop fitted at kp 1 predicts kp 2.4.
    assert_eq!(
        lines[0]["cross_correlation"]["pass"], true,
        "{}",
        lines[0]["verdict"]
    );
    assert!(lines[0]["fit_percent"].as_f64().expect("fit") > 85.0);
    assert!(lines[0]["notes"][0]
        .as_str()
        .expect("note")
        .contains("kp = 2.4"));
    assert_eq!(lines[1]["kp"], 1.0);

    // The table names each test and its verdict.
    let (code, out, _) = quadid(&["validate", m, "data/height_kp2.4.csv", "--kp", "2.4"]);
    assert_eq!(code, 0);
    for row in [
        "fit %",
        "whiteness",
        "Ljung-Box",
        "cross-correlation",
        "Haugh",
        "verdict",
    ] {
        assert!(out.contains(row), "{row}: {out}");
    }

    // Mistakes are named: a gain per log, a model file that is not one fit, a missing column.
    let (code, _, err) = quadid(&[
        "validate",
        m,
        "data/height_kp2.4.csv",
        "data/height_kp1.0.csv",
        "--kp",
        "1,2,3",
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("3 values of --kp for 2 logs"), "{err}");
    let (code, _, err) = quadid(&["validate", "data/height_kp1.0.csv", "data/height_kp1.0.csv"]);
    assert_eq!(code, 1);
    assert!(err.contains("one fit's --json output"), "{err}");
    let (code, _, err) = quadid(&["validate", m, "data/pitch_sines.csv"]);
    assert_eq!(code, 1);
    assert!(err.contains("h_ref"), "{err}");
    let (code, _, err) = quadid(&["validate", m, "data/height_kp2.4.csv", "--window", "5"]);
    assert_eq!(code, 1);
    assert!(err.contains("START,END"), "{err}");
}

#[test]
fn a_reference_per_file_and_the_consistency_of_a_joint_fit() {
    // data/'s two kp logs carry their reference as a column; given a schedule per file
    // instead (read from those columns' own steps), the fit is the same.
    let (code, out, err) = quadid(&[
        "fit",
        "height",
        "data/height_kp1.0.csv",
        "data/height_kp2.4.csv",
        "--kp",
        "1,2.4",
        "--joint",
        "--structure",
        "loop",
        "--share",
        "m,kd,delay",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let logged: serde_json::Value = serde_json::from_str(out.trim()).expect("json");
    let c = &logged["consistency"];
    assert_eq!(c["per_flight"].as_array().expect("flights").len(), 2);
    assert_eq!(c["tests"].as_array().expect("tests").len(), 3);
    // data/ is one drone (0.42 kg, kd 1.3, 0.1 s) at both gains: sharing all three, all three
    // are tested and agree.
    assert_eq!(c["consistent"], true, "{}", c["summary"]);
    let (code, _, err) = quadid(&[
        "fit",
        "height",
        "data/height_kp1.0.csv",
        "data/height_kp2.4.csv",
        "--kp",
        "1,2.4",
        "--reference",
        "1@0,1.5@5",
        "--reference",
        "1@0,1.25@5",
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("already has a column \"h_ref\""), "{err}");
    let (code, out, err) = quadid(&[
        "fit",
        "height",
        "data/height_kp1.0.csv",
        "data/height_kp2.4.csv",
        "--kp",
        "1,2.4",
        "--input",
        "schedule",
        "--reference",
        "1@0,1.5@5",
        "--reference",
        "1@0,1.25@5",
        "--joint",
        "--structure",
        "loop",
        "--share",
        "m,kd,delay",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let scheduled: serde_json::Value = serde_json::from_str(out.trim()).expect("json");
    let m = |v: &serde_json::Value| v["mass_kg"].as_f64().expect("mass");
    assert!(
        (m(&scheduled) - m(&logged)).abs() < 1e-9,
        "{} vs {}",
        m(&scheduled),
        m(&logged)
    );
    let (code, _, err) = quadid(&[
        "fit",
        "height",
        "data/height_kp1.0.csv",
        "data/height_kp2.4.csv",
        "--kp",
        "1,2.4",
        "--input",
        "schedule",
        "--reference",
        "1@0,1.5@5",
        "--reference",
        "1@0,1.25@5",
        "--reference",
        "1@0",
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("3 values of --reference for 2 files"), "{err}");
}

#[test]
fn plan_proposes_flights_within_the_limits() {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = dir.path().join("kp1.json");
    let (code, out, err) = quadid(&[
        "fit",
        "height",
        "data/height_kp1.0.csv",
        "--kp",
        "1",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    std::fs::write(&model, &out).expect("write");
    let m = model.to_str().expect("utf-8 path");
    let (code, out, err) = quadid(&["plan", m, "--kps", "1,2,4", "--max-step", "0.5", "--json"]);
    assert_eq!(code, 0, "{err}");
    let p: serde_json::Value = serde_json::from_str(out.trim()).expect("json");
    let e = p["experiments"].as_array().expect("experiments");
    assert_eq!(e.len(), 3);
    for x in e {
        let (kp, step) = (
            x["kp"].as_f64().expect("kp"),
            x["step_m"].as_f64().expect("step"),
        );
        assert!(step <= 0.5 + 1e-12 && kp * step <= 0.95 + 1e-9, "{x}");
    }
    let (code, out, _) = quadid(&["plan", m]);
    assert_eq!(code, 0);
    assert!(
        out.contains("schedule") && out.contains("0@0,1@2,"),
        "{out}"
    );
    let (code, _, err) = quadid(&["plan", m, "--kps", "0"]);
    assert_eq!(code, 1);
    assert!(err.contains("kps"), "{err}");
}

#[test]
fn a_window_per_file_for_a_joint_fit() {
    let files = ["data/height_kp1.0.csv", "data/height_kp2.4.csv"];
    let (code, out, err) = quadid(&[
        "fit",
        "height",
        files[0],
        files[1],
        "--kp",
        "1,2.4",
        "--joint",
        "--structure",
        "loop",
        "--window",
        "4,25",
        "--window",
        "4.5,20",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let fit: serde_json::Value = serde_json::from_str(out.trim()).expect("json");
    let w = fit["window"].as_array().expect("windows");
    // Each file's own window (to the samples inside it, 65 ms apart).
    assert!(
        (w[0][0].as_f64().expect("t") - 4.0).abs() < 0.07
            && (w[0][1].as_f64().expect("t") - 25.0).abs() < 0.07,
        "{w:?}"
    );
    assert!(
        (w[1][0].as_f64().expect("t") - 4.5).abs() < 0.07
            && (w[1][1].as_f64().expect("t") - 20.0).abs() < 0.07,
        "{w:?}"
    );
    assert_eq!(fit["settings"]["windows"].as_array().map(Vec::len), Some(2));
    let (code, _, err) = quadid(&[
        "fit", "height", files[0], files[1], "--kp", "1,2.4", "--window", "4,25", "--window",
        "4,20", "--window", "4,10",
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("3 values of --window for 2 files"), "{err}");
}
