//! Several quadid processes on one PostgreSQL database: the real binary twice, on random
//! loopback ports. The same bytes uploaded through both at once are one log, concurrent fits
//! through both all succeed, a change through one shows on the other that kept the model, and
//! a job whose instance is killed (-9) is finished, once, by the other. Skipped (and says so)
//! when `QUADID_TEST_POSTGRES` is not set.
#![cfg(feature = "server")]

mod common;

use common::{create_postgres_database, height_log_csv, postgres_admin_url};
use quadid::store::Db;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// A `quadid serve` process; killed (-9) when dropped if still running.
struct Instance {
    child: Child,
    base: String,
}

impl Drop for Instance {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Instance {
    /// Starts the binary on `db` with extra environment; returns once it has said where it
    /// listens, so several can be started (and migrate) at the same moment.
    fn start_all(db: &str, envs: &[&[(&str, &str)]]) -> Vec<Instance> {
        let mut waiting = Vec::new();
        for env in envs {
            let mut cmd = Command::new(env!("CARGO_BIN_EXE_quadid"));
            cmd.args(["serve", "--addr", "127.0.0.1:0", "--db", db])
                .env("RUST_LOG", "quadid=info")
                .env_remove("QUADID_TOKEN")
                .env_remove("DATABASE_URL")
                .stderr(Stdio::piped());
            for (k, v) in env.iter() {
                cmd.env(k, v);
            }
            let mut child = cmd.spawn().expect("spawn quadid serve");
            let stderr = child.stderr.take().expect("stderr");
            let (tx, rx) = mpsc::channel();
            std::thread::spawn(move || {
                let mut sent = false;
                for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                    if !sent {
                        if let Some(at) = line.find("http://") {
                            let url = line[at..]
                                .split_whitespace()
                                .next()
                                .unwrap_or("")
                                .to_string();
                            let _ = tx.send(url);
                            sent = true;
                        }
                    }
                }
            });
            waiting.push((child, rx));
        }
        waiting
            .into_iter()
            .map(|(child, rx)| {
                let base = rx
                    .recv_timeout(Duration::from_secs(60))
                    .expect("the server said where it listens");
                Instance { child, base }
            })
            .collect()
    }

    fn url(&self, path: &str) -> String {
        format!("{}{}", self.base, path)
    }
}

async fn setup() -> Option<(String, Db)> {
    let Some(admin) = postgres_admin_url() else {
        println!("skipped: set QUADID_TEST_POSTGRES to an admin URL to run the two-instance tests");
        return None;
    };
    let url = create_postgres_database(&admin).await;
    let db = Db::connect(&url, 2).await.expect("connect");
    Some((url, db))
}

#[tokio::test]
async fn two_instances_store_the_same_bytes_once_and_fit_concurrently_without_errors() {
    let Some((url, db)) = setup().await else {
        return;
    };
    // Both start (and migrate the empty database) at the same moment.
    let instances = Instance::start_all(&url, &[&[], &[]]);
    let client = reqwest::Client::new();
    let csv = height_log_csv(11);

    let mut uploads = tokio::task::JoinSet::new();
    for k in 0..16 {
        let target =
            instances[k % 2].url("/api/logs?name=same.csv&kp=1.0&columns=input=h_ref,output=h");
        let (client, csv) = (client.clone(), csv.clone());
        uploads.spawn(async move {
            let r = client
                .post(target)
                .header("content-type", "text/csv")
                .body(csv)
                .send()
                .await
                .expect("upload");
            let status = r.status().as_u16();
            let body: Value = r.json().await.expect("json");
            (status, body["id"].as_i64())
        });
    }
    let mut created = 0;
    let mut ids = Vec::new();
    while let Some(done) = uploads.join_next().await {
        let (status, id) = done.expect("join");
        assert!(status == 201 || status == 200, "{status}");
        created += (status == 201) as usize;
        ids.push(id.expect("id"));
    }
    assert_eq!(created, 1, "exactly one upload created the log");
    assert!(ids.iter().all(|i| *i == ids[0]), "{ids:?}");
    assert_eq!(db.count("logs").await.expect("count"), 1);

    // Distinct uploads and fits through both at once.
    let mut work = tokio::task::JoinSet::new();
    for k in 0..8 {
        let base = instances[k % 2].base.clone();
        let (client, log_id) = (client.clone(), ids[0]);
        work.spawn(async move {
            let r = client
                .post(format!("{base}/api/logs?name=own{k}.csv&kp=1.0"))
                .header("content-type", "text/csv")
                .body(height_log_csv(100 + k as u64))
                .send()
                .await
                .expect("upload");
            assert_eq!(r.status(), 201);
            let fit = json!({"log_id": log_id, "structure": "free", "delay": "none"});
            let r = client
                .post(format!("{base}/api/fits/height"))
                .json(&fit)
                .send()
                .await
                .expect("fit");
            let status = r.status().as_u16();
            let body = r.text().await.expect("body");
            (status, body)
        });
    }
    while let Some(done) = work.join_next().await {
        let (status, body) = done.expect("join");
        assert_eq!(status, 201, "{body}");
    }
    assert_eq!(db.count("logs").await.expect("count"), 9);
    assert_eq!(db.count("models").await.expect("count"), 8);
    // Each instance sees what the other stored.
    for i in &instances {
        let logs: Value = client
            .get(i.url("/api/logs"))
            .send()
            .await
            .expect("list")
            .json()
            .await
            .expect("json");
        assert_eq!(logs["logs"].as_array().map(Vec::len), Some(9));
    }
}

/// Each instance keeps the models it has read; a change made through the other reaches it
/// by PostgreSQL's notification (the triggers of `migrations/postgres`): a rename, a tag, a
/// deletion of the model's log and of the model itself all show on the instance that kept it,
/// within the notification's delivery (the test allows 5 s for a loaded machine), and a
/// model fitted meanwhile through the other (an insert, which is not announced) shows too.
#[tokio::test]
async fn a_change_through_one_instance_shows_on_the_other_that_kept_the_model() {
    let Some((url, _db)) = setup().await else {
        return;
    };
    let instances = Instance::start_all(&url, &[&[], &[]]);
    let (a, b) = (&instances[0], &instances[1]);
    let client = reqwest::Client::new();
    let log: Value = client
        .post(a.url("/api/logs?name=kept.csv&kp=1.0&columns=input=h_ref,output=h"))
        .header("content-type", "text/csv")
        .body(height_log_csv(12))
        .send()
        .await
        .expect("upload")
        .json()
        .await
        .expect("json");
    let log_id = log["id"].as_i64().expect("log id");
    let fit = json!({"log_id": log_id, "structure": "theory", "delay": "none"});
    let fitted = |client: reqwest::Client, base: String| {
        let fit = fit.clone();
        async move {
            let r = client
                .post(format!("{base}/api/fits/height"))
                .json(&fit)
                .send()
                .await
                .expect("fit");
            assert_eq!(r.status(), 201);
            let body: Value = r.json().await.expect("json");
            body["models"][0]["id"].as_i64().expect("model id")
        }
    };
    let id = fitted(client.clone(), a.base.clone()).await;
    let path = format!("/api/models/{id}");
    let get = |i: &Instance| {
        let (client, url) = (client.clone(), i.url(&path));
        async move {
            let r = client.get(url).send().await.expect("get");
            let status = r.status().as_u16();
            (status, r.json::<Value>().await.unwrap_or(Value::Null))
        }
    };
    let first = get(b).await;
    assert_eq!(first.0, 200);
    assert_eq!(get(b).await, first, "kept and read alike");

    // Waits until instance B shows what `shows` looks for.
    let until_b = |what: &'static str, shows: fn(&(u16, Value)) -> bool| {
        let get = &get;
        async move {
            let started = std::time::Instant::now();
            loop {
                let seen = get(b).await;
                if shows(&seen) {
                    return;
                }
                assert!(
                    started.elapsed() < Duration::from_secs(5),
                    "{what}: still {seen:?}"
                );
                tokio::time::sleep(Duration::from_millis(2)).await;
            }
        }
    };
    let r = client
        .patch(a.url(&path))
        .json(&json!({"name": "renamed", "tags": ["kept"]}))
        .send()
        .await
        .expect("patch");
    assert_eq!(r.status(), 200);
    until_b("the rename", |(_, m)| {
        m["name"] == "renamed" && m["tags"] == json!(["kept"])
    })
    .await;

    let other = fitted(client.clone(), a.base.clone()).await;
    let r = client
        .get(b.url(&format!("/api/models/{other}")))
        .send()
        .await;
    assert_eq!(r.expect("get").status(), 200, "a model fitted through A");

    let r = client
        .delete(a.url(&format!("/api/logs/{log_id}")))
        .send()
        .await;
    assert_eq!(r.expect("delete log").status(), 204);
    until_b("the log's deletion", |(_, m)| {
        m["sources"][0]["log_id"].is_null() && m["sources"][0]["name"] == "kept.csv"
    })
    .await;

    let r = client.delete(a.url(&path)).send().await;
    assert_eq!(r.expect("delete").status(), 204);
    until_b("the deletion", |(status, _)| *status == 404).await;
}

async fn job(client: &reqwest::Client, url: &str) -> Value {
    client
        .get(url)
        .send()
        .await
        .expect("job")
        .json()
        .await
        .expect("json")
}

#[tokio::test]
async fn a_job_whose_instance_is_killed_is_finished_once_by_another() {
    let Some((url, db)) = setup().await else {
        return;
    };
    let lease = [
        ("QUADID_JOB_LEASE_MS", "1500"),
        ("QUADID_JOB_POLL_MS", "100"),
    ];
    // A holds every job it claims far longer than the test runs (the test-only knob).
    let mut a_env = lease.to_vec();
    a_env.push(("QUADID_JOB_HOLD_MS", "600000"));
    let mut a = Instance::start_all(&url, &[&a_env]);
    let a = a.pop().expect("instance A");
    let client = reqwest::Client::new();
    let r = client
        .post(a.url("/api/logs?name=h.csv&kp=1.0&columns=input=h_ref,output=h"))
        .header("content-type", "text/csv")
        .body(height_log_csv(21))
        .send()
        .await
        .expect("upload");
    assert_eq!(r.status(), 201);
    let log_id = r.json::<Value>().await.expect("json")["id"]
        .as_i64()
        .expect("id");
    let r = client
        .post(a.url("/api/fits/height"))
        .json(&json!({"log_id": log_id, "structure": "free", "delay": "none", "async": true}))
        .send()
        .await
        .expect("fit");
    assert_eq!(r.status(), 202);
    let location = r.headers()["location"]
        .to_str()
        .expect("location")
        .to_string();

    // Wait until A has claimed it, then kill A without warning.
    let mut claimed = false;
    for _ in 0..400 {
        if job(&client, &a.url(&location)).await["status"] == "running" {
            claimed = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(25)).await;
    }
    assert!(claimed, "instance A claimed the job");
    drop(a); // SIGKILL

    let b = Instance::start_all(&url, &[&lease])
        .pop()
        .expect("instance B");
    let mut finished = Value::Null;
    for _ in 0..1200 {
        let j = job(&client, &b.url(&location)).await;
        if j["status"] == "done" || j["status"] == "failed" {
            finished = j;
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert_eq!(finished["status"], "done", "{finished}");
    assert_eq!(
        finished["attempts"], 2,
        "claimed by A, then by B: {finished}"
    );
    assert_eq!(finished["model_ids"].as_array().map(Vec::len), Some(1));
    assert_eq!(db.count("models").await.expect("count"), 1, "stored once");
    // Still once a lease period later: nobody else runs it again.
    tokio::time::sleep(Duration::from_millis(1800)).await;
    assert_eq!(db.count("models").await.expect("count"), 1);
    assert_eq!(job(&client, &b.url(&location)).await["status"], "done");
}
