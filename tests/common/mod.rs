//! The HTTP test harness: the real server on 127.0.0.1:0 with a fresh database of its own, a
//! client, and synthetic flight logs made with quadid's own simulator.
//!
//! The engine: SQLite (a file in a temporary folder) by default; with
//! `QUADID_TEST_ENGINE=postgres` every test gets a fresh database created on the PostgreSQL
//! server that `QUADID_TEST_POSTGRES` names (an admin URL such as
//! `postgres://postgres@127.0.0.1:5432/postgres`; `.ci/run` starts one and runs the HTTP tests
//! both ways). Tests that compare the engines use [`spawn_on`], which says the PostgreSQL half
//! is skipped when `QUADID_TEST_POSTGRES` is not set.
#![allow(dead_code)]

use quadid::http::{serve, AppState, Config};
use quadid::model::TransferFunction;
use quadid::simulate::{forced_response, time_grid};
use quadid::store::Db;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use tempfile::TempDir;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

/// The database engines the service runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    Sqlite,
    Postgres,
}

/// The engine of this test run: `QUADID_TEST_ENGINE=postgres`, else SQLite.
pub fn suite_engine() -> Engine {
    match std::env::var("QUADID_TEST_ENGINE").as_deref() {
        Ok("postgres") | Ok("postgresql") => Engine::Postgres,
        _ => Engine::Sqlite,
    }
}

/// The PostgreSQL admin URL the tests create their databases with, if any.
pub fn postgres_admin_url() -> Option<String> {
    std::env::var("QUADID_TEST_POSTGRES")
        .ok()
        .filter(|u| !u.trim().is_empty())
}

/// A database a server can be started on (again): its URL and the folder it lives in.
pub struct TestDb {
    pub url: String,
    pub dir: TempDir,
}

/// A fresh, empty database on `engine`; `None` for PostgreSQL when no server is configured.
pub async fn fresh_db(engine: Engine) -> Option<TestDb> {
    let dir = tempfile::tempdir().expect("temp dir");
    let url = match engine {
        Engine::Sqlite => dir.path().join("quadid.db").display().to_string(),
        Engine::Postgres => create_postgres_database(&postgres_admin_url()?).await,
    };
    Some(TestDb { url, dir })
}

/// Creates a database with a unique name on the admin URL's server; returns its URL.
pub async fn create_postgres_database(admin: &str) -> String {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .expect("clock")
        .subsec_nanos();
    let name = format!(
        "quadid_test_{}_{}_{nanos}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    );
    let admin_pool = sqlx::postgres::PgPoolOptions::new()
        .max_connections(1)
        .connect(admin)
        .await
        .expect("connect to QUADID_TEST_POSTGRES");
    // The name is made here of letters, digits and underscores only: safe to splice.
    let sql: &'static str = Box::leak(format!("CREATE DATABASE {name}").into_boxed_str());
    sqlx::query(sql)
        .execute(&admin_pool)
        .await
        .expect("create test database");
    admin_pool.close().await;
    with_database(admin, &name)
}

/// The admin URL with its database name replaced by `name`.
fn with_database(admin: &str, name: &str) -> String {
    let (url, query) = admin.split_once('?').unwrap_or((admin, ""));
    let after_scheme = url.find("://").map(|i| i + 3).unwrap_or(0);
    let base = match url[after_scheme..].find('/') {
        Some(slash) => &url[..after_scheme + slash],
        None => url,
    };
    match query {
        "" => format!("{base}/{name}"),
        q => format!("{base}/{name}?{q}"),
    }
}

/// A running server and what a test needs to talk to it and inspect its database.
pub struct TestApp {
    pub addr: SocketAddr,
    pub client: reqwest::Client,
    pub engine: Engine,
    /// The database behind the server, opened a second time for the test's own checks.
    pub db: Db,
    pub test_db: TestDb,
    stop: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<std::io::Result<()>>>,
}

/// A server with the default configuration and a fresh database.
pub async fn spawn_app() -> TestApp {
    spawn_app_with(Config::default()).await
}

/// A server with `config` and a fresh database on the run's engine.
pub async fn spawn_app_with(config: Config) -> TestApp {
    let engine = suite_engine();
    let db = fresh_db(engine)
        .await
        .expect("QUADID_TEST_ENGINE=postgres needs QUADID_TEST_POSTGRES, an admin URL");
    spawn_in(db, config).await
}

/// A server on a fresh database of `engine`; `None` (saying so) when the engine is PostgreSQL
/// and no server is configured.
pub async fn spawn_on(engine: Engine, config: Config) -> Option<TestApp> {
    match fresh_db(engine).await {
        Some(db) => Some(spawn_in(db, config).await),
        None => {
            println!("skipped on PostgreSQL: set QUADID_TEST_POSTGRES to an admin URL to run it");
            None
        }
    }
}

/// A server on `db` (fresh or left by an earlier server).
pub async fn spawn_in(test_db: TestDb, config: Config) -> TestApp {
    let engine = match test_db.url.starts_with("postgres") {
        true => Engine::Postgres,
        false => Engine::Sqlite,
    };
    let pool = Db::connect(&test_db.url, 8).await.expect("open database");
    let db = Db::connect(&test_db.url, 2).await.expect("open database");
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind loopback");
    let addr = listener.local_addr().expect("local addr");
    let (tx, rx) = oneshot::channel::<()>();
    let shutdown = async move {
        let _ = rx.await;
    };
    let task = tokio::spawn(serve(listener, AppState::new(pool, config), shutdown));
    let client = reqwest::Client::builder().build().expect("client");
    TestApp {
        addr,
        client,
        engine,
        db,
        test_db,
        stop: Some(tx),
        task: Some(task),
    }
}

impl TestApp {
    pub fn url(&self, path: &str) -> String {
        format!("http://{}{}", self.addr, path)
    }

    /// Shuts the server down gracefully and hands back its database, to start on again.
    pub async fn stop(mut self) -> TestDb {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        if let Some(task) = self.task.take() {
            task.await
                .expect("server task")
                .expect("server stopped cleanly");
        }
        self.db.close().await;
        self.test_db
    }

    pub async fn get(&self, path: &str) -> reqwest::Response {
        self.client.get(self.url(path)).send().await.expect("GET")
    }

    /// GET a path and read its body as JSON.
    pub async fn get_json(&self, path: &str) -> serde_json::Value {
        self.get(path).await.json().await.expect("json")
    }

    pub async fn post_json(&self, path: &str, body: &serde_json::Value) -> reqwest::Response {
        self.client
            .post(self.url(path))
            .json(body)
            .send()
            .await
            .expect("POST")
    }

    /// Uploads CSV text as `multipart/form-data` with extra text fields.
    pub async fn upload(
        &self,
        file_name: &str,
        csv: &str,
        fields: &[(&str, &str)],
    ) -> reqwest::Response {
        let part = reqwest::multipart::Part::bytes(csv.as_bytes().to_vec())
            .file_name(file_name.to_string());
        let mut form = reqwest::multipart::Form::new().part("file", part);
        for (k, v) in fields {
            form = form.text(k.to_string(), v.to_string());
        }
        self.client
            .post(self.url("/api/logs"))
            .multipart(form)
            .send()
            .await
            .expect("upload")
    }

    /// Uploads a CSV log and returns its id, asserting it was created.
    pub async fn upload_ok(&self, file_name: &str, csv: &str, fields: &[(&str, &str)]) -> i64 {
        let r = self.upload(file_name, csv, fields).await;
        let status = r.status();
        let body: serde_json::Value = r.json().await.expect("json");
        assert_eq!(status, 201, "{body}");
        body["id"].as_i64().expect("id")
    }

    /// Rows in a table, read straight from the database.
    pub async fn count(&self, table: &str) -> i64 {
        self.db.count(table).await.expect("count")
    }

    /// GET a list route and follow its `next` cursors to the end: every row, in order.
    pub async fn get_all(&self, path: &str, key: &str) -> Vec<serde_json::Value> {
        let mut rows = Vec::new();
        let mut cursor: Option<String> = None;
        let sep = if path.contains('?') { '&' } else { '?' };
        loop {
            let url = match &cursor {
                None => path.to_string(),
                Some(c) => format!("{path}{sep}cursor={c}"),
            };
            let page = self.get_json(&url).await;
            rows.extend(page[key].as_array().expect("a list").iter().cloned());
            match page["next"].as_str() {
                Some(next) => cursor = Some(next.to_string()),
                None => return rows,
            }
        }
    }
}

/// The error code and message of a JSON error body, checking its shape.
pub async fn error_of(r: reqwest::Response) -> (u16, String, String) {
    let status = r.status().as_u16();
    let body: serde_json::Value = r.json().await.expect("error bodies are JSON");
    let code = body["error"]["code"]
        .as_str()
        .unwrap_or_else(|| panic!("no error.code in {body}"))
        .to_string();
    let message = body["error"]["message"]
        .as_str()
        .unwrap_or_else(|| panic!("no error.message in {body}"))
        .to_string();
    (status, code, message)
}

/// The closed height loop of the synthetic logs: 5.74/(s² + 1.692 s + 5.757).
pub fn height_system() -> TransferFunction {
    TransferFunction::new(vec![5.74], vec![1.0, 1.692, 5.757]).expect("valid system")
}

/// A height-step log sampled at 0.065 s: columns t, h_ref (0 then 1 m from t = 1 s) and h,
/// the response of [`height_system`] plus small deterministic noise that `seed` varies.
pub fn height_log_csv(seed: u64) -> String {
    height_log_csv_of(12.0, seed)
}

/// [`height_log_csv`] lasting `seconds` (one step at 1 s, then hovering at 1 m).
pub fn height_log_csv_of(seconds: f64, seed: u64) -> String {
    let t = time_grid(seconds, 0.065);
    let href: Vec<f64> = t
        .iter()
        .map(|&x| if x >= 1.0 { 1.0 } else { 0.0 })
        .collect();
    let h = forced_response(&height_system(), &t, &href, None)
        .expect("simulate")
        .output;
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut csv = String::from("t,h_ref,h\n");
    for k in 0..t.len() {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let noise = ((state >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 0.004;
        csv.push_str(&format!("{},{},{}\n", t[k], href[k], h[k] + noise));
    }
    csv
}

/// A minimal MAT v5 file (little endian, uncompressed) holding real double matrices, each
/// `(name, rows, column-major data)`.
pub fn mat_file(vars: &[(&str, usize, &[f64])]) -> Vec<u8> {
    let mut out =
        format!("MATLAB 5.0 MAT-file, written by the quadid tests{:116}", "").into_bytes();
    out.truncate(116);
    out.extend_from_slice(&[0; 8]);
    out.extend_from_slice(&0x0100u16.to_le_bytes());
    out.extend_from_slice(b"IM");
    for (name, rows, data) in vars {
        let mut body = Vec::new();
        element(
            &mut body,
            6,
            &[6u32.to_le_bytes(), 0u32.to_le_bytes()].concat(),
        );
        let dims = [
            (*rows as i32).to_le_bytes(),
            ((data.len() / rows) as i32).to_le_bytes(),
        ]
        .concat();
        element(&mut body, 5, &dims);
        element(&mut body, 1, name.as_bytes());
        let values: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        element(&mut body, 9, &values);
        element(&mut out, 14, &body);
    }
    out
}

/// One data element: type, byte count, data, padding to 8 bytes.
fn element(out: &mut Vec<u8>, ty: u32, data: &[u8]) {
    out.extend_from_slice(&ty.to_le_bytes());
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
    out.resize(out.len() + (8 - data.len() % 8) % 8, 0);
}

/// The built binary serving `db` on a port it picks; returns the child and its base URL.
pub fn start_binary(db: &Path) -> (Child, String) {
    start_binary_with(db, &[])
}

/// [`start_binary`] with these environment variables set.
pub fn start_binary_with(db: &Path, env: &[(&str, &str)]) -> (Child, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_quadid"))
        .args(["serve", "--addr", "127.0.0.1:0", "--db"])
        .arg(db)
        .env("RUST_LOG", "quadid=info")
        .env_remove("QUADID_TOKEN")
        .envs(env.iter().copied())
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
