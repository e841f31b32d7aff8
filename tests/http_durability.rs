//! What outlives the process: a restart on the same database keeps everything, and a process
//! killed in the middle of uploads leaves a consistent SQLite file with no partial log.
#![cfg(feature = "server")]

mod common;

use common::{height_log_csv, spawn_app, spawn_in};
use quadid::http::Config;
use serde_json::{json, Value};
use sha2::{Digest, Sha256};
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, Command, Stdio};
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

/// The built binary serving `db` on a port it picks; returns the child and its base URL.
fn start_binary(db: &Path) -> (Child, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_quadid"))
        .args(["serve", "--addr", "127.0.0.1:0", "--db"])
        .arg(db)
        .env("RUST_LOG", "quadid=info")
        .env_remove("QUADID_TOKEN")
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn quadid serve");
    let stderr = child.stderr.take().expect("stderr");
    let mut lines = BufReader::new(stderr).lines();
    let mut seen = Vec::new();
    let url = loop {
        let Some(Ok(line)) = lines.next() else {
            panic!("the server stopped before it listened: {seen:#?}");
        };
        seen.push(line.clone());
        if let Some(at) = line.find("http://") {
            let rest = &line[at..];
            break rest.split_whitespace().next().expect("url").to_string();
        }
    };
    // Keep draining the log so the server never blocks on a full pipe.
    std::thread::spawn(move || lines.for_each(drop));
    (child, url)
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
