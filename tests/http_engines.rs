//! The same answers from SQLite and PostgreSQL: pagination with cursors, exact floats, the same
//! timestamps, and fits as jobs. Each test runs on both engines; the PostgreSQL half says it is
//! skipped when `QUADID_TEST_POSTGRES` is not set.
#![cfg(feature = "server")]

mod common;

use common::{height_log_csv, spawn_on, Engine, TestApp};
use quadid::http::Config;
use serde_json::{json, Value};
use std::time::Duration;

const ENGINES: [Engine; 2] = [Engine::Sqlite, Engine::Postgres];

/// Quick job polling, so the job tests take a fraction of a second.
fn quick_jobs() -> Config {
    Config {
        job_poll: Duration::from_millis(50),
        ..Config::default()
    }
}

/// A tiny log, distinct for each `k`, that parses in microseconds.
fn tiny_csv(k: usize) -> String {
    format!("t,y\n0,{k}\n0.1,{}\n0.2,0\n", k + 1)
}

/// Runs `n` requests at most 8 at a time; each returns the status it got.
async fn in_parallel<F, Fut>(n: usize, make: F) -> Vec<u16>
where
    F: Fn(usize) -> Fut,
    Fut: std::future::Future<Output = u16> + Send + 'static,
{
    let mut statuses = Vec::with_capacity(n);
    let mut tasks = tokio::task::JoinSet::new();
    for k in 0..n {
        if tasks.len() == 8 {
            statuses.push(tasks.join_next().await.expect("task").expect("join"));
        }
        tasks.spawn(make(k));
    }
    while let Some(s) = tasks.join_next().await {
        statuses.push(s.expect("join"));
    }
    statuses
}

async fn fill(app: &TestApp, logs: usize, models: usize) {
    let client = app.client.clone();
    let url = app.url("/api/logs?name=tiny.csv&drone=d");
    let statuses = in_parallel(logs, |k| {
        let (client, url) = (client.clone(), url.clone());
        async move {
            let r = client
                .post(&url)
                .header("content-type", "text/csv")
                .body(tiny_csv(k))
                .send()
                .await
                .expect("upload");
            r.status().as_u16()
        }
    })
    .await;
    assert!(statuses.iter().all(|s| *s == 201), "{statuses:?}");
    let url = app.url("/api/models/theory");
    let statuses = in_parallel(models, |k| {
        let (client, url) = (client.clone(), url.clone());
        let kind = if k % 3 == 0 { "pitch" } else { "height" };
        let body = match kind {
            "pitch" => {
                json!({"kind": "pitch", "k": 1.0 + k as f64, "a": 2.8, "wn": 3.4, "zeta": 0.5})
            }
            _ => json!({"kind": "height", "mass": 0.42, "kp": 1.0 + k as f64, "kd": 1.3}),
        };
        async move {
            let r = client.post(&url).json(&body).send().await.expect("theory");
            r.status().as_u16()
        }
    })
    .await;
    assert!(statuses.iter().all(|s| *s == 201), "{statuses:?}");
}

fn ids(rows: &[Value]) -> Vec<i64> {
    rows.iter().map(|r| r["id"].as_i64().expect("id")).collect()
}

#[tokio::test]
async fn cursors_page_through_every_row_once_in_order_on_both_engines() {
    for engine in ENGINES {
        let Some(app) = spawn_on(engine, Config::default()).await else {
            continue;
        };
        fill(&app, 230, 240).await;

        let logs = app.get_all("/api/logs?limit=37", "logs").await;
        let log_ids = ids(&logs);
        assert_eq!(log_ids.len(), 230, "{engine:?}");
        assert!(
            log_ids.windows(2).all(|w| w[0] < w[1]),
            "{engine:?}: in order, once"
        );

        let models = app.get_all("/api/models?limit=50", "models").await;
        let model_ids = ids(&models);
        assert_eq!(model_ids.len(), 240, "{engine:?}");
        assert!(model_ids.windows(2).all(|w| w[0] < w[1]), "{engine:?}");

        // A filter pages the same way, and gives exactly the rows it matches.
        let pitch = app
            .get_all("/api/models?kind=theory-pitch&limit=7", "models")
            .await;
        let expected: Vec<i64> = models
            .iter()
            .filter(|m| m["kind"] == "theory-pitch")
            .map(|m| m["id"].as_i64().expect("id"))
            .collect();
        assert_eq!(ids(&pitch), expected, "{engine:?}");
        assert_eq!(expected.len(), 80, "{engine:?}");

        // Without a limit a page holds 100 rows and says where the next one starts.
        let first = app.get_json("/api/logs").await;
        assert_eq!(first["logs"].as_array().expect("logs").len(), 100);
        assert_eq!(first["next"], json!(log_ids[99].to_string()));
        let last = app.get_json("/api/logs?limit=1000").await;
        assert_eq!(last["next"], Value::Null);

        for bad in [
            "/api/logs?limit=0",
            "/api/logs?limit=1001",
            "/api/jobs?limit=",
            "/api/models?cursor=x",
        ] {
            let (status, code, _) = common::error_of(app.get(bad).await).await;
            assert_eq!(status, 400, "{bad}");
            assert!(
                code == "invalid_limit" || code == "invalid_cursor",
                "{code}"
            );
        }
        app.stop().await;
    }
}

#[tokio::test]
async fn floats_and_timestamps_come_back_exactly_on_both_engines() {
    let values = [
        0.1,
        1.0 / 3.0,
        0.1 + 0.2,
        2.2250738585072014e-308,
        5e-324,
        1.7976931348623157e308,
        123456.78901234567,
        std::f64::consts::PI,
    ];
    let stamp = |t: &Value| {
        let t = t.as_str().expect("timestamp");
        let b = t.as_bytes();
        t.len() == 24 && b[10] == b'T' && b[19] == b'.' && t.ends_with('Z')
    };
    for engine in ENGINES {
        let Some(app) = spawn_on(engine, Config::default()).await else {
            continue;
        };
        for (k, v) in values.iter().enumerate() {
            // kp is a DOUBLE PRECISION / REAL column, written from the form's text.
            let kp = format!("{v:e}");
            let id = app
                .upload_ok(&format!("f{k}.csv"), &tiny_csv(k), &[("kp", &kp)])
                .await;
            let log = app.get_json(&format!("/api/logs/{id}")).await;
            let back = log["kp"].as_f64().expect("kp");
            assert_eq!(
                back.to_bits(),
                v.to_bits(),
                "{engine:?}: kp {v:e} came back {back:e}"
            );
            assert!(
                stamp(&log["created_at"]),
                "{engine:?}: {}",
                log["created_at"]
            );

            // Inside the JSON text of a model's settings and result.
            if !(1e-6..1e6).contains(&v.abs()) {
                continue;
            }
            let r = app
                .post_json(
                    "/api/models/theory",
                    &json!({"kind": "pitch", "k": v, "a": 2.8285, "wn": 3.4057, "zeta": 0.4872}),
                )
                .await;
            assert_eq!(r.status(), 201, "{engine:?}");
            let posted: Value = r.json().await.expect("json");
            let id = posted["id"].as_i64().expect("id");
            let got = app.get_json(&format!("/api/models/{id}")).await;
            assert_eq!(got["result"], posted["result"], "{engine:?}");
            assert_eq!(got["tf"], posted["tf"], "{engine:?}");
            assert_eq!(got["created_at"], posted["created_at"], "{engine:?}");
            assert!(stamp(&got["created_at"]), "{engine:?}");
        }
        app.stop().await;
    }
}

/// Polls a job until it has finished, done or failed.
pub async fn wait_for_job(app: &TestApp, location: &str) -> Value {
    for _ in 0..1200 {
        let job = app.get_json(location).await;
        if job["status"] == "done" || job["status"] == "failed" {
            return job;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("job {location} never finished");
}

#[tokio::test]
async fn an_async_fit_is_a_job_that_ends_with_its_models_on_both_engines() {
    for engine in ENGINES {
        let Some(app) = spawn_on(engine, quick_jobs()).await else {
            continue;
        };
        let a = app
            .upload_ok("a.csv", &height_log_csv(1), &[("kp", "1.0")])
            .await;
        let b = app
            .upload_ok("b.csv", &height_log_csv(2), &[("kp", "1.0")])
            .await;
        let body = json!({"log_id": a, "input": "h_ref", "output": "h", "structure": "free",
                          "delay": "none", "async": true});
        let r = app.post_json("/api/fits/height", &body).await;
        assert_eq!(r.status(), 202, "{engine:?}");
        let location = r.headers()["location"]
            .to_str()
            .expect("location")
            .to_string();
        let accepted: Value = r.json().await.expect("json");
        assert_eq!(accepted["job"]["status"], "queued");
        assert_eq!(location, format!("/api/jobs/{}", accepted["job"]["id"]));

        let job = wait_for_job(&app, &location).await;
        assert_eq!(job["status"], "done", "{engine:?}: {job}");
        let model_ids = job["model_ids"].as_array().expect("model_ids").clone();
        assert_eq!(model_ids.len(), 1);
        let model = app.get_json(&format!("/api/models/{}", model_ids[0])).await;
        assert_eq!(model["kind"], "height");
        assert_eq!(model["sources"][0]["log_id"], json!(a));

        // Each log fitted on its own, as one job.
        let body = json!({"log_ids": [a, b], "input": "h_ref", "output": "h", "structure": "free",
                          "delay": "none", "each": true, "async": true});
        let r = app.post_json("/api/fits/height", &body).await;
        assert_eq!(r.status(), 202);
        let location = r.headers()["location"]
            .to_str()
            .expect("location")
            .to_string();
        let job = wait_for_job(&app, &location).await;
        assert_eq!(job["status"], "done", "{engine:?}: {job}");
        let each = job["model_ids"].as_array().expect("model_ids").clone();
        assert_eq!(each.len(), 2);
        for (id, log) in each.iter().zip([a, b]) {
            let m = app.get_json(&format!("/api/models/{id}")).await;
            assert_eq!(m["sources"].as_array().map(Vec::len), Some(1));
            assert_eq!(m["sources"][0]["log_id"], json!(log));
        }

        // What a synchronous fit refuses before computing is refused before queuing too.
        let r = app
            .post_json(
                "/api/fits/height",
                &json!({"log_id": 999, "kp": 1.0, "async": true}),
            )
            .await;
        assert_eq!(r.status(), 404);
        // A job that fails in the fit ends failed, with the error a response would have given.
        let mut flat = String::from("t,h_ref,h\n");
        for k in 0..200 {
            flat.push_str(&format!(
                "{},1,{}\n",
                k as f64 * 0.065,
                1.0 + 0.001 * ((k * 7) % 5) as f64
            ));
        }
        let flat_id = app.upload_ok("flat.csv", &flat, &[]).await;
        let r = app
            .post_json(
                "/api/fits/height",
                &json!({"log_id": flat_id, "kp": 1.0, "async": true}),
            )
            .await;
        assert_eq!(r.status(), 202);
        let location = r.headers()["location"]
            .to_str()
            .expect("location")
            .to_string();
        let job = wait_for_job(&app, &location).await;
        assert_eq!(job["status"], "failed");
        assert_eq!(job["error"]["code"], "no_experiment");
        assert!(
            job["error"]["message"]
                .as_str()
                .expect("message")
                .contains("no step"),
            "{job}"
        );
        assert_eq!(job.get("model_ids"), None);

        let listed = app.get_json("/api/jobs").await;
        assert_eq!(listed["jobs"].as_array().map(Vec::len), Some(3));
        let failed = app.get_json("/api/jobs?status=failed").await;
        assert_eq!(failed["jobs"].as_array().map(Vec::len), Some(1));
        assert_eq!(app.count("models").await, 3);
        app.stop().await;
    }
}

#[tokio::test]
async fn a_synchronous_each_fit_answers_one_model_per_log() {
    let Some(app) = spawn_on(common::suite_engine(), Config::default()).await else {
        return;
    };
    let a = app
        .upload_ok("a.csv", &height_log_csv(3), &[("kp", "1.0")])
        .await;
    let b = app
        .upload_ok("b.csv", &height_log_csv(4), &[("kp", "1.0")])
        .await;
    let r = app
        .post_json(
            "/api/fits/height",
            &json!({"log_ids": [a, b], "input": "h_ref", "output": "h", "structure": "free",
                    "delay": "none", "each": true}),
        )
        .await;
    assert_eq!(r.status(), 201);
    let body: Value = r.json().await.expect("json");
    assert_eq!(body["models"].as_array().map(Vec::len), Some(2));
}

#[tokio::test]
async fn a_sqlite_url_and_a_plain_path_open_the_same_database() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("q.db");
    let by_path = quadid::store::Db::connect(path.to_str().expect("utf-8"), 1)
        .await
        .expect("open by path");
    assert_eq!(by_path.engine(), "sqlite");
    by_path.close().await;
    let url = format!("sqlite://{}", path.display());
    let by_url = quadid::store::Db::connect(&url, 1)
        .await
        .expect("open by URL");
    assert_eq!(by_url.count("logs").await.expect("migrated"), 0);
    assert!(path.exists());
    assert_eq!(quadid::http::database_url(Some("x.db".into())), "x.db");
}
