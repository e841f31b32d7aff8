//! Inserts N distinct 90 KB logs into a fresh SQLite database from C concurrent tasks through
//! `store::logs::insert`, and prints the rate.
//!
//!     cargo run --release --example store_inserts [N=2000] [C=32] [SIZE=90000]
use quadid::log::LogMeta;
use quadid::store::{logs, Db};

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(2000, |v| v.parse().expect("N"));
    let c: usize = args.next().map_or(32, |v| v.parse().expect("C"));
    let dir = tempfile::tempdir().expect("temp dir");
    let db = Db::connect(&dir.path().join("q.db").display().to_string(), 8)
        .await
        .expect("open");
    let size: usize = args.next().map_or(90_000, |v| v.parse().expect("SIZE"));
    let body = vec![b'1'; size];
    let started = std::time::Instant::now();
    let mut tasks = tokio::task::JoinSet::new();
    for t in 0..c {
        let (db, body) = (db.clone(), body.clone());
        tasks.spawn(async move {
            for k in (t..n).step_by(c) {
                let log = logs::NewLog {
                    name: format!("l{k}.csv"),
                    sha256: format!("{k:064x}"),
                    format: "csv",
                    bytes: body.clone(),
                    time_column: "t".into(),
                    columns: vec!["t".into(), "h".into()],
                    samples: 2000,
                    sample_time: 0.01,
                    duration: 20.0,
                    meta: LogMeta::default(),
                };
                logs::insert(&db, log).await.expect("insert");
            }
        });
    }
    while let Some(done) = tasks.join_next().await {
        done.expect("task");
    }
    let s = started.elapsed().as_secs_f64();
    println!("{n} inserts from {c} tasks: {:.0} a second", n as f64 / s);
    db.close().await;
}
