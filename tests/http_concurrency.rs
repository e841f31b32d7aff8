//! Many uploads and fits at once: all complete, none meets "database is locked", and the
//! server keeps answering while the fits run.
#![cfg(feature = "server")]

mod common;

use common::{height_log_csv, spawn_app, TestApp};
use serde_json::{json, Value};
use std::sync::Arc;
use std::time::{Duration, Instant};

const CLIENTS: u64 = 24;

async fn upload_and_fit(app: Arc<TestApp>, seed: u64) -> Result<(i64, i64), String> {
    let r = app
        .upload(
            &format!("kp1-{seed}.csv"),
            &height_log_csv(seed),
            &[("kp", "1.0")],
        )
        .await;
    let (status, body) = (r.status(), r.text().await.map_err(|e| e.to_string())?);
    if status != 201 {
        return Err(format!("upload {seed}: {status} {body}"));
    }
    let log: Value = serde_json::from_str(&body).map_err(|e| e.to_string())?;
    let r = app
        .post_json(
            "/api/fits/height",
            &json!({"log_id": log["id"], "delay": "estimate"}),
        )
        .await;
    let (status, body) = (r.status(), r.text().await.map_err(|e| e.to_string())?);
    if status != 201 {
        return Err(format!("fit {seed}: {status} {body}"));
    }
    let fit: Value = serde_json::from_str(&body).map_err(|e| e.to_string())?;
    Ok((
        log["id"].as_i64().unwrap_or(-1),
        fit["models"][0]["id"].as_i64().unwrap_or(-1),
    ))
}

async fn theory_and_simulate(app: Arc<TestApp>, k: u64) -> Result<(), String> {
    let body = json!({"kind": "height", "mass": 0.3 + 0.01 * k as f64, "kp": 1.0, "kd": 0.5});
    let r = app.post_json("/api/models/theory", &body).await;
    let m: Value = r.json().await.map_err(|e| e.to_string())?;
    let path = format!("/api/models/{}/simulate", m["id"]);
    let r = app
        .post_json(
            &path,
            &json!({"input": {"type": "step"}, "t_end": 20.0, "dt": 0.001}),
        )
        .await;
    match r.status().as_u16() {
        200 => Ok(()),
        s => Err(format!(
            "simulate {k}: {s} {}",
            r.text().await.unwrap_or_default()
        )),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn two_dozen_concurrent_uploads_and_fits_all_complete() {
    let app = Arc::new(spawn_app().await);
    let mut tasks = Vec::new();
    for seed in 0..CLIENTS {
        tasks.push(tokio::spawn(upload_and_fit(app.clone(), seed)));
    }
    let mut sims = Vec::new();
    for k in 0..CLIENTS {
        sims.push(tokio::spawn(theory_and_simulate(app.clone(), k)));
    }
    // While the fits queue for the compute pool, light requests are still answered at once.
    tokio::time::sleep(Duration::from_millis(200)).await;
    let started = Instant::now();
    assert_eq!(app.get("/healthz").await.status(), 200);
    assert_eq!(app.get("/api/logs").await.status(), 200);
    let waited = started.elapsed();

    let mut errors = Vec::new();
    let mut ids = Vec::new();
    for t in tasks {
        match t.await.expect("task") {
            Ok(pair) => ids.push(pair),
            Err(e) => errors.push(e),
        }
    }
    for t in sims {
        if let Err(e) = t.await.expect("task") {
            errors.push(e);
        }
    }
    assert!(errors.is_empty(), "{errors:#?}");
    assert!(
        waited < Duration::from_secs(2),
        "reads waited {waited:?} behind the fits"
    );
    assert_eq!(app.count("logs").await, CLIENTS as i64);
    assert_eq!(app.count("models").await, 2 * CLIENTS as i64);
    assert_eq!(app.count("model_logs").await, CLIENTS as i64);
    let mut logs: Vec<i64> = ids.iter().map(|p| p.0).collect();
    logs.sort_unstable();
    logs.dedup();
    assert_eq!(logs.len(), CLIENTS as usize, "every upload got its own log");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn racing_identical_uploads_store_one_log() {
    let app = Arc::new(spawn_app().await);
    let csv = Arc::new(height_log_csv(99));
    let mut tasks = Vec::new();
    for k in 0..CLIENTS {
        let (app, csv) = (app.clone(), csv.clone());
        tasks.push(tokio::spawn(async move {
            let r = app.upload(&format!("same-{k}.csv"), &csv, &[]).await;
            let status = r.status().as_u16();
            let body: Value = r.json().await.expect("json");
            (status, body["id"].as_i64())
        }));
    }
    let mut ids = Vec::new();
    for t in tasks {
        let (status, id) = t.await.expect("task");
        assert!(status == 200 || status == 201, "{status}");
        ids.push(id.expect("id"));
    }
    ids.dedup();
    assert_eq!(ids.len(), 1, "{ids:?}");
    assert_eq!(app.count("logs").await, 1);
}
