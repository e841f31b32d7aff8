//! A soak run of the built server on loopback: mixed traffic (uploads, fits, reads, simulations)
//! with the hostile probes mixed in (oversized grids, a header of 100 000 columns, a body sent
//! a byte at a time, idle connections, a declared 10 GiB body), while a monitor asks /healthz
//! every 100 ms and reads the process's memory and open files from /proc. The first quarter is
//! ordinary traffic alone, and its end the baseline; the probes run from then on.
//!
//! `QUADID_SOAK_SECS` sets the length (default 20 s here; `scripts/soak.sh` runs 10 minutes on
//! a release build) and `QUADID_SOAK_HEALTH_MS` the slowest /healthz answer allowed (default
//! 1 000 ms for a debug build sharing 2 cores with the test's own clients; the script asks
//! 50 ms of the release build). Checked: /healthz answered throughout within that bound; the
//! resident memory after the run within 1.5× (plus 16 MiB) of the baseline, beside what the
//! caches may hold (their budgets, read from the same variables as the server's); the open
//! files back to the baseline (give or take 4) once the probes' connections are cut; and every
//! acknowledged upload and model there at the end. Linux only (/proc).
#![cfg(all(feature = "server", target_os = "linux"))]

mod common;

use common::{height_log_csv, start_binary_with};
use serde_json::{json, Value};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

fn env_number(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(default)
}

/// Resident memory (KiB) and open file descriptors of a process.
fn rss_and_fds(pid: u32) -> (u64, usize) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("status");
    let rss = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .expect("VmRSS");
    let fds = std::fs::read_dir(format!("/proc/{pid}/fd"))
        .expect("fd")
        .count();
    (rss, fds)
}

/// What the traffic was answered, for the final check.
#[derive(Default)]
struct Acknowledged {
    logs: Vec<i64>,
    models: Vec<i64>,
}

/// One client's loop of ordinary work until `stop`.
async fn ordinary(
    client: reqwest::Client,
    base: String,
    who: u64,
    stop: Arc<AtomicBool>,
    acked: Arc<Mutex<Acknowledged>>,
    requests: Arc<AtomicU64>,
) {
    let mut k = 0u64;
    while !stop.load(Ordering::Relaxed) {
        k += 1;
        let csv = height_log_csv(1_000_000 * (who + 1) + k);
        let r = client
            .post(format!("{base}/api/logs?name=soak-{who}-{k}.csv"))
            .header("content-type", "text/csv")
            .body(csv)
            .send()
            .await
            .expect("the server answers an upload");
        assert_eq!(r.status(), 201, "upload");
        let log = r.json::<Value>().await.expect("json")["id"]
            .as_i64()
            .expect("id");
        acked.lock().expect("lock").logs.push(log);
        let fit = json!({"log_id": log, "input": "h_ref", "output": "h", "poles": 2, "zeros": 0});
        let r = client
            .post(format!("{base}/api/fits/tf"))
            .json(&fit)
            .send()
            .await
            .expect("the server answers a fit");
        assert_eq!(r.status(), 201, "fit");
        let body: Value = r.json().await.expect("json");
        let model = body["models"][0]["id"].as_i64().expect("model id");
        acked.lock().expect("lock").models.push(model);
        for path in [
            format!("/api/models/{model}"),
            format!("/api/models/{model}/bode?n=200"),
            format!("/api/models/{model}/step?t_end=10&dt=0.01"),
            "/api/models?limit=20".to_string(),
            format!("/models/{model}"),
        ] {
            let r = client
                .get(format!("{base}{path}"))
                .send()
                .await
                .expect("a read");
            assert_eq!(r.status(), 200, "{path}");
            r.bytes().await.expect("body");
        }
        requests.fetch_add(8, Ordering::Relaxed);
    }
}

/// One round of the hostile probes; each must be refused, none may hurt the others.
async fn probes(client: &reqwest::Client, host: &str, base: &str, model: i64, round: u64) {
    let r = client
        .get(format!("{base}/api/models/{model}/bode?n=1000000000000"))
        .send()
        .await
        .expect("answered");
    assert_eq!(r.status(), 400, "a trillion-point Bode grid");
    let header: Vec<String> = (0..100_000).map(|i| format!("c{i}")).collect();
    let r = client
        .post(format!("{base}/api/logs?name=wide-{round}.csv"))
        .header("content-type", "text/csv")
        .body(format!("t,{}\n", header.join(",")))
        .send()
        .await
        .expect("answered");
    assert_eq!(r.status(), 400, "100 000 columns");
    // A declared 10 GiB body is refused on its Content-Length.
    let at = host.to_string();
    tokio::task::spawn_blocking(move || declared_ten_gib(&at))
        .await
        .expect("the probe ran");
    raw_probes(host.to_string());
}

fn declared_ten_gib(host: &str) {
    let mut s = TcpStream::connect(host).expect("connect");
    write!(
        s,
        "POST /api/logs HTTP/1.1\r\nHost: {host}\r\nContent-Type: text/csv\r\nContent-Length: 10737418240\r\n\r\n"
    )
    .expect("head");
    let mut reply = [0u8; 12];
    s.read_exact(&mut reply).expect("an answer");
    assert_eq!(&reply[9..12], b"413", "10 GiB declared");
}

/// A body a byte at a time and idle connections, left for the server to cut.
fn raw_probes(host: String) {
    std::thread::spawn(move || {
        let mut idle: Vec<TcpStream> = (0..20)
            .filter_map(|_| TcpStream::connect(&host).ok())
            .collect();
        if let Ok(mut slow) = TcpStream::connect(&host) {
            let _ = write!(
                slow,
                "POST /api/logs HTTP/1.1\r\nHost: {host}\r\nContent-Type: text/csv\r\nContent-Length: 100000\r\n\r\n"
            );
            for _ in 0..30 {
                if slow.write_all(b"1").is_err() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(200));
            }
        }
        idle.clear();
    });
}

#[test]
fn a_soak_of_mixed_and_hostile_traffic_keeps_the_server_responsive_and_flat() {
    let secs = env_number("QUADID_SOAK_SECS", 20);
    let health_ms = env_number("QUADID_SOAK_HEALTH_MS", 1000);
    let dir = tempfile::tempdir().expect("temp dir");
    let db = dir.path().join("soak.db");
    let (child, base) = start_binary_with(
        &db,
        &[("QUADID_HEADER_TIMEOUT", "2"), ("QUADID_BODY_TIMEOUT", "3")],
    );
    let pid = child.id();
    let _server = KillOnDrop(Some(child));
    let host = base
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_string();
    let stop = Arc::new(AtomicBool::new(false));
    let acked = Arc::new(Mutex::new(Acknowledged::default()));
    let requests = Arc::new(AtomicU64::new(0));

    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    let clients: Vec<_> = (0..4)
        .map(|who| {
            runtime.spawn(ordinary(
                reqwest::Client::new(),
                base.clone(),
                who,
                stop.clone(),
                acked.clone(),
                requests.clone(),
            ))
        })
        .collect();

    // The probes' client, used every 2 s: it drops idle connections after 1 s, before the
    // server's 2 s keep-alive cuts them under a request it is sending.
    let monitor = runtime.block_on(async {
        reqwest::Client::builder()
            .pool_idle_timeout(Duration::from_secs(1))
            .build()
            .expect("client")
    });
    // /healthz is asked from a runtime of its own on this thread, so that what it measures is
    // the server's answer, not the wait for the clients' busy runtime to poll its connection.
    let health_runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    // Like the probes' client it drops idle connections after 1 s: the checks at the end come
    // after the wait for the probes' connections to be cut, long enough for the server's 2 s
    // keep-alive to cut this one under the next request.
    let health = health_runtime.block_on(async {
        reqwest::Client::builder()
            .pool_idle_timeout(Duration::from_secs(1))
            .build()
            .expect("client")
    });
    let get = |path: String| {
        let health = health.clone();
        let url = format!("{base}{path}");
        health_runtime.block_on(async move {
            health
                .get(url)
                .timeout(Duration::from_secs(10))
                .send()
                .await
                .expect("answered")
                .status()
        })
    };
    let theory = json!({"kind": "height", "mass": 0.42, "kp": 1.0, "kd": 1.3});
    let model: Value = runtime.block_on(async {
        let r = monitor
            .post(format!("{base}/api/models/theory"))
            .json(&theory)
            .send()
            .await;
        r.expect("answered").json().await.expect("json")
    });
    let model = model["id"].as_i64().expect("id");
    let start = Instant::now();
    let run = Duration::from_secs(secs);
    let mut worst = Duration::ZERO;
    let mut latencies = Vec::new();
    let mut warm = None;
    let mut timeline: Vec<(usize, u64)> = Vec::new();
    let mut probe_rounds = 0;
    let mut next_probe = Instant::now();
    while start.elapsed() < run {
        let asked = Instant::now();
        assert_eq!(get("/healthz".into()), 200, "/healthz answers throughout");
        let took = asked.elapsed();
        latencies.push(took);
        worst = worst.max(took);
        // The warm-up is ordinary traffic alone: its end is the baseline, with the database
        // pool and the clients' connections open and no probe's yet.
        if warm.is_none() && start.elapsed() >= run / 4 {
            warm = Some(rss_and_fds(pid));
        }
        // The resident memory at every tick, summed up by tenths of the run (below) to tell
        // growth that levels off (caches filling) from growth that goes on; one reading alone
        // may fall on an upload or a fit in flight.
        let tenth = (start.elapsed().as_secs_f64() * 10.0 / run.as_secs_f64()) as usize;
        timeline.push((tenth.min(9), rss_and_fds(pid).0 / 1024));
        if warm.is_some() && Instant::now() >= next_probe {
            runtime.block_on(probes(&monitor, &host, &base, model, probe_rounds));
            probe_rounds += 1;
            next_probe = Instant::now() + Duration::from_secs(2);
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    stop.store(true, Ordering::Relaxed);
    for c in clients {
        runtime
            .block_on(c)
            .expect("a client's work was answered as expected");
    }
    let (rss_end, _) = rss_and_fds(pid);
    // The probes' connections are cut by the header and body timeouts (2 and 3 s).
    let cut_by = Instant::now() + Duration::from_secs(15);
    let (rss_warm, fds_warm) = warm.expect("a reading after the warm-up");
    let mut fds_end = rss_and_fds(pid).1;
    while fds_end > fds_warm + 4 && Instant::now() < cut_by {
        std::thread::sleep(Duration::from_millis(250));
        fds_end = rss_and_fds(pid).1;
    }
    latencies.sort();
    let p99 = latencies[(latencies.len() * 99 / 100).min(latencies.len() - 1)];
    println!(
        "soak {secs} s: {} requests, {probe_rounds} probe rounds; /healthz p99 {p99:?}, max {worst:?}; \
         RSS {rss_warm} KiB after the warm-up, {rss_end} KiB at the end; open files {fds_warm} -> {fds_end}",
        requests.load(Ordering::Relaxed)
    );
    let tenths: Vec<String> = (0..10)
        .map(|k| {
            let mut mib: Vec<u64> = timeline
                .iter()
                .filter(|(t, _)| *t == k)
                .map(|(_, m)| *m)
                .collect();
            mib.sort_unstable();
            match (mib.get(mib.len() / 2), mib.last()) {
                (Some(median), Some(max)) => format!("{median} ({max})"),
                _ => "-".into(),
            }
        })
        .collect();
    println!(
        "soak RSS by tenths of the run, median (max) MiB: {}",
        tenths.join(", ")
    );
    assert!(
        worst <= Duration::from_millis(health_ms),
        "/healthz took {worst:?} (bound {health_ms} ms)"
    );
    // The caches fill up to their budgets by design (the parsed logs' in saw teeth: full, it
    // is emptied), so the bound allows them on top of the baseline's half.
    let caches_kib =
        (env_number("QUADID_LOG_CACHE_MB", 64) + env_number("QUADID_MODEL_CACHE_MB", 32)) * 1024;
    assert!(
        rss_end <= rss_warm * 3 / 2 + 16 * 1024 + caches_kib,
        "memory grew: {rss_warm} -> {rss_end} KiB (caches {caches_kib} KiB)"
    );
    assert!(
        fds_end <= fds_warm + 4,
        "open files grew: {fds_warm} -> {fds_end}"
    );
    // Nothing acknowledged is lost.
    let acked = acked.lock().expect("lock");
    assert!(!acked.models.is_empty(), "the traffic did some work");
    for id in &acked.logs {
        assert_eq!(get(format!("/api/logs/{id}")), 200, "log {id}");
    }
    for id in &acked.models {
        assert_eq!(get(format!("/api/models/{id}")), 200, "model {id}");
    }
}

/// Stops the server however the test ends.
struct KillOnDrop(Option<std::process::Child>);
impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if let Some(mut child) = self.0.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}
