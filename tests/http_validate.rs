//! `POST /api/models/{id}/validate` on the real server: a loop model fitted on one whole
//! simulated flight judged on flights of the same drone at other gains (each log's kp from its
//! metadata) and on a heavier drone, against the truth the simulator knows.

mod common;

use common::{error_of, spawn_app};
use quadid::montecarlo::step_for;
use quadid::synth::{flight_log, FlightTruth};
use serde_json::{json, Value};

/// Fits the loop structure on a stored log; the new model's id.
async fn loop_model(app: &common::TestApp, log: i64) -> i64 {
    let r = app
        .post_json(
            "/api/fits/height",
            &json!({"log_id": log, "structure": "loop"}),
        )
        .await;
    assert_eq!(r.status(), 201);
    let fit: Value = r.json().await.expect("json");
    fit["models"][0]["id"].as_i64().expect("id")
}

fn flight_csv(kp: f64, mass: f64, seed: u64) -> String {
    let mut t = FlightTruth::lab(kp, step_for(kp), seed);
    t.mass_kg = mass;
    flight_log(&t).to_csv()
}

#[tokio::test]
async fn a_stored_model_is_validated_on_stored_logs_at_their_own_kp() {
    let app = spawn_app().await;
    let kp = |k: f64| k.to_string();
    let own = app
        .upload_ok("kp1.csv", &flight_csv(1.0, 0.42, 7), &[("kp", &kp(1.0))])
        .await;
    let same_drone = app
        .upload_ok("kp2.csv", &flight_csv(2.0, 0.42, 8), &[("kp", &kp(2.0))])
        .await;
    let heavier = app
        .upload_ok(
            "kp2_heavy.csv",
            &flight_csv(2.0, 0.55, 9),
            &[("kp", &kp(2.0))],
        )
        .await;
    let model = loop_model(&app, own).await;

    let path = format!("/api/models/{model}/validate");
    let r = app
        .post_json(&path, &json!({"log_ids": [same_drone, heavier]}))
        .await;
    assert_eq!(r.status(), 200);
    let report: Value = r.json().await.expect("json");
    assert_eq!(report["model_id"], model);
    let v = report["validations"].as_array().expect("list");
    assert_eq!(v.len(), 2);
    // Each log's kp came from its metadata.
    assert_eq!(v[0]["log_id"], same_drone);
    assert_eq!(v[0]["kp"], 2.0);
    assert_eq!(
        v[0]["whiteness"]["lags"].as_array().expect("lags").len(),
        25
    );
    assert_eq!(
        v[0]["cross_correlation"]["lags"]
            .as_array()
            .expect("lags")
            .len(),
        51
    );
    let bound = v[0]["whiteness"]["bound_99"].as_f64().expect("bound");
    let n = v[0]["whiteness"]["samples"].as_f64().expect("samples");
    // The band of a white sequence: 2.576/√N.
    assert!((bound - 2.575_829 / n.sqrt()).abs() < 1e-6);
    // The same drone at kp 2: the physics carries; a drone 31 % heavier does not (seeds fixed:
    // over 60 flights each, the library's tests see 0-3 % and 100 % failures).
    assert_eq!(
        v[0]["cross_correlation"]["pass"], true,
        "{}",
        v[0]["verdict"]
    );
    assert!(v[0]["fit_percent"].as_f64().expect("fit") > 85.0);
    assert_eq!(
        v[1]["cross_correlation"]["pass"], false,
        "{}",
        v[1]["verdict"]
    );
    assert_eq!(v[1]["pass"], false);
    assert_eq!(report["pass"], false);
    // The segment found as the fit finds it, from 1 s before the step.
    let segs = v[0]["segments"].as_array().expect("segments");
    assert_eq!(segs.len(), 3);
    assert_eq!(segs[1]["used"], true);

    // Bad requests name what is wrong and change nothing.
    let models_before = app.count("models").await;
    let (status, code, _) = error_of(app.post_json(&path, &json!({})).await).await;
    assert_eq!((status, code.as_str()), (400, "no_logs"));
    let (status, _, message) = error_of(
        app.post_json(&path, &json!({"log_id": own, "lags": 0}))
            .await,
    )
    .await;
    assert_eq!(status, 400);
    assert!(message.contains("lags"), "{message}");
    let (status, _, message) = error_of(
        app.post_json(&path, &json!({"log_id": own, "kp": -1}))
            .await,
    )
    .await;
    assert_eq!(status, 400);
    assert!(message.contains("kp"), "{message}");
    let r = app.post_json(&path, &json!({"log_id": 999_999})).await;
    assert_eq!(r.status(), 404);
    let r = app
        .post_json("/api/models/999999/validate", &json!({"log_id": own}))
        .await;
    assert_eq!(r.status(), 404);
    let (status, _, message) = error_of(
        app.post_json(&path, &json!({"log_id": own, "output": "nope"}))
            .await,
    )
    .await;
    assert_eq!(status, 400);
    assert!(message.contains("nope"), "{message}");
    assert_eq!(app.count("models").await, models_before);
}

#[tokio::test]
async fn a_drones_cross_validation_matrix_sets_every_model_against_every_log() {
    let app = spawn_app().await;
    let fields = |kp: &'static str| [("kp", kp), ("drone", "ar 2/β")];
    let a = app
        .upload_ok("kp1.csv", &flight_csv(1.0, 0.42, 7), &fields("1"))
        .await;
    let b = app
        .upload_ok("kp2.csv", &flight_csv(2.0, 0.42, 8), &fields("2"))
        .await;
    let c = app
        .upload_ok("kp2_heavy.csv", &flight_csv(2.0, 0.55, 9), &fields("2"))
        .await;
    // Another drone's log stays out of this drone's matrix.
    app.upload_ok(
        "other.csv",
        &flight_csv(1.0, 0.42, 10),
        &[("kp", "1"), ("drone", "other")],
    )
    .await;
    for log in [a, c] {
        loop_model(&app, log).await;
    }
    let m: Value = app.get_json("/api/drones/ar%202%2F%CE%B2/validation").await;
    assert_eq!(m["drone"], "ar 2/β");
    assert_eq!(m["limited"], false);
    let logs: Vec<i64> = m["logs"]
        .as_array()
        .expect("logs")
        .iter()
        .map(|l| l["id"].as_i64().expect("id"))
        .collect();
    assert_eq!(logs, vec![a, b, c]);
    assert_eq!(m["models"].as_array().expect("models").len(), 2);
    let cells = m["cells"].as_array().expect("rows");
    // The kp 1 model (0.42 kg): its own drone's flights pass the cross-correlation test, the
    // heavier one does not; the 0.55 kg model fails on the 0.42 kg flights.
    let cross = |r: usize, k: usize| cells[r][k]["cross_correlation"].clone();
    assert_eq!(cross(0, 0), true, "{}", cells[0][0]);
    assert_eq!(cross(0, 1), true, "{}", cells[0][1]);
    assert_eq!(cross(0, 2), false, "{}", cells[0][2]);
    assert_eq!(cross(1, 1), false, "{}", cells[1][1]);
    assert_eq!(cross(1, 2), true, "{}", cells[1][2]);
    assert_eq!(cells[0][1]["log_id"], b);

    // The page draws the same matrix, one coloured cell per model and log.
    let r = app.get("/drones/ar%202%2F%CE%B2/validation").await;
    assert_eq!(r.status(), 200);
    let html = r.text().await.expect("html");
    assert!(html.contains("id=\"validation-matrix\""));
    assert_eq!(html.matches("<td class=\"cell").count(), 6);
    assert!(html.contains(&format!("data-log=\"{c}\"")));
    assert!(html.contains("ar 2/β"));
    // An unknown drone has an empty matrix, not an error.
    let none: Value = app.get_json("/api/drones/nobody/validation").await;
    assert_eq!(none["models"], json!([]));
    assert_eq!(none["cells"], json!([]));
}

#[tokio::test]
async fn responses_come_with_their_uncertainty_bands_on_request() {
    let app = spawn_app().await;
    let log = app
        .upload_ok("kp1.csv", &flight_csv(1.0, 0.42, 7), &[("kp", "1")])
        .await;
    let id = loop_model(&app, log).await;
    let numbers = |v: &Value| -> Vec<f64> {
        v.as_array()
            .expect("array")
            .iter()
            .map(|x| x.as_f64().expect("number"))
            .collect()
    };

    let step: Value = app
        .get_json(&format!("/api/models/{id}/step?t_end=8&dt=0.02&ci=95"))
        .await;
    let (y, lo, hi) = (
        numbers(&step["output"]),
        numbers(&step["lower"]),
        numbers(&step["upper"]),
    );
    assert_eq!((lo.len(), hi.len()), (y.len(), y.len()));
    // The estimate is one of the band's models: its response lies inside, and the band has
    // width where the step moves (the delay and the rise).
    assert!(y
        .iter()
        .zip(lo.iter().zip(&hi))
        .all(|(y, (l, h))| l - 1e-9 <= *y && *y <= h + 1e-9));
    let widest = lo.iter().zip(&hi).map(|(l, h)| h - l).fold(0.0, f64::max);
    assert!(widest > 0.01 && widest < 0.5, "widest {widest}");
    assert_eq!(step["ci"]["level"], 95.0);
    // A 99 % band holds the 95 % one.
    let wide: Value = app
        .get_json(&format!("/api/models/{id}/step?t_end=8&dt=0.02&ci=99"))
        .await;
    let (lo99, hi99) = (numbers(&wide["lower"]), numbers(&wide["upper"]));
    assert!(lo99.iter().zip(&lo).all(|(a, b)| a <= &(b + 1e-12)));
    assert!(hi99.iter().zip(&hi).all(|(a, b)| a >= &(b - 1e-12)));
    // Without ci, no band.
    let plain: Value = app
        .get_json(&format!("/api/models/{id}/step?t_end=8&dt=0.02"))
        .await;
    assert!(plain.get("lower").is_none());

    let bode: Value = app
        .get_json(&format!("/api/models/{id}/bode?n=50&ci=95"))
        .await;
    let (m, ml, mu) = (
        numbers(&bode["magnitude"]),
        numbers(&bode["magnitude_lower"]),
        numbers(&bode["magnitude_upper"]),
    );
    assert!(m
        .iter()
        .zip(ml.iter().zip(&mu))
        .all(|(m, (l, u))| l - 1e-12 <= *m && *m <= u + 1e-12));
    let (p, pl, pu) = (
        numbers(&bode["phase"]),
        numbers(&bode["phase_lower"]),
        numbers(&bode["phase_upper"]),
    );
    assert!(p
        .iter()
        .zip(pl.iter().zip(&pu))
        .all(|(p, (l, u))| l - 1e-12 <= *p && *p <= u + 1e-12));

    let r = app
        .post_json(
            &format!("/api/models/{id}/simulate"),
            &json!({"input": {"type": "step", "amplitude": 0.5}, "t_end": 8, "dt": 0.02, "ci": 95}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let sim: Value = r.json().await.expect("json");
    // A 0.5 step's band is half the unit step's.
    let half = numbers(&sim["upper"]);
    assert!(half
        .iter()
        .zip(&hi)
        .all(|(a, b)| (a - 0.5 * b).abs() < 1e-9));

    // A level outside 50-99.9 %, and a model with no parameters to draw from, are 400s.
    let (status, code, _) = error_of(app.get(&format!("/api/models/{id}/step?ci=20")).await).await;
    assert_eq!((status, code.as_str()), (400, "invalid_ci"));
    let r = app
        .post_json(
            "/api/models/theory",
            &json!({"kind": "height", "mass": 0.42, "kp": 1.0, "kd": 1.3}),
        )
        .await;
    let theory: Value = r.json().await.expect("json");
    let tid = theory["id"].as_i64().expect("id");
    let (status, code, message) =
        error_of(app.get(&format!("/api/models/{tid}/step?ci=95")).await).await;
    assert_eq!((status, code.as_str()), (400, "no_band"), "{message}");
    let (status, _, message) = error_of(
        app.get(&format!("/api/models/{id}/step?t_end=50&dt=0.001&ci=95"))
            .await,
    )
    .await;
    assert_eq!(status, 400);
    assert!(message.contains("20000"), "{message}");
}

#[tokio::test]
async fn a_loop_model_proposes_its_next_flight() {
    let app = spawn_app().await;
    let log = app
        .upload_ok("kp1.csv", &flight_csv(1.0, 0.42, 7), &[("kp", "1")])
        .await;
    let id = loop_model(&app, log).await;
    let r = app
        .post_json(
            &format!("/api/models/{id}/plan"),
            &json!({"kps": [1, 2], "max_step_m": 0.4}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let p: Value = r.json().await.expect("json");
    let e = p["experiments"].as_array().expect("experiments");
    assert_eq!(e.len(), 2);
    // The room caps kp 1's step at 0.4 m; kp 2's speed limit at 0.475 m is above it too.
    assert!(e
        .iter()
        .all(|x| (x["step_m"].as_f64().expect("step") - 0.4).abs() < 1e-12));
    assert!(e[0]["mass_shrink"].as_f64() <= e[1]["mass_shrink"].as_f64());
    assert!(e[0]["schedule"]
        .as_str()
        .expect("schedule")
        .contains("1.4@20"));
    // A theory model has nothing to plan from; a bad limit is named.
    let r = app
        .post_json(
            "/api/models/theory",
            &json!({"kind": "height", "mass": 0.42, "kp": 1.0, "kd": 1.3}),
        )
        .await;
    let theory: Value = r.json().await.expect("json");
    let tid = theory["id"].as_i64().expect("id");
    let (status, _, message) = error_of(
        app.post_json(&format!("/api/models/{tid}/plan"), &json!({}))
            .await,
    )
    .await;
    assert_eq!(status, 400);
    assert!(message.contains("height loop"), "{message}");
    let (status, _, message) = error_of(
        app.post_json(&format!("/api/models/{id}/plan"), &json!({"vz_max": -1}))
            .await,
    )
    .await;
    assert_eq!(status, 400);
    assert!(message.contains("vz_max"), "{message}");
}

#[tokio::test]
async fn compare_sets_parameters_side_by_side_and_flags_intervals_apart() {
    let app = spawn_app().await;
    let light = app
        .upload_ok("light.csv", &flight_csv(1.0, 0.42, 7), &[("kp", "1")])
        .await;
    let heavy = app
        .upload_ok("heavy.csv", &flight_csv(1.0, 0.55, 8), &[("kp", "1")])
        .await;
    let mut ids = Vec::new();
    for log in [light, heavy] {
        ids.push(loop_model(&app, log).await);
    }
    let r = app
        .post_json("/api/compare", &json!({"log_id": light, "model_ids": ids}))
        .await;
    assert_eq!(r.status(), 200);
    let cmp: Value = r.json().await.expect("json");
    let rows = cmp["parameters"].as_array().expect("rows");
    let row = |name: &str| {
        rows.iter()
            .find(|r| r["name"] == name)
            .expect("row")
            .clone()
    };
    // 0.42 and 0.55 kg, each known to about 2 %: the intervals are far apart.
    let mass = row("mass_kg");
    assert_eq!(mass["changed"], true);
    assert_eq!(mass["disjoint"], json!([[ids[0], ids[1]]]));
    let v0 = mass["values"][0]["value"].as_f64().expect("value");
    let ci0 = &mass["values"][0]["ci95"];
    assert!(ci0[0].as_f64() < Some(v0) && Some(v0) < ci0[1].as_f64());
    // Rest levels are not compared.
    assert!(rows
        .iter()
        .all(|r| !r["name"].as_str().expect("name").starts_with("h0[")));
    // Step metrics, as the step route gives them (its grid is half as fine: 1 %).
    let m = cmp["step_metrics"].as_array().expect("metrics");
    assert_eq!(m.len(), 2);
    for (i, id) in ids.iter().enumerate() {
        let step: Value = app.get_json(&format!("/api/models/{id}/step")).await;
        for key in ["rise_time", "settling_time"] {
            let (a, b) = (
                m[i][key].as_f64().expect("here"),
                step["info"][key].as_f64().expect("there"),
            );
            assert!((a - b).abs() < 0.01 * b, "{key}: {a} vs {b}");
        }
    }

    // The page: every row, or only those that changed.
    let page = |q: String| {
        let app = &app;
        async move {
            app.get(&format!("/compare?{q}"))
                .await
                .text()
                .await
                .expect("html")
        }
    };
    let all = page(format!("log={light}&models={},{}", ids[0], ids[1])).await;
    assert!(all.contains("id=\"parameters\"") && all.contains("id=\"metrics\""));
    let changed = page(format!(
        "log={light}&models={},{}&changed=1",
        ids[0], ids[1]
    ))
    .await;
    let count = |html: &str, class: &str| html.matches(&format!("<tr class=\"{class}\">")).count();
    assert!(count(&all, "changed") >= 1);
    assert_eq!(count(&changed, "changed"), count(&all, "changed"));
    assert_eq!(count(&changed, "same"), 0);
    assert!(
        changed.contains(&format!("href=\"?log={light}&amp;models=")),
        "the link keeps the log"
    );
}

#[tokio::test]
async fn a_class_tags_its_reference_models_and_finds_them_again() {
    let app = spawn_app().await;
    let log = app
        .upload_ok("kp1.csv", &flight_csv(1.0, 0.42, 7), &[("kp", "1")])
        .await;
    let mut ids = Vec::new();
    for structure in ["loop", "free"] {
        let r = app
            .post_json(
                "/api/fits/height",
                &json!({"log_id": log, "structure": structure}),
            )
            .await;
        let fit: Value = r.json().await.expect("json");
        ids.push(fit["models"][0]["id"].as_i64().expect("id"));
    }
    let patch = |id: i64, body: Value| {
        let app = &app;
        async move {
            app.client
                .patch(app.url(&format!("/api/models/{id}")))
                .json(&body)
                .send()
                .await
                .expect("patch")
        }
    };
    let r = patch(
        ids[0],
        json!({"tags": [" reference ", "group 3", "reference"]}),
    )
    .await;
    assert_eq!(r.status(), 200);
    let m: Value = r.json().await.expect("json");
    // Trimmed, sorted, repeats dropped; the name is left as it was.
    assert_eq!(m["tags"], json!(["group 3", "reference"]));
    assert!(m["name"].as_str().expect("name").contains("height"));
    let listed: Value = app.get_json("/api/models?tag=reference").await;
    let found: Vec<i64> = listed["models"]
        .as_array()
        .expect("list")
        .iter()
        .map(|m| m["id"].as_i64().expect("id"))
        .collect();
    assert_eq!(found, vec![ids[0]]);
    let untagged: Value = app.get_json(&format!("/api/models/{}", ids[1])).await;
    assert_eq!(untagged["tags"], json!([]));
    // The dashboard: the tag links to the filtered index, which lists only that model.
    let page = app
        .get(&format!("/models/{}", ids[0]))
        .await
        .text()
        .await
        .expect("html");
    assert!(
        page.contains("href=\"/?tag=group%203\""),
        "the tag links to its filter"
    );
    let index = app.get("/?tag=reference").await.text().await.expect("html");
    assert!(index.contains(&format!("<tr data-model=\"{}\">", ids[0])));
    assert!(!index.contains(&format!("<tr data-model=\"{}\">", ids[1])));
    // A list replaces the tags; an empty one clears them; bad tags are refused and change nothing.
    let r = patch(ids[0], json!({"tags": ["reference"]})).await;
    let m: Value = r.json().await.expect("json");
    assert_eq!(m["tags"], json!(["reference"]));
    let (status, code, _) = error_of(patch(ids[0], json!({"tags": ["ok", "   "]})).await).await;
    assert_eq!((status, code.as_str()), (400, "invalid_tag"));
    let long = "x".repeat(41);
    let (status, _, message) = error_of(patch(ids[0], json!({"tags": [long]})).await).await;
    assert_eq!(status, 400);
    assert!(message.contains("40"), "{message}");
    let m: Value = app.get_json(&format!("/api/models/{}", ids[0])).await;
    assert_eq!(m["tags"], json!(["reference"]));
    let r = patch(ids[0], json!({"tags": []})).await;
    let m: Value = r.json().await.expect("json");
    assert_eq!(m["tags"], json!([]));
    // Deleting a model takes its tags with it.
    patch(ids[1], json!({"tags": ["gone"]})).await;
    let r = app
        .client
        .delete(app.url(&format!("/api/models/{}", ids[1])))
        .send()
        .await
        .expect("delete");
    assert_eq!(r.status(), 204);
    assert_eq!(app.count("model_tags").await, 0);
}

#[tokio::test]
async fn a_joint_fit_shares_what_it_is_told_and_offers_the_lag_when_flights_disagree() {
    let app = spawn_app().await;
    let light = app
        .upload_ok("kp1.csv", &flight_csv(1.0, 0.42, 21), &[("kp", "1")])
        .await;
    let heavy = app
        .upload_ok("kp2.csv", &flight_csv(2.0, 0.61, 22), &[("kp", "2")])
        .await;
    let fit = |share: &'static str| json!({"log_ids": [light, heavy], "joint": true, "structure": "loop", "share": share});
    // Sharing everything: the two masses disagree, and the lag is offered beside the loop.
    let r = app.post_json("/api/fits/height", &fit("m,kd,delay")).await;
    assert_eq!(r.status(), 201);
    let body: Value = r.json().await.expect("json");
    let result = &body["models"][0]["result"];
    assert_eq!(result["settings"]["share"], "m,kd,delay");
    let c = &result["consistency"];
    assert_eq!(c["consistent"], false, "{}", c["summary"]);
    assert_eq!(c["richer"]["structure"], "loop_lag");
    assert_eq!(
        c["richer"]["consistency"]["per_flight"]
            .as_array()
            .map(Vec::len),
        Some(2)
    );
    assert!(c["richer"]["delta_aic"].is_number());
    // Sharing the mass alone: kd and the delay per flight, and only the mass tested.
    let r = app.post_json("/api/fits/height", &fit("m")).await;
    assert_eq!(r.status(), 201);
    let body: Value = r.json().await.expect("json");
    let result = &body["models"][0]["result"];
    let names: Vec<&str> = result["params"]
        .as_array()
        .expect("params")
        .iter()
        .filter_map(|p| p["name"].as_str())
        .collect();
    for name in ["mass_kg", "kd[0]", "kd[1]", "delay_s[0]", "delay_s[1]"] {
        assert!(names.contains(&name), "{name} in {names:?}");
    }
    let tested: Vec<&str> = result["consistency"]["tests"]
        .as_array()
        .expect("tests")
        .iter()
        .filter_map(|t| t["parameter"].as_str())
        .collect();
    assert_eq!(tested, ["mass_kg"]);
    // A share without the mass is refused, naming the option, and stores nothing.
    let before = app.count("models").await;
    let (status, _, message) = error_of(app.post_json("/api/fits/height", &fit("kd")).await).await;
    assert_eq!(status, 400, "{message}");
    assert!(message.contains("share"), "{message}");
    assert_eq!(app.count("models").await, before);
}

#[tokio::test]
async fn a_pitch_sine_model_proposes_its_next_sinusoid() {
    let app = spawn_app().await;
    let csv = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/pitch_sines.csv"),
    )
    .expect("sample log");
    let log = app.upload_ok("pitch_sines.csv", &csv, &[]).await;
    let r = app
        .post_json("/api/fits/pitch-sine", &json!({"log_id": log}))
        .await;
    assert_eq!(r.status(), 201);
    let body: Value = r.json().await.expect("json");
    let id = body["models"][0]["id"].as_i64().expect("id");
    let path = format!("/api/models/{id}/plan");
    let r = app
        .post_json(
            &path,
            &json!({"frequencies": [1.0, 4.0, 200.0], "max_angle_rad": 0.2}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let p: Value = r.json().await.expect("json");
    let e = p["experiments"].as_array().expect("experiments");
    // 200 rad/s is above 0.8 of Nyquist at the log's 30 ms (84 rad/s): two candidates.
    assert_eq!(e.len(), 2, "{p}");
    for x in e {
        assert!(x["amplitudes"][0].as_f64().expect("amplitude") <= 0.2 + 1e-12);
        assert!(x["shrink"].as_f64().expect("shrink") < 1.0);
        assert!(x["schedule"]
            .as_str()
            .expect("schedule")
            .starts_with("0@0,"));
        for name in ["k", "a", "wn", "zeta"] {
            assert!(x["predicted_ci95"][name].is_array(), "{name}: {x}");
        }
    }
    assert!(e[0]["shrink"].as_f64() <= e[1]["shrink"].as_f64());
    // A height option on a pitch model is named.
    let (status, _, message) = error_of(app.post_json(&path, &json!({"kps": [1]})).await).await;
    assert_eq!(status, 400);
    assert!(message.contains("kps"), "{message}");
}
