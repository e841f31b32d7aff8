//! The whole lab workflow over HTTP against the real server: upload, fit, list, simulate,
//! compare, delete.
#![cfg(feature = "server")]

mod common;

use common::{height_log_csv, mat_file, spawn_app};
use serde_json::{json, Value};

#[tokio::test]
async fn health_answers_ok_and_readiness_asks_the_database() {
    let app = spawn_app().await;
    let r = app.get("/healthz").await;
    assert_eq!(r.status(), 200);
    let body: Value = r.json().await.expect("json");
    assert_eq!(body["status"], "ok");
    assert_eq!(body["compute"]["busy"], 0);
    assert!(body["compute"]["workers"].as_u64().is_some_and(|n| n >= 1));
    let r = app.get("/readyz").await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.json::<Value>().await.expect("json")["status"], "ready");
}

#[tokio::test]
async fn an_upload_reports_columns_samples_and_sha256() {
    let app = spawn_app().await;
    let csv = height_log_csv(1);
    let r = app
        .upload(
            "kp1.csv",
            &csv,
            &[
                ("drone", "ardrone-3"),
                ("kp", "1.0"),
                ("columns", "input=h_ref,output=h"),
            ],
        )
        .await;
    assert_eq!(r.status(), 201);
    assert!(r.headers()["location"]
        .to_str()
        .expect("ascii")
        .starts_with("/api/logs/"));
    let log: Value = r.json().await.expect("json");
    assert_eq!(log["name"], "kp1.csv");
    assert_eq!(log["columns"], json!(["h_ref", "h"]));
    assert_eq!(log["time_column"], "t");
    let rows = csv.lines().count() - 1;
    assert_eq!(log["samples"], rows);
    assert!((log["sample_time"].as_f64().expect("dt") - 0.065).abs() < 1e-12);
    assert!((log["duration"].as_f64().expect("duration") - 0.065 * (rows - 1) as f64).abs() < 1e-9);
    assert_eq!(log["sha256"].as_str().expect("sha").len(), 64);
    assert_eq!(log["drone"], "ardrone-3");
    assert_eq!(log["kp"], 1.0);
    assert_eq!(log["mapping"], json!({"input": "h_ref", "output": "h"}));
}

#[tokio::test]
async fn the_same_bytes_twice_give_back_the_same_log() {
    let app = spawn_app().await;
    let csv = height_log_csv(2);
    let first = app.upload_ok("a.csv", &csv, &[]).await;
    let again = app.upload("renamed.csv", &csv, &[]).await;
    assert_eq!(again.status(), 200);
    let body: Value = again.json().await.expect("json");
    assert_eq!(body["id"], first);
    assert_eq!(body["name"], "a.csv");
    assert_eq!(app.count("logs").await, 1);
}

#[tokio::test]
async fn a_raw_csv_body_is_a_log_with_metadata_from_the_query() {
    let app = spawn_app().await;
    let r = app
        .client
        .post(app.url("/api/logs?name=raw.csv&drone=d1&kp=2"))
        .header("content-type", "text/csv")
        .body(height_log_csv(3))
        .send()
        .await
        .expect("post");
    assert_eq!(r.status(), 201);
    let log: Value = r.json().await.expect("json");
    assert_eq!(
        (
            log["name"].as_str(),
            log["drone"].as_str(),
            log["kp"].as_f64()
        ),
        (Some("raw.csv"), Some("d1"), Some(2.0))
    );
    let listed: Value = app.get_json("/api/logs?drone=d1").await;
    assert_eq!(listed["logs"].as_array().expect("list").len(), 1);
    let none: Value = app.get_json("/api/logs?drone=other").await;
    assert_eq!(none, json!({"logs": [], "next": null}));
}

#[tokio::test]
async fn a_mat_file_uploads_with_variable_index_columns() {
    let app = spawn_app().await;
    let t: Vec<f64> = (0..50).map(|k| k as f64 * 0.065).collect();
    let states: Vec<f64> = (0..100).map(|k| (k as f64 * 0.1).sin() + 2.0).collect();
    let bytes = mat_file(&[("t", 50, &t), ("states", 50, &states)]);
    let raw = app
        .client
        .post(app.url("/api/logs?name=pitch.mat&columns=input=states:1,output=states:2"))
        .header("content-type", "application/x-matlab-data")
        .body(bytes.clone())
        .send()
        .await
        .expect("post");
    assert_eq!(raw.status(), 201);
    let log: Value = raw.json().await.expect("json");
    assert_eq!(log["format"], "mat");
    assert_eq!(log["time_column"], "t");
    assert_eq!(log["columns"], json!(["states:1", "states:2"]));
    assert_eq!(log["samples"], 50);
    let data: Value = app
        .get_json(&format!("/api/logs/{}/data?columns=states:2", log["id"]))
        .await;
    assert_eq!(data["columns"]["states:2"][0], states[50]);
    // The same bytes as a multipart upload are the same log.
    let part = reqwest::multipart::Part::bytes(bytes).file_name("again.mat");
    let form = reqwest::multipart::Form::new().part("file", part);
    let again = app
        .client
        .post(app.url("/api/logs"))
        .multipart(form)
        .send()
        .await
        .expect("post");
    assert_eq!(again.status(), 200);
    assert_eq!(again.json::<Value>().await.expect("json")["id"], log["id"]);
}

#[tokio::test]
async fn log_data_comes_as_json_or_csv() {
    let app = spawn_app().await;
    let csv = height_log_csv(4);
    let id = app.upload_ok("d.csv", &csv, &[]).await;
    let data: Value = app
        .get_json(&format!("/api/logs/{id}/data?columns=h"))
        .await;
    let rows = csv.lines().count() - 1;
    assert_eq!(data["time"].as_array().expect("time").len(), rows);
    assert_eq!(data["columns"]["h"].as_array().expect("h").len(), rows);
    assert!(data["columns"].get("h_ref").is_none());
    let r = app
        .client
        .get(app.url(&format!("/api/logs/{id}/data")))
        .header("accept", "text/csv")
        .send()
        .await
        .expect("get");
    assert!(r.headers()["content-type"]
        .to_str()
        .expect("ascii")
        .starts_with("text/csv"));
    // Shortest round-trip floats: the CSV served is the CSV uploaded.
    assert_eq!(r.text().await.expect("text"), csv);
    let windowed: Value = app
        .get_json(&format!("/api/logs/{id}/data?columns=h&window=1,2"))
        .await;
    assert!(windowed["time"]
        .as_array()
        .expect("time")
        .iter()
        .all(|t| (1.0..=2.0).contains(&t.as_f64().expect("t"))));
}

#[tokio::test]
async fn a_theory_model_is_stored_and_simulated() {
    let app = spawn_app().await;
    let r = app
        .post_json(
            "/api/models/theory",
            &json!({"kind": "height", "mass": 0.42, "kp": 1.3, "kd": 0.9}),
        )
        .await;
    assert_eq!(r.status(), 201);
    let m: Value = r.json().await.expect("json");
    assert_eq!(m["kind"], "theory-height");
    assert_eq!(m["method"], "theory");
    assert_eq!(m["quadid_version"], env!("CARGO_PKG_VERSION"));
    let id = m["id"].as_i64().expect("id");
    let den = m["tf"]["den"].as_array().expect("den");
    assert!((den[2].as_f64().expect("a0") - 1.3 / 0.42).abs() < 1e-12);

    let step: Value = app.get_json(&format!("/api/models/{id}/step")).await;
    let y = step["output"].as_array().expect("output");
    assert!((y.last().and_then(Value::as_f64).expect("y_end") - 1.0).abs() < 1e-3);
    assert!(step["info"]["overshoot_percent"].as_f64().is_some());

    let poles: Value = app.get_json(&format!("/api/models/{id}/poles")).await;
    assert_eq!(poles["poles"].as_array().expect("poles").len(), 2);
    assert_eq!(poles["stable"], true);

    let bode: Value = app
        .get_json(&format!("/api/models/{id}/bode?w=0,1,10"))
        .await;
    assert!((bode["magnitude"][0].as_f64().expect("dc") - 1.0).abs() < 1e-12);
    assert_eq!(bode["phase_deg"].as_array().expect("phase").len(), 3);
}

#[tokio::test]
async fn every_generated_input_simulates() {
    let app = spawn_app().await;
    let m: Value = app
        .post_json(
            "/api/models/theory",
            &json!({"kind": "pitch", "k": 1.8838, "a": 2.8285, "wn": 3.4057, "zeta": 0.4872}),
        )
        .await
        .json()
        .await
        .expect("json");
    let path = format!("/api/models/{}/simulate", m["id"]);
    for input in [
        json!({"type": "step", "amplitude": 0.2}),
        json!({"type": "pulse", "start": 1.0, "width": 0.5}),
        json!({"type": "sine", "omega": 2.0, "amplitude": 0.1}),
        json!({"type": "series", "time": [0.0, 0.1, 0.2, 0.3], "values": [0.0, 1.0, 1.0, 0.0]}),
    ] {
        let r = app
            .post_json(&path, &json!({"input": input, "t_end": 5.0, "dt": 0.01}))
            .await;
        assert_eq!(r.status(), 200, "{input}");
        let sim: Value = r.json().await.expect("json");
        let n = sim["time"].as_array().expect("time").len();
        assert_eq!(sim["output"].as_array().expect("output").len(), n);
    }
    let r = app
        .client
        .post(app.url(&path))
        .header("accept", "text/csv")
        .json(&json!({"input": {"type": "step"}, "t_end": 1.0, "dt": 0.5}))
        .send()
        .await
        .expect("post");
    let text = r.text().await.expect("csv");
    assert_eq!(text.lines().next(), Some("time,input,output"));
    assert_eq!(text.lines().count(), 4);
}

/// Upload, fit, list, patch, simulate on the log, compare with a theory model, delete.
#[tokio::test]
async fn the_whole_workflow_runs_over_http() {
    let app = spawn_app().await;
    let log_id = app
        .upload_ok(
            "kp1.csv",
            &height_log_csv(7),
            &[
                ("drone", "d7"),
                ("kp", "1.0"),
                ("columns", "input=h_ref,output=h"),
            ],
        )
        .await;

    let r = app
        .post_json(
            "/api/fits/height",
            &json!({"log_id": log_id, "kp": 1.0, "delay": "none", "structure": "theory"}),
        )
        .await;
    let status = r.status();
    let fit: Value = r.json().await.expect("json");
    assert_eq!(status, 201, "{fit}");
    let model = &fit["models"][0];
    let model_id = model["id"].as_i64().expect("id");
    assert_eq!(model["kind"], "height");
    assert_eq!(model["drone"], "d7");
    assert_eq!(model["sources"][0]["log_id"], log_id);
    assert_eq!(
        model["sources"][0]["sha256"].as_str().expect("sha").len(),
        64
    );
    assert!(
        model["fit_percent"].as_f64().expect("fit") > 90.0,
        "{model}"
    );
    assert_eq!(model["settings"]["kp"], json!([1.0]));

    let listed: Value = app
        .get_json(&format!("/api/models?kind=height&log={log_id}&drone=d7"))
        .await;
    assert_eq!(listed["models"].as_array().expect("list").len(), 1);
    let none: Value = app.get_json("/api/models?kind=tf").await;
    assert_eq!(none, json!({"models": [], "next": null}));

    let patched: Value = app
        .client
        .patch(app.url(&format!("/api/models/{model_id}")))
        .json(&json!({"name": "kp 1.0 theory fit", "notes": "group 3"}))
        .send()
        .await
        .expect("patch")
        .json()
        .await
        .expect("json");
    assert_eq!(
        (patched["name"].as_str(), patched["notes"].as_str()),
        (Some("kp 1.0 theory fit"), Some("group 3"))
    );

    let sim: Value = app
        .post_json(
            &format!("/api/models/{model_id}/simulate"),
            &json!({"input": {"type": "log", "log_id": log_id}}),
        )
        .await
        .json()
        .await
        .expect("json");
    assert!(
        sim["log"]["fit_percent"].as_f64().expect("fit") > 90.0,
        "{}",
        sim["log"]
    );

    let theory: Value = app
        .post_json(
            "/api/models/theory",
            &json!({"kind": "height", "mass": 0.1737, "kp": 1.0, "kd": 0.2939}),
        )
        .await
        .json()
        .await
        .expect("json");
    let cmp: Value = app
        .post_json(
            "/api/compare",
            &json!({"log_id": log_id, "model_ids": [model_id, theory["id"]]}),
        )
        .await
        .json()
        .await
        .expect("json");
    assert_eq!(cmp["models"].as_array().expect("models").len(), 2);
    for m in cmp["models"].as_array().expect("models") {
        assert!(
            m["fit_percent"].as_f64().expect("fit") > 80.0,
            "{}",
            m["fit_percent"]
        );
    }

    assert_eq!(
        app.client
            .delete(app.url(&format!("/api/logs/{log_id}")))
            .send()
            .await
            .expect("delete")
            .status(),
        204
    );
    let kept: Value = app.get_json(&format!("/api/models/{model_id}")).await;
    assert_eq!(
        kept["sources"][0]["log_id"],
        Value::Null,
        "the model outlives its log"
    );
    assert_eq!(kept["sources"][0]["name"], "kp1.csv");
    assert_eq!(
        app.client
            .delete(app.url(&format!("/api/models/{model_id}")))
            .send()
            .await
            .expect("delete")
            .status(),
        204
    );
    assert_eq!(
        app.get(&format!("/api/models/{model_id}")).await.status(),
        404
    );
    assert_eq!(app.count("model_logs").await, 0);
}

#[tokio::test]
async fn the_contract_is_served_as_json() {
    let app = spawn_app().await;
    let spec: Value = app.get_json("/api/openapi.json").await;
    assert!(spec["openapi"].as_str().expect("version").starts_with("3."));
    assert!(spec["paths"]["/api/logs"].is_object());
}

/// A model's representation is kept between GETs, and every change to it shows at once: a
/// rename through the API, its log's deletion, its own deletion, and a write to the database
/// by another connection (as another process would make it), which the server hears of within
/// one poll of SQLite's `data_version` (every 5 ms), or by PostgreSQL's notification (the test
/// allows 5 s for a loaded machine); its transfer function, kept for its responses, goes with
/// it.
#[tokio::test]
async fn a_kept_model_shows_every_change_to_it() {
    let app = spawn_app().await;
    let log_id = app
        .upload_ok("kept.csv", &height_log_csv(11), &[("kp", "1.0")])
        .await;
    let fit: Value = app
        .post_json(
            "/api/fits/height",
            &json!({"log_id": log_id, "delay": "none", "structure": "theory"}),
        )
        .await
        .json()
        .await
        .expect("json");
    let id = fit["models"][0]["id"].as_i64().expect("id");
    let path = format!("/api/models/{id}");
    let first = app.get_json(&path).await;
    assert_eq!(app.get_json(&path).await, first);
    // The default view and the one with its arrays are not confused.
    let whole = app.get_json(&format!("{path}?include=simulation")).await;
    assert!(whole["result"]["simulation"].is_array(), "{whole}");
    let shown = app.get_json(&path).await;
    assert!(shown["result"]["simulation"].is_null(), "{shown}");
    assert_eq!(shown["omitted"], json!(["simulation"]));

    let r = app
        .client
        .patch(app.url(&path))
        .json(&json!({"name": "renamed", "tags": ["kept"]}))
        .send()
        .await
        .expect("patch");
    assert_eq!(r.status(), 200);
    let seen = app.get_json(&path).await;
    assert_eq!(
        (seen["name"].as_str(), &seen["tags"]),
        (Some("renamed"), &json!(["kept"]))
    );

    let sql = "UPDATE models SET name = 'from elsewhere' WHERE id = $1";
    match &app.db {
        quadid::store::Db::Sqlite(p) => sqlx::query(sql).bind(id).execute(p).await.map(|_| ()),
        quadid::store::Db::Postgres(p) => sqlx::query(sql).bind(id).execute(p).await.map(|_| ()),
    }
    .expect("update");
    let started = std::time::Instant::now();
    loop {
        let name = app.get_json(&path).await["name"].clone();
        if name == "from elsewhere" {
            break;
        }
        assert!(started.elapsed().as_secs() < 5, "still {name} after 5 s");
        tokio::time::sleep(std::time::Duration::from_millis(2)).await;
    }

    assert_eq!(app.get_json(&path).await["sources"][0]["log_id"], log_id);
    let r = app
        .client
        .delete(app.url(&format!("/api/logs/{log_id}")))
        .send()
        .await;
    assert_eq!(r.expect("delete log").status(), 204);
    let seen = app.get_json(&path).await;
    assert!(seen["sources"][0]["log_id"].is_null(), "{seen}");
    assert_eq!(seen["sources"][0]["name"], "kept.csv");

    // Its transfer function is kept too: the step response is the same from the cache, and
    // gone with the model.
    let step = format!("{path}/step?t_end=5&dt=0.01");
    let first_step = app.get_json(&step).await;
    assert_eq!(first_step["time"].as_array().map(Vec::len), Some(501));
    assert_eq!(app.get_json(&step).await, first_step);
    let r = app.client.delete(app.url(&path)).send().await;
    assert_eq!(r.expect("delete").status(), 204);
    assert_eq!(app.get(&path).await.status(), 404);
    assert_eq!(app.get(&step).await.status(), 404);
    assert_eq!(app.get(&format!("{path}/bode")).await.status(), 404);
}
