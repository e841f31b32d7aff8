//! `quadid backup` while the server runs, a server started on the copy, and a database from a
//! newer quadid refused with a message that says so. SQLite only: PostgreSQL databases are
//! backed up with PostgreSQL's tools (the test says it is skipped there).

mod common;

use common::{fresh_db, height_log_csv, spawn_app, spawn_in, Engine, TestDb};
use quadid::http::Config;
use quadid::store::{self, Db};
use serde_json::{json, Value};

#[tokio::test]
async fn a_backup_taken_while_the_server_writes_restores_every_acknowledged_row() {
    let app = spawn_app().await;
    if app.engine == Engine::Postgres {
        println!("skipped on PostgreSQL: backup copies SQLite databases (use pg_dump there)");
        return;
    }
    let log = app
        .upload_ok("kp1.csv", &height_log_csv(3), &[("kp", "1.0")])
        .await;
    let fit = app
        .post_json(
            "/api/fits/height",
            &json!({"log_id": log, "structure": "theory", "delay": "none"}),
        )
        .await;
    assert_eq!(fit.status(), 201);
    let dir = tempfile::tempdir().expect("temp dir");
    // The library's backup, and the command line's, each from its own connection while the
    // server keeps its own.
    let copy = dir.path().join("copy.db");
    let live = Db::connect(&app.test_db.url, 1)
        .await
        .expect("opens the live file");
    store::backup(&live, &copy).await.expect("backs up");
    let again = store::backup(&live, &copy)
        .await
        .expect_err("never overwrites");
    assert!(again.to_string().contains("exists already"), "{again}");
    live.close().await;
    let by_cli = dir.path().join("cli.db");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_quadid"))
        .args(["backup", "--db", &app.test_db.url])
        .arg(&by_cli)
        .output()
        .expect("runs quadid backup");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A write after the backup is not in it.
    let later = app
        .upload_ok("later.csv", &height_log_csv(4), &[("kp", "1.0")])
        .await;
    let logs: Value = app.get_json("/api/logs").await;
    let models: Value = app.get_json("/api/models").await;
    app.stop().await;
    for file in [copy, by_cli] {
        let url = file.display().to_string();
        let check = Db::connect(&url, 1).await.expect("the copy opens");
        let Db::Sqlite(pool) = &check else {
            unreachable!("a file is SQLite")
        };
        let (ok,): (String,) = sqlx::query_as("PRAGMA integrity_check")
            .fetch_one(pool)
            .await
            .expect("checks");
        assert_eq!(ok, "ok");
        check.close().await;
        let restored = spawn_in(
            TestDb {
                url,
                dir: tempfile::tempdir().expect("temp dir"),
            },
            Config::default(),
        )
        .await;
        let got: Value = restored.get_json("/api/logs").await;
        let ids: Vec<i64> = got["logs"]
            .as_array()
            .expect("logs")
            .iter()
            .map(|l| l["id"].as_i64().expect("id"))
            .collect();
        assert_eq!(ids, vec![log], "the log written before, not {later} after");
        assert_eq!(got["logs"][0], logs["logs"][0]);
        let got: Value = restored.get_json("/api/models").await;
        assert_eq!(
            got["models"], models["models"],
            "the model, field for field"
        );
        restored.stop().await;
    }
}

#[tokio::test]
async fn a_database_from_a_newer_quadid_is_refused_saying_so() {
    let test_db = fresh_db(Engine::Sqlite)
        .await
        .expect("SQLite needs no server");
    let db = Db::connect(&test_db.url, 1)
        .await
        .expect("creates and migrates");
    let Db::Sqlite(pool) = &db else {
        unreachable!("a file is SQLite")
    };
    sqlx::query(
        "INSERT INTO _sqlx_migrations (version, description, success, checksum, execution_time) \
         VALUES (29991231000000, 'from the future', TRUE, X'00', 0)",
    )
    .execute(pool)
    .await
    .expect("records a migration this build does not have");
    db.close().await;
    let err = Db::connect(&test_db.url, 1)
        .await
        .expect_err("a newer schema is refused");
    let message = err.to_string();
    assert!(message.contains("newer than this quadid"), "{message}");
    assert!(message.contains("29991231000000"), "{message}");
}
