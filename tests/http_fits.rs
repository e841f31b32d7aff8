//! Every fit route on synthetic data with a known answer: the stored model recovers it.
#![cfg(feature = "server")]

mod common;

use common::{error_of, height_log_csv, spawn_app, spawn_in, TestApp};
use quadid::model::pitch::PitchModel;
use quadid::simulate::{forced_response, time_grid};
use serde_json::{json, Value};

/// A CSV of `t`, `theta_ref` and `theta`, the report's pitch model driven by `theta_ref`,
/// plus a little sensor noise (which also keeps the resting rows from being all zero, the
/// pattern of rows before the first packet that the log reader drops).
fn pitch_log_csv(t: &[f64], theta_ref: &[f64]) -> String {
    let g = PitchModel::REPORT.transfer_function().expect("valid");
    let theta = forced_response(&g, t, theta_ref, None)
        .expect("simulate")
        .output;
    let mut csv = String::from("t,theta_ref,theta\n");
    for k in 0..t.len() {
        let noise = 1e-4 * (7.3 * k as f64).sin();
        csv.push_str(&format!("{},{},{}\n", t[k], theta_ref[k], theta[k] + noise));
    }
    csv
}

/// Sinusoid segments at 1, 2, 4 and 8 rad/s, 25 s each, 2 s of rest between them.
fn sine_sweep_csv() -> String {
    let t = time_grid(110.0, 0.02);
    let r = t
        .iter()
        .map(|&x| {
            let (seg, local) = ((x / 27.0).floor(), x % 27.0);
            let w = [1.0, 2.0, 4.0, 8.0]
                .get(seg as usize)
                .copied()
                .unwrap_or(0.0);
            if local < 25.0 && w > 0.0 {
                0.1 * (w * local).sin()
            } else {
                0.0
            }
        })
        .collect::<Vec<f64>>();
    pitch_log_csv(&t, &r)
}

async fn fit(app: &TestApp, route: &str, body: Value) -> Value {
    let r = app.post_json(route, &body).await;
    let status = r.status();
    let body: Value = r.json().await.expect("json");
    assert_eq!(status, 201, "{route}: {body}");
    body["models"][0].clone()
}

fn assert_report_pitch(model: &Value, tol: f64) {
    let r = &model["result"];
    let p = PitchModel::REPORT;
    for (name, want) in [("k", p.k), ("a", p.a), ("wn", p.wn), ("zeta", p.zeta)] {
        let got = r[name].as_f64().unwrap_or(f64::NAN);
        assert!(
            (got - want).abs() <= tol * want.abs(),
            "{name}: {got} vs {want}"
        );
    }
}

#[tokio::test]
async fn a_tf_fit_recovers_the_height_loop() {
    let app = spawn_app().await;
    let id = app.upload_ok("h.csv", &height_log_csv(3), &[]).await;
    let body = json!({"log_id": id, "input": "h_ref", "output": "h", "poles": 2, "zeros": 0});
    let model = fit(&app, "/api/fits/tf", body).await;
    assert_eq!(model["kind"], "tf");
    assert!(model["fit_percent"].as_f64().expect("fit") > 95.0);
    let den = model["tf"]["den"].as_array().expect("den");
    assert!(
        (den[1].as_f64().expect("a1") - 1.692).abs() < 0.05,
        "{den:?}"
    );
    assert!(
        (den[2].as_f64().expect("a0") - 5.757).abs() < 0.1,
        "{den:?}"
    );
    assert_eq!(model["settings"]["poles"], 2);
}

/// The server keeps the logs it parsed (by their bytes, name and time column): a fit on the
/// log as kept gives the model a fit on it parsed afresh from its stored bytes gives, after a
/// restart with nothing kept. The same bytes uploaded again under another name are the log
/// stored first (one row per content), and a fit on it still names that log's name, not the
/// name the new upload was parsed under.
#[tokio::test]
async fn a_fit_on_a_log_as_kept_is_the_fit_on_its_bytes_parsed_again() {
    let app = spawn_app().await;
    let csv = height_log_csv(5);
    let id = app.upload_ok("kept.csv", &csv, &[]).await;
    let body = json!({"log_id": id, "input": "h_ref", "output": "h", "poles": 2, "zeros": 0});
    let kept = fit(&app, "/api/fits/tf", body.clone()).await;
    let again = fit(&app, "/api/fits/tf", body.clone()).await;
    let app = spawn_in(app.stop().await, Default::default()).await;
    let r = app.upload("other.csv", &csv, &[]).await;
    assert_eq!(r.status(), 200);
    let log: Value = r.json().await.expect("json");
    assert_eq!((&log["id"], &log["name"]), (&json!(id), &json!("kept.csv")));
    let parsed = fit(&app, "/api/fits/tf", body).await;
    assert_eq!(parsed["result"]["data"][0]["name"], "kept.csv");
    for model in [&again, &parsed] {
        assert_eq!(model["tf"], kept["tf"]);
        assert_eq!(model["result"], kept["result"]);
        assert_eq!(model["sources"], kept["sources"]);
    }
}

#[tokio::test]
async fn a_pitch_table_fit_takes_inline_points_csv_or_a_stored_table() {
    let app = spawn_app().await;
    let g = PitchModel::REPORT.transfer_function().expect("valid");
    let w = [0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0];
    let fr = g.frequency_response(&w);
    let points: Vec<Value> = (0..w.len())
        .map(|k| json!({"w": w[k], "ref_amp": 1.0, "meas_amp": fr.magnitude[k], "phase": fr.phase[k]}))
        .collect();
    let inline = fit(
        &app,
        "/api/fits/pitch-table",
        json!({"table": {"points": points}}),
    )
    .await;
    assert_eq!(inline["kind"], "pitch-table");
    assert_report_pitch(&inline, 1e-3);
    assert_eq!(inline["sources"], json!([]));

    let mut csv = String::from("w,ref_amp,meas_amp,phase\n");
    for ((w, m), p) in w.iter().zip(&fr.magnitude).zip(&fr.phase) {
        csv.push_str(&format!("{w},1,{m},{p}\n"));
    }
    let from_csv = fit(
        &app,
        "/api/fits/pitch-table",
        json!({"table_csv": csv, "fit": "magnitude"}),
    )
    .await;
    assert_report_pitch(&from_csv, 1e-2);

    let log = app.upload_ok("table3.csv", &csv, &[("time", "w")]).await;
    let stored = fit(&app, "/api/fits/pitch-table", json!({"log_id": log})).await;
    assert_report_pitch(&stored, 1e-3);
    assert_eq!(stored["sources"][0]["log_id"], log);

    let both = json!({"log_id": log, "table_csv": csv});
    let (status, code, _) = error_of(app.post_json("/api/fits/pitch-table", &both).await).await;
    assert_eq!((status, code.as_str()), (400, "invalid_table"));
}

#[tokio::test]
async fn a_pitch_time_fit_recovers_the_report_model_from_a_step() {
    let app = spawn_app().await;
    let t = time_grid(10.0, 0.02);
    let r: Vec<f64> = t
        .iter()
        .map(|&x| if x >= 1.0 { 0.1 } else { 0.0 })
        .collect();
    let id = app.upload_ok("step.csv", &pitch_log_csv(&t, &r), &[]).await;
    let model = fit(
        &app,
        "/api/fits/pitch-time",
        json!({"log_id": id, "delay": "none"}),
    )
    .await;
    assert_eq!(model["kind"], "pitch-time");
    assert!(
        model["fit_percent"].as_f64().expect("fit") > 99.0,
        "{}",
        model["result"]
    );
    let poles: Value = app
        .get_json(&format!("/api/models/{}/poles", model["id"]))
        .await;
    for p in poles["poles"].as_array().expect("poles") {
        assert!((p[0].as_f64().expect("re") + 1.66).abs() < 0.02, "{p}");
    }
}

#[tokio::test]
async fn a_pitch_sine_fit_reads_the_frequency_response_off_sinusoid_segments() {
    let app = spawn_app().await;
    let id = app.upload_ok("sweep.csv", &sine_sweep_csv(), &[]).await;
    let model = fit(
        &app,
        "/api/fits/pitch-sine",
        json!({"log_ids": [id], "delay": "none"}),
    )
    .await;
    assert_eq!(model["kind"], "pitch-sine");
    assert_eq!(
        model["result"]["points"].as_array().expect("points").len(),
        4
    );
    assert_report_pitch(&model, 0.05);
}

/// A model fitted on a log uploaded without a column mapping is simulated and compared on that
/// log with the columns, reference and window its own fit used, and gives the fit's own fit %.
#[tokio::test]
async fn a_model_is_simulated_and_compared_on_its_own_log_with_its_own_settings() {
    let app = spawn_app().await;
    let csv = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/height_kp1.0.csv"
    ))
    .expect("sample data");
    // Columns named only in the fit request, not at upload: the log has no mapping.
    let renamed = csv.replacen("t,h_ref,h,", "t,target,alt,", 1);
    let log_id = app.upload_ok("plain.csv", &renamed, &[]).await;
    let model = fit(
        &app,
        "/api/fits/height",
        json!({"log_id": log_id, "kp": 1.0, "input": "target", "output": "alt", "structure": "free"}),
    )
    .await;
    let id = model["id"].as_i64().expect("id");
    let own = model["fit_percent"].as_f64().expect("fit %");
    let sim = app
        .post_json(
            &format!("/api/models/{id}/simulate"),
            &json!({"input": {"type": "log", "log_id": log_id}}),
        )
        .await;
    assert_eq!(sim.status(), 200);
    let sim: Value = sim.json().await.expect("json");
    assert_eq!(sim["log"]["input"], "target");
    assert_eq!(sim["log"]["output"], "alt");
    let window = model["result"]["data"][0]["window"].clone();
    let got = sim["log"]["fit_percent"].as_f64().expect("fit %");
    // The same model on the same samples from the same rest: the fit's own figure (to rounding
    // of the stored coefficients).
    assert!((got - own).abs() < 0.05, "simulated {got} vs fitted {own}");
    let t0 = sim["time"][0].as_f64().expect("t0");
    assert!(
        (t0 - window[0].as_f64().expect("w0")).abs() < 1e-9,
        "{t0} vs {window}"
    );
    let cmp = app
        .post_json(
            "/api/compare",
            &json!({"log_id": log_id, "model_ids": [id]}),
        )
        .await;
    assert_eq!(cmp.status(), 200);
    let cmp: Value = cmp.json().await.expect("json");
    let got = cmp["models"][0]["fit_percent"].as_f64().expect("fit %");
    assert!((got - own).abs() < 0.05, "compared {got} vs fitted {own}");
}

/// A model's representation is its parameters and figures; the result's long arrays (the
/// simulated output, how each sine point was read) come when `?include=` asks for them.
#[tokio::test]
async fn a_models_long_arrays_come_only_when_asked_for() {
    let app = spawn_app().await;
    let csv = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/height_kp1.0.csv"
    ))
    .expect("sample data");
    let log_id = app.upload_ok("h.csv", &csv, &[]).await;
    let model = fit(
        &app,
        "/api/fits/height",
        json!({"log_id": log_id, "kp": 1.0, "structure": "free"}),
    )
    .await;
    let id = model["id"].as_i64().expect("id");
    for shown in [
        model.clone(),
        app.get_json(&format!("/api/models/{id}")).await,
        app.get_json("/api/models").await["models"][0].clone(),
    ] {
        assert!(shown["result"].get("simulation").is_none(), "{shown}");
        assert_eq!(shown["omitted"], json!(["simulation"]));
        assert!(shown["result"]["params"].is_array());
    }
    let full = app
        .get_json(&format!("/api/models/{id}?include=simulation"))
        .await;
    assert!(full.get("omitted").is_none(), "{full}");
    let sim = full["result"]["simulation"][0]
        .as_array()
        .expect("simulation");
    // One simulated value per sample of the fitted window.
    let window = full["result"]["data"][0]["window"].clone();
    let inside = app
        .get_json(&format!(
            "/api/logs/{log_id}/data?columns=h&window={},{}",
            window[0], window[1]
        ))
        .await["time"]
        .as_array()
        .expect("time")
        .len();
    assert_eq!(sim.len(), inside);
    let listed = app.get_json("/api/models?include=simulation").await;
    assert!(listed["models"][0]["result"]["simulation"].is_array());
    for bad in [
        "bogus",
        "simulation,",
        " simulation",
        "simulation,,readings",
    ] {
        let (status, code, _) = error_of(
            app.get(&format!(
                "/api/models/{id}?include={}",
                bad.replace(' ', "%20")
            ))
            .await,
        )
        .await;
        assert_eq!((status, code.as_str()), (400, "invalid_include"), "{bad:?}");
    }
    let sine = app.upload_ok("sweep.csv", &sine_sweep_csv(), &[]).await;
    let pitch = fit(
        &app,
        "/api/fits/pitch-sine",
        json!({"log_ids": [sine], "delay": "none"}),
    )
    .await;
    assert_eq!(pitch["omitted"], json!(["readings"]));
    let pid = pitch["id"].as_i64().expect("id");
    let both = app
        .get_json(&format!("/api/models/{pid}?include=readings,simulation"))
        .await;
    assert_eq!(both["result"]["readings"].as_array().map(Vec::len), Some(4));
}

/// `bootstrap` in a height fit's body widens the loop's intervals, and is bounded.
#[tokio::test]
async fn a_height_fit_takes_a_bootstrap_and_bounds_it() {
    let app = spawn_app().await;
    let csv = quadid::synth::flight_log(&quadid::synth::FlightTruth::lab(1.0, 0.5, 5)).to_csv();
    let log_id = app.upload_ok("flight.csv", &csv, &[]).await;
    let model = fit(
        &app,
        "/api/fits/height",
        json!({"log_id": log_id, "kp": 1.0, "structure": "loop", "bootstrap": 12}),
    )
    .await;
    let method = model["method"].as_str().expect("method");
    assert!(method.contains("parametric bootstrap"), "{method}");
    assert_eq!(model["settings"]["bootstrap"], 12);
    let r = app
        .post_json(
            "/api/fits/height",
            &json!({"log_id": log_id, "kp": 1.0, "bootstrap": 1001}),
        )
        .await;
    let (status, code, message) = error_of(r).await;
    assert_eq!(
        (status, code.as_str()),
        (400, "invalid_option"),
        "{message}"
    );
    assert!(message.contains("bootstrap"), "{message}");
}
