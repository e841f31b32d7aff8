//! The physics subcommands of the `quadid` binary, run as a lab script would run them.

use serde_json::Value;
use std::process::Command;

fn quadid(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadid"))
        .args(args)
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn json(args: &[&str]) -> Value {
    let (code, out, err) = quadid(args);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&out).expect("one JSON object")
}

#[test]
fn linearize_prints_the_report_a_and_b() {
    let v = json(&["linearize", "--mass", "0.5", "--jyy", "0.004", "--json"]);
    assert_eq!(v["state"].as_array().expect("names").len(), 12);
    assert_eq!(v["input"], serde_json::json!(["T", "nx", "ny", "nz"]));
    let a = v["A"].as_array().expect("A");
    assert_eq!(a.len(), 12);
    // u̇ = −g θ and v̇ = g φ (eq 29); ẇ = −T/m (eq 34); q̇ = n_y/J_yy.
    assert_eq!(a[3][7], -9.81);
    assert_eq!(a[4][6], 9.81);
    let b = v["B"].as_array().expect("B");
    assert_eq!(b[5][0], -2.0);
    assert_eq!(b[10][2], 250.0);
}

#[test]
fn height_loop_prints_equation_41_and_its_poles() {
    let v = json(&[
        "height-loop",
        "--mass",
        "0.4",
        "--kp",
        "1.6",
        "--kd",
        "0.8",
        "--json",
    ]);
    assert_eq!(v["num"], serde_json::json!([4.0]));
    assert_eq!(v["den"], serde_json::json!([1.0, 2.0, 4.0]));
    assert!((v["wn"].as_f64().expect("wn") - 2.0).abs() < 1e-12);
    assert!((v["zeta"].as_f64().expect("zeta") - 0.5).abs() < 1e-12);
    let poles = v["poles"].as_array().expect("poles");
    assert_eq!(poles.len(), 2);
    assert!((poles[0][0].as_f64().expect("re") + 1.0).abs() < 1e-12);
    assert!(v["zeros"].as_array().expect("zeros").is_empty());
}

#[test]
fn pd_scheme_has_the_zero_of_equation_42() {
    let v = json(&[
        "height-loop",
        "--mass",
        "0.4",
        "--kp",
        "1.6",
        "--kd",
        "0.8",
        "--scheme",
        "pd",
        "--json",
    ]);
    assert_eq!(v["num"], serde_json::json!([2.0, 4.0]));
    assert!((v["zeros"][0][0].as_f64().expect("zero") + 2.0).abs() < 1e-12);
}

#[test]
fn plan_height_step_divides_the_speed_limit_by_kp() {
    let v = json(&["plan-height-step", "--kp", "2.0", "--json"]);
    assert_eq!(v["max_step_m"], 0.5);
    let v = json(&[
        "plan-height-step",
        "--kp",
        "0.5",
        "--vz-max",
        "0.8",
        "--json",
    ]);
    assert!((v["max_step_m"].as_f64().expect("step") - 1.6).abs() < 1e-15);
}

#[test]
fn hover_trim_is_the_weight() {
    let v = json(&["trim", "--mass", "0.42", "--json"]);
    assert!((v["thrust"].as_f64().expect("T") - 0.42 * 9.81).abs() < 1e-12);
    assert_eq!(v["roll"], 0.0);
    assert_eq!(v["pitch"], 0.0);
}

#[test]
fn trim_for_a_forward_acceleration_pitches_nose_down() {
    // NED: accelerating north needs a negative pitch (eq 17: tan θ = ẍ/(z̈ − g) at ψ = 0).
    let v = json(&["trim", "--mass", "0.42", "--ax", "1.0", "--json"]);
    let pitch = v["pitch"].as_f64().expect("pitch");
    assert!((pitch - (1.0_f64 / -9.81).atan()).abs() < 1e-12);
}

#[test]
fn bad_arguments_get_a_message_and_a_non_zero_exit() {
    for args in [
        vec!["trim", "--mass", "-1"],
        vec!["height-loop", "--mass", "abc", "--kp", "1", "--kd", "1"],
        vec!["height-loop", "--mass", "0.4", "--kp", "0", "--kd", "1"],
        vec!["plan-height-step", "--kp", "-2"],
        vec!["trim", "--mass", "0.42", "--az", "10"],
        vec!["linearize", "--jxx", "NaN"],
    ] {
        let (code, out, err) = quadid(&args);
        assert_ne!(code, 0, "{args:?} succeeded: {out}");
        assert!(
            !err.is_empty() && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn root_locus_prints_one_locus_per_kd_meeting_at_minus_kd_over_2m() {
    let (code, out, err) = quadid(&[
        "root-locus",
        "--mass",
        "0.42",
        "--kd",
        "0.42,0.84,1.47",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let loci: Vec<Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON"))
        .collect();
    assert_eq!(loci.len(), 3);
    for (l, kd_over_m) in loci.iter().zip([1.0, 2.0, 3.5]) {
        let s = l["breakaway"][0]["s"].as_f64().expect("breakaway");
        // The report's figure 3: the branches meet at −kd/(2m).
        assert!((s + kd_over_m / 2.0).abs() < 1e-9, "{s}");
        assert_eq!(l["branches"].as_array().expect("branches").len(), 2);
        assert_eq!(l["gains"].as_array().expect("gains").len(), 101);
    }
}
