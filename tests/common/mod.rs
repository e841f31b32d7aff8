//! The HTTP test harness: the real server on 127.0.0.1:0 with its own SQLite file, a client,
//! and synthetic flight logs made with quadid's own simulator.
#![allow(dead_code)]

use quadid::http::{serve, AppState, Config};
use quadid::model::TransferFunction;
use quadid::simulate::{forced_response, time_grid};
use std::net::SocketAddr;
use std::path::PathBuf;
use tempfile::TempDir;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

/// A running server and what a test needs to talk to it and inspect its database.
pub struct TestApp {
    pub addr: SocketAddr,
    pub client: reqwest::Client,
    pub db_path: PathBuf,
    pub dir: TempDir,
    stop: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<std::io::Result<()>>>,
}

/// A server with the default configuration and a fresh database.
pub async fn spawn_app() -> TestApp {
    spawn_app_with(Config::default()).await
}

/// A server with `config` and a fresh database.
pub async fn spawn_app_with(config: Config) -> TestApp {
    let dir = tempfile::tempdir().expect("temp dir");
    spawn_in(dir, config).await
}

/// A server on the database in `dir` (fresh or left by an earlier server).
pub async fn spawn_in(dir: TempDir, config: Config) -> TestApp {
    let db_path = dir.path().join("quadid.db");
    let pool = quadid::store::open(&db_path, 8)
        .await
        .expect("open database");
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
        db_path,
        dir,
        stop: Some(tx),
        task: Some(task),
    }
}

impl TestApp {
    pub fn url(&self, path: &str) -> String {
        format!("http://{}{}", self.addr, path)
    }

    /// Shuts the server down gracefully and hands back its directory, database included.
    pub async fn stop(mut self) -> TempDir {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        if let Some(task) = self.task.take() {
            task.await
                .expect("server task")
                .expect("server stopped cleanly");
        }
        self.dir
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

    /// Rows in a table, read straight from the SQLite file.
    pub async fn count(&self, table: &str) -> i64 {
        count_rows(&self.db_path, table).await
    }
}

/// Rows in a table of the database at `path`.
pub async fn count_rows(path: &std::path::Path, table: &str) -> i64 {
    let pool = quadid::store::open(path, 1).await.expect("open database");
    let sql = match table {
        "logs" => "SELECT COUNT(*) FROM logs",
        "models" => "SELECT COUNT(*) FROM models",
        "model_logs" => "SELECT COUNT(*) FROM model_logs",
        other => panic!("no table {other}"),
    };
    let n: i64 = sqlx::query_scalar(sql)
        .fetch_one(&pool)
        .await
        .expect("count");
    pool.close().await;
    n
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
    let t = time_grid(12.0, 0.065);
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
