//! Hostile connections against the real server on 127.0.0.1:0: bodies declared huge or sent
//! slowly, headers never finished, idle connections, too many connections, a foreign Host
//! (DNS rebinding) and writes from other origins. Each is cut or refused in the error shape,
//! and the server keeps answering.
#![cfg(feature = "server")]

mod common;

use common::{spawn_app, spawn_app_with, TestApp};
use quadid::http::Config;
use serde_json::json;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// Long enough for any answer on a loaded machine; a test that reaches it has hung.
const PATIENCE: Duration = Duration::from_secs(10);

/// Writes `request` on a fresh connection and reads until the server closes it (or answers
/// with a complete response when `Connection: close` was asked).
async fn exchange(app: &TestApp, request: &[u8]) -> String {
    let mut stream = TcpStream::connect(app.addr).await.expect("connect");
    stream.write_all(request).await.expect("write");
    read_to_close(&mut stream).await
}

async fn read_to_close(stream: &mut TcpStream) -> String {
    let mut out = Vec::new();
    let read = tokio::time::timeout(PATIENCE, stream.read_to_end(&mut out)).await;
    assert!(read.is_ok(), "the server neither answered nor closed");
    String::from_utf8_lossy(&out).into_owned()
}

fn short_timeouts() -> Config {
    Config {
        header_timeout: Duration::from_millis(300),
        body_timeout: Duration::from_millis(300),
        ..Config::default()
    }
}

#[tokio::test]
async fn a_body_declared_over_the_limit_is_413_before_any_of_it_is_sent() {
    let app = spawn_app().await;
    let request = "POST /api/logs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: text/csv\r\n\
                   Content-Length: 10737418240\r\n\r\n";
    let answer = exchange(&app, request.as_bytes()).await;
    assert!(answer.starts_with("HTTP/1.1 413"), "{answer}");
    assert!(answer.contains("payload_too_large"), "{answer}");
    assert_eq!(app.count("logs").await, 0);
}

/// A body sent in chunks with no declared length: read frame by frame and hashed as it
/// arrives, its SHA-256 that of the whole file; one that passes the limit in its chunks is
/// 413, and nothing of it is stored.
#[tokio::test]
async fn a_chunked_body_is_hashed_as_it_arrives_and_one_over_the_limit_is_413() {
    use sha2::{Digest, Sha256};
    let limit = 32 * 1024;
    let app = spawn_app_with(Config {
        body_limit: limit,
        ..Config::default()
    })
    .await;
    let chunked = |body: &[u8]| {
        let mut request = b"POST /api/logs?name=chunked.csv HTTP/1.1\r\nHost: 127.0.0.1\r\n\
            Content-Type: text/csv\r\nTransfer-Encoding: chunked\r\nConnection: close\r\n\r\n"
            .to_vec();
        for piece in body.chunks(1000) {
            request.extend_from_slice(format!("{:x}\r\n", piece.len()).as_bytes());
            request.extend_from_slice(piece);
            request.extend_from_slice(b"\r\n");
        }
        request.extend_from_slice(b"0\r\n\r\n");
        request
    };
    let csv = common::height_log_csv(3);
    assert!(csv.len() < limit && csv.len() > 3000, "{} bytes", csv.len());
    let answer = exchange(&app, &chunked(csv.as_bytes())).await;
    assert!(answer.starts_with("HTTP/1.1 201"), "{answer}");
    let body = &answer[answer.find("\r\n\r\n").expect("a body") + 4..];
    let log: serde_json::Value = serde_json::from_str(body).expect("json");
    let sha: String = Sha256::digest(csv.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(log["sha256"], sha.as_str());

    let big = csv.repeat(limit / csv.len() + 1);
    let answer = exchange(&app, &chunked(big.as_bytes())).await;
    assert!(answer.starts_with("HTTP/1.1 413"), "{answer}");
    assert!(answer.contains("payload_too_large"), "{answer}");
    assert_eq!(app.count("logs").await, 1);
}

#[tokio::test]
async fn a_body_that_trickles_in_is_cut_with_a_408() {
    let app = spawn_app_with(short_timeouts()).await;
    let mut stream = TcpStream::connect(app.addr).await.expect("connect");
    let head = "POST /api/logs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: text/csv\r\n\
                Content-Length: 100\r\n\r\nt,h\n";
    stream.write_all(head.as_bytes()).await.expect("write");
    // One more byte now and then, never the whole body.
    for _ in 0..3 {
        tokio::time::sleep(Duration::from_millis(150)).await;
        if stream.write_all(b"0").await.is_err() {
            break;
        }
    }
    let answer = read_to_close(&mut stream).await;
    assert!(answer.starts_with("HTTP/1.1 408"), "{answer}");
    assert!(answer.contains("request_timeout"), "{answer}");
    assert_eq!(app.count("logs").await, 0);
}

#[tokio::test]
async fn half_sent_headers_and_idle_connections_are_closed() {
    let app = spawn_app_with(short_timeouts()).await;
    let half = exchange(&app, b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Wait:").await;
    assert!(!half.contains("200 OK"), "{half}");
    // A kept-alive connection is answered, then closed once it idles past the timeout.
    let mut stream = TcpStream::connect(app.addr).await.expect("connect");
    let get = b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
    stream.write_all(get).await.expect("write");
    let answer = read_to_close(&mut stream).await;
    assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
    assert_eq!(app.get("/healthz").await.status(), 200);
}

#[tokio::test]
async fn connections_past_the_limit_get_a_503_and_are_closed() {
    let app = spawn_app_with(Config {
        max_connections: 2,
        ..Config::default()
    })
    .await;
    let mut held = Vec::new();
    for _ in 0..2 {
        let mut s = TcpStream::connect(app.addr).await.expect("connect");
        // A request answered proves the connection was accepted and holds its place.
        s.write_all(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            .await
            .expect("write");
        let mut buf = [0u8; 512];
        let n = tokio::time::timeout(PATIENCE, s.read(&mut buf))
            .await
            .expect("answered")
            .expect("read");
        assert!(String::from_utf8_lossy(&buf[..n]).starts_with("HTTP/1.1 200"));
        held.push(s);
    }
    let answer = exchange(&app, b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").await;
    assert!(answer.starts_with("HTTP/1.1 503"), "{answer}");
    assert!(answer.contains("too_many_connections"), "{answer}");
    drop(held);
    // Once they are gone there is room again.
    let mut ok = false;
    for _ in 0..50 {
        let answer = exchange(
            &app,
            b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n",
        )
        .await;
        if answer.starts_with("HTTP/1.1 200") {
            ok = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(ok, "the freed connections were not counted back");
}

#[tokio::test]
async fn a_foreign_host_on_loopback_is_refused_and_listed_ones_are_served() {
    let app = spawn_app().await;
    let ask =
        |host: &str| format!("GET /api/logs HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n");
    let answer = exchange(&app, ask("rebound.example:8080").as_bytes()).await;
    assert!(answer.starts_with("HTTP/1.1 403"), "{answer}");
    assert!(answer.contains("host_not_allowed"), "{answer}");
    for host in ["localhost:8080", "127.0.0.1", "LOCALHOST"] {
        let answer = exchange(&app, ask(host).as_bytes()).await;
        assert!(answer.starts_with("HTTP/1.1 200"), "{host}: {answer}");
    }
    let listed = spawn_app_with(Config {
        allowed_hosts: Some(vec!["quadid.lab".into()]),
        ..Config::default()
    })
    .await;
    let answer = exchange(&listed, ask("quadid.lab:8080").as_bytes()).await;
    assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
}

#[tokio::test]
async fn cors_answers_only_the_named_origins_and_is_off_by_default() {
    let lab = "http://lab.example:3000";
    let preflight = |app: &TestApp, origin: &str| {
        app.client
            .request(reqwest::Method::OPTIONS, app.url("/api/models/theory"))
            .header("Origin", origin)
            .header("Access-Control-Request-Method", "POST")
            .header(
                "Access-Control-Request-Headers",
                "authorization, content-type",
            )
            .send()
    };
    let allow = |r: &reqwest::Response| {
        r.headers()
            .get("access-control-allow-origin")
            .map(|v| v.to_str().expect("text").to_string())
    };
    // Off by default: no page is told it may read.
    let app = spawn_app().await;
    let r = app
        .client
        .get(app.url("/api/models"))
        .header("Origin", lab)
        .send()
        .await;
    assert_eq!(allow(&r.expect("get")), None);
    assert_eq!(allow(&preflight(&app, lab).await.expect("preflight")), None);
    app.stop().await;

    let app = spawn_app_with(Config {
        cors_origins: vec![lab.into()],
        token: Some("s3cret".into()),
        ..Config::default()
    })
    .await;
    // The preflight carries no token and is answered; the methods and headers are granted.
    let r = preflight(&app, lab).await.expect("preflight");
    assert!(r.status().is_success(), "{}", r.status());
    assert_eq!(allow(&r).as_deref(), Some(lab));
    let methods = r.headers()["access-control-allow-methods"]
        .to_str()
        .expect("text")
        .to_string();
    assert!(
        methods.contains("POST") && methods.contains("DELETE"),
        "{methods}"
    );
    let headers = r.headers()["access-control-allow-headers"]
        .to_str()
        .expect("text")
        .to_ascii_lowercase();
    assert!(headers.contains("authorization"), "{headers}");
    // The named origin writes with the token (not without) and reads the answer.
    let theory = json!({"kind": "height", "mass": 0.42, "kp": 1.0, "kd": 1.3});
    let write = |origin: &str, token: Option<&str>| {
        let mut rb = app
            .client
            .post(app.url("/api/models/theory"))
            .header("Origin", origin)
            .header("Sec-Fetch-Site", "cross-site")
            .json(&theory);
        if let Some(t) = token {
            rb = rb.bearer_auth(t);
        }
        rb.send()
    };
    let r = write(lab, Some("s3cret")).await.expect("post");
    assert_eq!(r.status(), 201);
    assert_eq!(allow(&r).as_deref(), Some(lab));
    assert_eq!(write(lab, None).await.expect("post").status(), 401);
    // Any other origin is neither answered nor let write.
    let other = "http://evil.example";
    assert_eq!(
        allow(&preflight(&app, other).await.expect("preflight")),
        None
    );
    let r = write(other, Some("s3cret")).await.expect("post");
    assert_eq!(r.status(), 403);
    assert_eq!(allow(&r), None);
    assert_eq!(app.count("models").await, 1);
}

#[tokio::test]
async fn writes_from_another_origin_are_refused_and_same_origin_ones_pass() {
    let app = spawn_app().await;
    let theory = json!({"kind": "height", "mass": 0.42, "kp": 1.0, "kd": 1.3});
    let post = |origin: Option<&str>, site: Option<&str>| {
        let mut rb = app.client.post(app.url("/api/models/theory")).json(&theory);
        if let Some(o) = origin {
            rb = rb.header("Origin", o);
        }
        if let Some(s) = site {
            rb = rb.header("Sec-Fetch-Site", s);
        }
        rb.send()
    };
    for (origin, site) in [
        (Some("http://evil.example"), Some("cross-site")),
        (Some("null"), None),
        (None, Some("cross-site")),
        (Some("http://localhost:1"), Some("same-site")),
    ] {
        let (status, code, message) =
            common::error_of(post(origin, site).await.expect("post")).await;
        assert_eq!((status, code.as_str()), (403, "cross_origin"), "{message}");
    }
    // A form upload from another page is refused too, and nothing is stored.
    let part =
        reqwest::multipart::Part::bytes(common::height_log_csv(1).into_bytes()).file_name("k.csv");
    let r = app
        .client
        .post(app.url("/api/logs"))
        .header("Origin", "http://evil.example")
        .multipart(reqwest::multipart::Form::new().part("file", part))
        .send()
        .await
        .expect("upload");
    assert_eq!(r.status(), 403);
    assert_eq!((app.count("logs").await, app.count("models").await), (0, 0));
    // The server's own pages and clients without an Origin write as before.
    let own = format!("http://{}", app.addr);
    let r = post(Some(&own), Some("same-origin")).await.expect("post");
    assert_eq!(r.status(), 201);
    assert_eq!(post(None, None).await.expect("post").status(), 201);
    // Reads are not writes: a page may still link to the service.
    let r = app
        .client
        .get(app.url("/api/models"))
        .header("Origin", "http://evil.example")
        .send()
        .await
        .expect("get");
    assert_eq!(r.status(), 200);
}
