//! Requests sized to hurt: each bound is checked before anything is allocated or computed, and
//! answered with a 400 that names the parameter and its limit, or a 503 past the compute
//! deadline; none of them stores anything or stops the server.
#![cfg(feature = "server")]

mod common;

use common::{
    error_of, height_log_csv, height_log_csv_of, spawn_app, spawn_app_with, spawn_in, TestApp,
};
use quadid::http::Config;
use serde_json::json;
use std::time::{Duration, Instant};

async fn theory_model(app: &TestApp) -> i64 {
    let r = app
        .post_json(
            "/api/models/theory",
            &json!({"kind": "height", "mass": 0.42, "kp": 1.0, "kd": 1.3}),
        )
        .await;
    assert_eq!(r.status(), 201);
    let body: serde_json::Value = r.json().await.expect("json");
    body["id"].as_i64().expect("id")
}

async fn assert_over_limit(r: reqwest::Response, param: &str) {
    let (status, code, message) = error_of(r).await;
    assert_eq!((status, code.as_str()), (400, "over_limit"), "{message}");
    assert!(
        message.contains(param) && message.contains("100000"),
        "{message}"
    );
}

#[tokio::test]
async fn a_bode_grid_of_a_trillion_points_is_a_400_and_the_server_lives() {
    let app = spawn_app().await;
    let id = theory_model(&app).await;
    let r = app
        .get(&format!("/api/models/{id}/bode?n=1000000000000"))
        .await;
    assert_over_limit(r, "n").await;
    assert_eq!(app.get("/healthz").await.status(), 200);
    assert_eq!(
        app.get(&format!("/api/models/{id}/bode?n=1000"))
            .await
            .status(),
        200
    );
}

#[tokio::test]
async fn step_and_simulation_grids_past_the_point_limit_are_400s() {
    let app = spawn_app().await;
    let id = theory_model(&app).await;
    let r = app
        .get(&format!("/api/models/{id}/step?t_end=1e300&dt=1e-300"))
        .await;
    assert_over_limit(r, "t_end/dt").await;
    let sim = format!("/api/models/{id}/simulate");
    let body = json!({"input": {"type": "step"}, "t_end": 1000.0, "dt": 0.001});
    assert_over_limit(app.post_json(&sim, &body).await, "t_end/dt").await;
    let long = vec![0.0; 100_001];
    let body = json!({"input": {"type": "series", "time": long, "values": [0.0]}});
    assert_over_limit(app.post_json(&sim, &body).await, "input.time").await;
    // Below the contract's minimum of a microsecond, t_end is refused on both routes.
    let r = app
        .get(&format!(
            "/api/models/{id}/step?t_end=1.1754943508222875e-38"
        ))
        .await;
    let (status, code, message) = error_of(r).await;
    assert_eq!((status, code.as_str()), (400, "invalid_grid"), "{message}");
    assert!(
        message.contains("t_end") && message.contains("1e-6"),
        "{message}"
    );
    let body = json!({"input": {"type": "step"}, "t_end": 1e-7});
    let (status, code, message) = error_of(app.post_json(&sim, &body).await).await;
    assert_eq!((status, code.as_str()), (400, "invalid_grid"), "{message}");
}

#[tokio::test]
async fn a_fit_over_too_many_or_repeated_logs_is_refused_before_it_runs() {
    let app = spawn_app().await;
    let id = app.upload_ok("k.csv", &height_log_csv(1), &[]).await;
    let many = vec![id; 2000];
    let r = app
        .post_json("/api/fits/height", &json!({"log_ids": many, "kp": 1.0}))
        .await;
    let (status, code, message) = error_of(r).await;
    assert_eq!((status, code.as_str()), (400, "over_limit"), "{message}");
    assert!(
        message.contains("log_ids") && message.contains("32"),
        "{message}"
    );
    let r = app
        .post_json(
            "/api/fits/height",
            &json!({"log_ids": [id, id], "kp": 1.0, "joint": true}),
        )
        .await;
    let (status, code, message) = error_of(r).await;
    assert_eq!((status, code.as_str()), (400, "duplicate_id"), "{message}");
    assert_eq!(app.count("models").await, 0);
}

#[tokio::test]
async fn a_comparison_of_too_many_models_is_refused() {
    let app = spawn_app().await;
    let log = app.upload_ok("k.csv", &height_log_csv(1), &[]).await;
    let ids: Vec<i64> = (1..=100_000).collect();
    let r = app
        .post_json("/api/compare", &json!({"log_id": log, "model_ids": ids}))
        .await;
    let (status, code, message) = error_of(r).await;
    assert_eq!((status, code.as_str()), (400, "over_limit"), "{message}");
    assert!(message.contains("model_ids"), "{message}");
    let model = theory_model(&app).await;
    let r = app
        .post_json(
            "/api/compare",
            &json!({"log_id": log, "model_ids": [model, model], "output": "h"}),
        )
        .await;
    assert_eq!(error_of(r).await.1, "duplicate_id");
}

#[tokio::test]
async fn a_fit_past_the_compute_deadline_is_a_503_and_stores_nothing() {
    let app = spawn_app().await;
    // Ten minutes of flight (9 231 samples): a delay-estimating tf fit of it takes tens of
    // ms on a release build. The timer fires at its next 1 ms tick, not at once, so the work
    // must outlast that tick many times over (a 12 s log's fit sometimes finished first).
    let id = app
        .upload_ok("k.csv", &height_log_csv_of(600.0, 1), &[])
        .await;
    let dir = app.stop().await;
    let app = spawn_in(
        dir,
        Config {
            compute_timeout: Duration::ZERO,
            workers: 1,
            ..Config::default()
        },
    )
    .await;
    let body = json!({"log_id": id, "input": "h_ref", "output": "h", "poles": 2, "zeros": 0,
                      "delay": "estimate"});
    let r = app.post_json("/api/fits/tf", &body).await;
    assert_eq!(r.headers()["retry-after"], "5");
    let (status, code, message) = error_of(r).await;
    assert_eq!(
        (status, code.as_str()),
        (503, "compute_timeout"),
        "{message}"
    );
    assert!(message.contains("QUADID_COMPUTE_TIMEOUT"), "{message}");
    assert_eq!(app.count("models").await, 0);
    // The server still answers what needs no computation.
    assert_eq!(app.get("/healthz").await.status(), 200);
}

#[tokio::test]
async fn a_fit_past_its_time_limit_is_stored_with_status_time_limit_and_says_why() {
    // A zero limit is spent before the first optimiser iteration: each fit stops at its
    // starting point, whatever the machine's speed.
    let app = spawn_app_with(Config {
        fit_time_limit: Duration::ZERO,
        ..Config::default()
    })
    .await;
    let id = app.upload_ok("k.csv", &height_log_csv(1), &[]).await;
    let fits = [
        (
            "/api/fits/tf",
            json!({"log_id": id, "input": "h_ref", "output": "h", "poles": 2, "zeros": 0}),
        ),
        (
            "/api/fits/height",
            json!({"log_id": id, "input": "h_ref", "output": "h", "kp": 1.0}),
        ),
    ];
    for (route, body) in fits {
        let r = app.post_json(route, &body).await;
        let status = r.status();
        let body: serde_json::Value = r.json().await.expect("json");
        assert_eq!(status, 201, "{route}: {body}");
        let model = &body["models"][0];
        assert_eq!(model["status"], "time_limit", "{route}: {model}");
        let warnings = model["result"]["warnings"].to_string();
        assert!(
            warnings.contains("time limit of 0 s") && warnings.contains("best found so far"),
            "{route}: {warnings}"
        );
        assert!(
            model["tf"]["den"].is_array(),
            "{route}: a model, if not a converged one"
        );
        let id = model["id"].as_i64().expect("id");
        let stored = app.get_json(&format!("/api/models/{id}")).await;
        assert_eq!(stored["status"], "time_limit", "{route}: as stored");
    }
}

/// How many compute workers are running work, from `/healthz`.
async fn busy(app: &TestApp) -> u64 {
    let health = app.get_json("/healthz").await;
    health["compute"]["busy"].as_u64().expect("compute.busy")
}

#[tokio::test]
async fn a_fit_whose_client_goes_away_frees_its_worker_at_once() {
    let app = spawn_app_with(Config {
        workers: 1,
        ..Config::default()
    })
    .await;
    // 100 minutes at 0.065 s: 92 000 samples, a fit of tens of seconds in a debug build
    // (25 s on the 2-core machine the README describes), far past the 5 s allowed below (it frees
    // its worker about 1 s after its client leaves, at its next optimiser iteration).
    let id = app
        .upload_ok("long.csv", &height_log_csv_of(6000.0, 2), &[])
        .await;
    let body = json!({"log_id": id, "input": "h_ref", "output": "h", "kp": 1.0});
    let (client, url) = (app.client.clone(), app.url("/api/fits/height"));
    let request = tokio::spawn(async move { client.post(url).json(&body).send().await });
    let start = Instant::now();
    while busy(&app).await == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the fit never started"
        );
        assert!(
            !request.is_finished(),
            "the fit ended before it could be abandoned"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    // The client goes: its connection closes with the request unanswered.
    request.abort();
    let gone = Instant::now();
    while busy(&app).await > 0 {
        assert!(
            gone.elapsed() < Duration::from_secs(5),
            "the abandoned fit still holds its worker"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    println!("worker freed {:?} after the client left", gone.elapsed());
    assert_eq!(app.count("models").await, 0, "nothing stored for nobody");
    let quick = app.upload_ok("k.csv", &height_log_csv(1), &[]).await;
    let r = app
        .post_json(
            "/api/fits/tf",
            &json!({"log_id": quick, "input": "h_ref", "output": "h", "poles": 2, "zeros": 0}),
        )
        .await;
    assert_eq!(r.status(), 201, "the freed worker takes the next fit");
}

#[tokio::test]
async fn a_header_of_a_hundred_thousand_columns_is_refused_naming_the_limit() {
    let app = spawn_app().await;
    let names: Vec<String> = (0..100_000).map(|i| format!("c{i}")).collect();
    let csv = format!(
        "t,{}\n0,{}\n",
        names.join(","),
        vec!["0"; 100_000].join(",")
    );
    let (status, code, message) = error_of(app.upload("wide.csv", &csv, &[]).await).await;
    assert_eq!(
        (status, code.as_str()),
        (400, "too_many_columns"),
        "{message}"
    );
    assert!(
        message.contains("100001") && message.contains("1024"),
        "{message}"
    );
    assert_eq!(app.count("logs").await, 0);
}

#[tokio::test]
async fn fit_options_that_set_the_work_are_bounded() {
    let app = spawn_app().await;
    let id = app.upload_ok("k.csv", &height_log_csv(1), &[]).await;
    for (path, body, param) in [
        (
            "/api/fits/height",
            json!({"log_id": id, "kp": 1.0, "max_iterations": 1_000_000_000u64}),
            "max_iterations",
        ),
        (
            "/api/fits/tf",
            json!({"log_id": id, "input": "h_ref", "output": "h", "poles": 100}),
            "poles",
        ),
    ] {
        let (status, code, message) = error_of(app.post_json(path, &body).await).await;
        assert_eq!((status, code.as_str()), (400, "over_limit"), "{message}");
        assert!(message.contains(param), "{message}");
    }
    assert_eq!(app.count("models").await, 0);
}

#[tokio::test]
async fn a_json_array_is_not_taken_for_an_object() {
    let app = spawn_app().await;
    let id = theory_model(&app).await;
    let r = app
        .client
        .patch(app.url(&format!("/api/models/{id}")))
        .json(&json!(["renamed", "notes"]))
        .send()
        .await
        .expect("patch");
    let (status, code, message) = error_of(r).await;
    assert_eq!((status, code.as_str()), (400, "invalid_json"), "{message}");
    let model = app.get_json(&format!("/api/models/{id}")).await;
    assert_ne!(model["name"], "renamed");
    let r = app.post_json("/api/compare", &json!([1, [id]])).await;
    assert_eq!(error_of(r).await.1, "invalid_json");
}

#[tokio::test]
async fn what_the_schema_allows_is_taken_integral_floats_as_ids_and_blank_windows() {
    let app = spawn_app().await;
    let log = app.upload_ok("k.csv", &height_log_csv(1), &[]).await;
    let model = theory_model(&app).await;
    let body =
        json!({"log_id": log as f64, "model_ids": [model as f64], "input": "h_ref", "output": "h"});
    assert_eq!(app.post_json("/api/compare", &body).await.status(), 200);
    let r = app.get(&format!("/api/logs/{log}/data?window=")).await;
    assert_eq!(r.status(), 200);
    let r = app.get(&format!("/api/models/{model}/bode?w=&n=10")).await;
    assert_eq!(r.status(), 200);
}
