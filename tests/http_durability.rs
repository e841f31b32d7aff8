//! What outlives the process: a restart on the same database keeps everything, and a process
//! killed in the middle of uploads, fits, renames and deletes leaves a consistent SQLite file
//! holding every write it acknowledged and nothing half written.
#![cfg(feature = "server")]

mod common;

use common::{height_log_csv, spawn_app, spawn_in, start_binary};
use quadid::http::Config;
use quadid::synth::Rng;
use serde_json::{json, Value};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

#[tokio::test]
async fn a_restart_on_the_same_file_keeps_everything() {
    let app = spawn_app().await;
    let log_id = app
        .upload_ok(
            "kp1.csv",
            &height_log_csv(5),
            &[("kp", "1.0"), ("drone", "d5")],
        )
        .await;
    let fit = app
        .post_json(
            "/api/fits/height",
            &json!({"log_id": log_id, "structure": "theory", "delay": "none"}),
        )
        .await;
    assert_eq!(fit.status(), 201);
    app.post_json(
        "/api/models/theory",
        &json!({"kind": "pitch", "k": 1.8838, "a": 2.8285, "wn": 3.4057, "zeta": 0.4872}),
    )
    .await;
    let logs: Value = app.get_json("/api/logs").await;
    let models: Value = app.get_json("/api/models").await;
    let data = app
        .get(&format!("/api/logs/{log_id}/data"))
        .await
        .text()
        .await
        .expect("text");

    let dir = app.stop().await;
    let again = spawn_in(dir, Config::default()).await;
    assert_eq!(
        again
            .get("/api/logs")
            .await
            .json::<Value>()
            .await
            .expect("json"),
        logs
    );
    assert_eq!(
        again
            .get("/api/models")
            .await
            .json::<Value>()
            .await
            .expect("json"),
        models
    );
    assert_eq!(
        again
            .get(&format!("/api/logs/{log_id}/data"))
            .await
            .text()
            .await
            .expect("text"),
        data
    );
    let next = again.upload_ok("kp2.csv", &height_log_csv(6), &[]).await;
    assert!(next > log_id, "ids are not reused");
}

/// A long CSV log (about `rows` × 30 bytes) without simulation, distinct per seed.
fn long_log_csv(seed: u64, rows: usize) -> String {
    let mut csv = String::with_capacity(rows * 32);
    csv.push_str("t,u,y\n");
    for k in 0..rows {
        let t = k as f64 * 0.01;
        csv.push_str(&format!(
            "{t},{},{}\n",
            (t + seed as f64).sin(),
            (0.5 * t).cos()
        ));
    }
    csv
}

fn check_consistent(db: &Path) -> usize {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    runtime.block_on(async {
        let pool = quadid::store::open(db, 1)
            .await
            .expect("reopen after the kill");
        let check: String = sqlx::query_scalar("PRAGMA integrity_check")
            .fetch_one(&pool)
            .await
            .expect("check");
        assert_eq!(check, "ok");
        let rows: Vec<(String, Vec<u8>, i64)> =
            sqlx::query_as("SELECT sha256, bytes, size FROM logs")
                .fetch_all(&pool)
                .await
                .expect("logs");
        for (sha, bytes, size) in &rows {
            let digest: String = Sha256::digest(bytes)
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect();
            assert_eq!(
                &digest, sha,
                "a stored log is not the bytes it was hashed from"
            );
            assert_eq!(*size as usize, bytes.len());
        }
        pool.close().await;
        rows.len()
    })
}

/// Starts uploads (four large ones and one whose body stops half way), then SIGKILLs the
/// server after `delay`; returns the number of logs in the database afterwards.
fn kill_during_uploads(db: &Path, round: u64, delay: Duration) -> usize {
    let (mut child, url) = start_binary(db);
    let client = raw_http::Client::new(&url);
    let senders: Vec<_> = (0..4)
        .map(|k| {
            client.post_csv_in_background(
                &format!("/api/logs?name=big{round}-{k}.csv"),
                long_log_csv(10 * round + k, 80_000),
            )
        })
        .collect();
    let mut half = client.start_raw_upload("/api/logs?name=half.csv", &long_log_csv(999, 80_000));
    std::thread::sleep(delay);
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
    let _ = half.flush();
    senders.into_iter().for_each(|h| drop(h.join()));
    let n = check_consistent(db);
    eprintln!("round {round}: {n} logs after a kill at {delay:?}");
    n
}

#[test]
fn a_process_killed_mid_upload_leaves_the_database_consistent() {
    let dir = tempfile::tempdir().expect("temp dir");
    let db = dir.path().join("quadid.db");
    let (mut child, url) = start_binary(&db);
    assert_eq!(
        raw_http::Client::new(&url).post_csv("/api/logs?name=base.csv", &height_log_csv(1)),
        201
    );
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");

    // Kills at several moments: before, during and after the large uploads commit.
    let mut logs = check_consistent(&db);
    for (round, ms) in [(1, 100), (2, 400), (3, 900), (4, 1600)] {
        let now = kill_during_uploads(&db, round, Duration::from_millis(ms));
        assert!(now >= logs, "committed logs were lost");
        logs = now;
    }

    let (mut child, url) = start_binary(&db);
    let listed = raw_http::Client::new(&url).get_json("/api/logs");
    let names: Vec<&str> = listed["logs"]
        .as_array()
        .expect("list")
        .iter()
        .filter_map(|l| l["name"].as_str())
        .collect();
    assert!(
        names.contains(&"base.csv") && !names.contains(&"half.csv"),
        "{names:?}"
    );
    assert_eq!(names.len(), logs);
    // SIGTERM shuts down gracefully: exit status 0.
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill")
        .success());
    assert!(child.wait().expect("exit").success());
    assert_eq!(check_consistent(&db), logs);
}

/// What a writer knows of one model after the kill: acknowledged writes are certain, the one
/// write in flight when the server died may have happened or not.
#[derive(Debug, Clone, PartialEq)]
enum Expect {
    /// Present with one of these names.
    Named(Vec<String>),
    Absent,
    /// Its deletion was in flight: present (with this name) or absent.
    PresentOrAbsent(String),
}

/// Everything one writer was answered before the server died.
#[derive(Debug, Default)]
struct Journal {
    /// Logs it uploaded and was answered 201 for, and whether it deleted them (acknowledged:
    /// `Some(true)`, in flight: `None`).
    logs: BTreeMap<i64, Option<bool>>,
    models: BTreeMap<i64, Expect>,
    writes: usize,
}

/// A whole number in 0..n from the simulator's seeded generator: the writers' choices and the
/// kill moments are the same on every run.
fn below(rng: &mut Rng, n: u64) -> u64 {
    ((rng.uniform() * n as f64) as u64).min(n - 1)
}

/// One writer: uploads, fits, renames and deletes (of its own logs and models only, so its
/// journal alone says what must be there) until the server stops answering.
fn writer(url: String, round: u64, who: u64) -> Journal {
    let client = raw_http::Client::new(&url);
    let mut rng = Rng::new(round * 1000 + who);
    let mut j = Journal::default();
    for k in 0.. {
        let live_logs: Vec<i64> = j
            .logs
            .iter()
            .filter(|(_, d)| **d == Some(false))
            .map(|(id, _)| *id)
            .collect();
        let live_models: Vec<i64> = j
            .models
            .iter()
            .filter(|(_, e)| matches!(e, Expect::Named(_)))
            .map(|(id, _)| *id)
            .collect();
        let choice = match (live_logs.is_empty(), live_models.is_empty()) {
            (true, _) => 0,
            (false, true) => below(&mut rng, 2),
            (false, false) => below(&mut rng, 6),
        };
        let pick = |rng: &mut Rng, ids: &[i64]| ids[below(rng, ids.len() as u64) as usize];
        let ok = match choice {
            0 => {
                let name = format!("r{round}-w{who}-{k}.csv");
                let csv = height_log_csv(round * 100_000 + who * 1000 + k);
                match client.request(
                    "POST",
                    &format!("/api/logs?name={name}"),
                    "text/csv",
                    csv.as_bytes(),
                ) {
                    Some((201, body)) => {
                        j.logs
                            .insert(body["id"].as_i64().expect("log id"), Some(false));
                        true
                    }
                    Some((status, body)) => panic!("upload answered {status}: {body}"),
                    None => false,
                }
            }
            1 => {
                let log = pick(&mut rng, &live_logs);
                let body = json!({"log_id": log, "input": "h_ref", "output": "h", "poles": 2, "zeros": 0, "name": format!("m{round}-{who}-{k}")});
                match client.request(
                    "POST",
                    "/api/fits/tf",
                    "application/json",
                    body.to_string().as_bytes(),
                ) {
                    Some((201, body)) => {
                        for m in body["models"].as_array().expect("models") {
                            let name = m["name"].as_str().expect("name").to_string();
                            j.models
                                .insert(m["id"].as_i64().expect("id"), Expect::Named(vec![name]));
                        }
                        true
                    }
                    Some((status, body)) => panic!("fit answered {status}: {body}"),
                    None => false,
                }
            }
            2 | 3 => {
                let id = pick(&mut rng, &live_models);
                let Expect::Named(names) = j.models[&id].clone() else {
                    unreachable!()
                };
                let new = format!("renamed {round}-{who}-{k}");
                let patch = json!({"name": new}).to_string();
                match client.request(
                    "PATCH",
                    &format!("/api/models/{id}"),
                    "application/json",
                    patch.as_bytes(),
                ) {
                    Some((200, _)) => {
                        j.models.insert(id, Expect::Named(vec![new]));
                        true
                    }
                    Some((status, body)) => panic!("rename answered {status}: {body}"),
                    None => {
                        j.models
                            .insert(id, Expect::Named(vec![names[0].clone(), new]));
                        false
                    }
                }
            }
            4 => {
                let id = pick(&mut rng, &live_models);
                let Expect::Named(names) = j.models[&id].clone() else {
                    unreachable!()
                };
                match client.request(
                    "DELETE",
                    &format!("/api/models/{id}"),
                    "application/json",
                    b"",
                ) {
                    Some((204, _)) => {
                        j.models.insert(id, Expect::Absent);
                        true
                    }
                    Some((status, body)) => panic!("delete answered {status}: {body}"),
                    None => {
                        j.models
                            .insert(id, Expect::PresentOrAbsent(names[0].clone()));
                        false
                    }
                }
            }
            _ => {
                let id = pick(&mut rng, &live_logs);
                match client.request(
                    "DELETE",
                    &format!("/api/logs/{id}"),
                    "application/json",
                    b"",
                ) {
                    Some((204, _)) => {
                        j.logs.insert(id, Some(true));
                        true
                    }
                    Some((status, body)) => panic!("log delete answered {status}: {body}"),
                    None => {
                        j.logs.insert(id, None);
                        false
                    }
                }
            }
        };
        if !ok {
            break;
        }
        j.writes += 1;
    }
    j
}

/// Every listed row of `path`'s `key` (all pages), by id.
fn all_rows(client: &raw_http::Client, path: &str, key: &str) -> BTreeMap<i64, Value> {
    let mut rows = BTreeMap::new();
    let mut cursor: Option<String> = None;
    loop {
        let page = match &cursor {
            None => client.get_json(&format!("{path}?limit=1000")),
            Some(c) => client.get_json(&format!("{path}?limit=1000&cursor={c}")),
        };
        for row in page[key].as_array().expect("list") {
            rows.insert(row["id"].as_i64().expect("id"), row.clone());
        }
        match page["next"].as_str() {
            Some(next) => cursor = Some(next.to_string()),
            None => match &page["next"] {
                Value::Number(n) => cursor = Some(n.to_string()),
                _ => return rows,
            },
        }
    }
}

/// After a kill: the restarted server shows every acknowledged write, and every row it shows
/// reads back whole.
fn check_journals(db: &Path, journals: &[Journal]) {
    check_consistent(db);
    let (mut child, url) = start_binary(db);
    let client = raw_http::Client::new(&url);
    let logs = all_rows(&client, "/api/logs", "logs");
    let models = all_rows(&client, "/api/models", "models");
    for j in journals {
        for (id, deleted) in &j.logs {
            match deleted {
                Some(false) => assert!(logs.contains_key(id), "acknowledged log {id} lost"),
                Some(true) => assert!(
                    !logs.contains_key(id),
                    "acknowledged delete of log {id} undone"
                ),
                None => {}
            }
        }
        for (id, expect) in &j.models {
            let got = models.get(id).and_then(|m| m["name"].as_str());
            match (expect, got) {
                (Expect::Named(names), Some(name)) => assert!(
                    names.iter().any(|n| n == name),
                    "model {id} is {name:?}, expected one of {names:?}"
                ),
                (Expect::Named(names), None) => panic!("acknowledged model {id} ({names:?}) lost"),
                (Expect::Absent, got) => {
                    assert!(got.is_none(), "acknowledged delete of model {id} undone")
                }
                (Expect::PresentOrAbsent(name), Some(got)) => assert_eq!(got, name, "model {id}"),
                (Expect::PresentOrAbsent(_), None) => {}
            }
        }
    }
    // Nothing half there: each model reads back with its model and result, each log with its
    // data.
    for id in models.keys() {
        let m = client.get_json(&format!("/api/models/{id}"));
        assert!(
            m["tf"]["den"].is_array() && m["result"].is_object(),
            "model {id}: {m}"
        );
    }
    for id in logs.keys() {
        let l = client.get_json(&format!("/api/logs/{id}"));
        assert!(
            l["samples"].as_u64().is_some_and(|n| n > 0),
            "log {id}: {l}"
        );
    }
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
}

/// Kills the server at random moments of mixed writes, `QUADID_KILL_ROUNDS` times (default 6;
/// `scripts/kill_loop.sh` runs many more), checking after each.
#[test]
fn kills_at_random_moments_of_mixed_writes_lose_no_acknowledged_write() {
    let rounds: u64 = std::env::var("QUADID_KILL_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(6);
    let dir = tempfile::tempdir().expect("temp dir");
    let db = dir.path().join("quadid.db");
    let mut when = Rng::new(7);
    let mut total = 0;
    for round in 1..=rounds {
        let (mut child, url) = start_binary(&db);
        let writers: Vec<_> = (0..3)
            .map(|who| {
                let url = url.clone();
                std::thread::spawn(move || writer(url, round, who))
            })
            .collect();
        let delay = Duration::from_millis(150 + below(&mut when, 1500));
        std::thread::sleep(delay);
        child.kill().expect("SIGKILL");
        child.wait().expect("reaped");
        let journals: Vec<Journal> = writers
            .into_iter()
            .map(|w| w.join().expect("writer"))
            .collect();
        let writes: usize = journals.iter().map(|j| j.writes).sum();
        eprintln!("round {round}: killed after {delay:?}, {writes} acknowledged writes");
        total += writes;
        check_journals(&db, &journals);
    }
    assert!(total > 0, "the writers were answered at all");
}

/// Plain blocking HTTP/1.1 over std's TcpStream, so the kill test needs no async client and
/// can stop a body half way.
mod raw_http {
    use serde_json::Value;
    use std::io::{Read, Write};
    use std::net::TcpStream;
    use std::thread::JoinHandle;

    pub struct Client {
        host: String,
    }

    impl Client {
        pub fn new(url: &str) -> Self {
            Self {
                host: url
                    .trim_start_matches("http://")
                    .trim_end_matches('/')
                    .to_string(),
            }
        }

        fn send(host: &str, head: &str, body: &[u8]) -> std::io::Result<String> {
            let mut s = TcpStream::connect(host)?;
            s.write_all(head.as_bytes())?;
            s.write_all(body)?;
            let mut out = String::new();
            s.read_to_string(&mut out)?;
            Ok(out)
        }

        fn head(&self, method: &str, path: &str, len: usize) -> String {
            format!("{method} {path} HTTP/1.1\r\nHost: {}\r\nContent-Type: text/csv\r\nContent-Length: {len}\r\nConnection: close\r\n\r\n", self.host)
        }

        /// POSTs CSV and returns the status code.
        pub fn post_csv(&self, path: &str, csv: &str) -> u16 {
            let reply = Self::send(
                &self.host,
                &self.head("POST", path, csv.len()),
                csv.as_bytes(),
            )
            .expect("post");
            reply
                .split_whitespace()
                .nth(1)
                .and_then(|s| s.parse().ok())
                .expect("status line")
        }

        pub fn post_csv_in_background(
            &self,
            path: &str,
            csv: String,
        ) -> JoinHandle<std::io::Result<String>> {
            let (host, head) = (self.host.clone(), self.head("POST", path, csv.len()));
            std::thread::spawn(move || Self::send(&host, &head, csv.as_bytes()))
        }

        /// Sends the head and half the body, and leaves the connection open.
        pub fn start_raw_upload(&self, path: &str, csv: &str) -> TcpStream {
            let mut s = TcpStream::connect(&self.host).expect("connect");
            s.write_all(self.head("POST", path, csv.len()).as_bytes())
                .expect("head");
            s.write_all(&csv.as_bytes()[..csv.len() / 2])
                .expect("half the body");
            s
        }

        /// Sends one request; its status and JSON body (Null when empty), or `None` when no
        /// whole answer came (the server died).
        pub fn request(
            &self,
            method: &str,
            path: &str,
            content_type: &str,
            body: &[u8],
        ) -> Option<(u16, Value)> {
            let head = format!(
                "{method} {path} HTTP/1.1\r\nHost: {}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
                self.host,
                body.len()
            );
            let reply = Self::send(&self.host, &head, body).ok()?;
            let (head, body) = reply.split_once("\r\n\r\n")?;
            let status = head.split_whitespace().nth(1)?.parse().ok()?;
            let declared: usize = head
                .lines()
                .find_map(|l| {
                    let (k, v) = l.split_once(':')?;
                    k.eq_ignore_ascii_case("content-length")
                        .then(|| v.trim().parse().ok())?
                })
                .unwrap_or(0);
            if body.len() < declared {
                return None;
            }
            let json = match body.is_empty() {
                true => Value::Null,
                false => serde_json::from_str(body).ok()?,
            };
            Some((status, json))
        }

        pub fn get_json(&self, path: &str) -> Value {
            let head = format!(
                "GET {path} HTTP/1.1\r\nHost: {}\r\nConnection: close\r\n\r\n",
                self.host
            );
            let reply = Self::send(&self.host, &head, b"").expect("get");
            let body = reply.split_once("\r\n\r\n").map(|(_, b)| b).unwrap_or("");
            serde_json::from_str(body).unwrap_or_else(|e| panic!("{e}: {reply}"))
        }
    }
}
