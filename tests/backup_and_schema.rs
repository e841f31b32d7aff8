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

/// The rows of a database at the schema before ids were made never-reused, then opened by this
/// build: everything kept, foreign keys still acting, and from then on no id given twice.
#[tokio::test]
async fn the_move_to_never_reused_ids_keeps_every_row_and_link() {
    let dir = tempfile::tempdir().expect("temp dir");
    let old = dir.path().join("migrations");
    std::fs::create_dir(&old).expect("dir");
    for entry in std::fs::read_dir("migrations/sqlite").expect("migrations") {
        let path = entry.expect("entry").path();
        let name = path
            .file_name()
            .expect("name")
            .to_string_lossy()
            .to_string();
        if name.as_str() < "20261218000000" {
            std::fs::copy(&path, old.join(&name)).expect("copy");
        }
    }
    let file = dir.path().join("old.db");
    let options = sqlx::sqlite::SqliteConnectOptions::new()
        .filename(&file)
        .create_if_missing(true)
        .foreign_keys(true);
    let pool = sqlx::SqlitePool::connect_with(options).await.expect("open");
    sqlx::migrate::Migrator::new(old.as_path())
        .await
        .expect("the old migrations")
        .run(&pool)
        .await
        .expect("the old schema");
    for sql in [
        "INSERT INTO logs (id, name, sha256, format, size, bytes, time_column, columns, samples, \
         sample_time, duration) VALUES (1, 'a.csv', 'aa', 'csv', 1, X'00', 't', '[]', 1, 0.1, 1.0), \
         (2, 'b.csv', 'bb', 'csv', 1, X'01', 't', '[]', 1, 0.1, 1.0)",
        "INSERT INTO models (id, kind, name, method, tf, result, settings, quadid_version) VALUES \
         (1, 'tf', 'one', 'm', '{}', '{}', '{}', '0.1'), (2, 'tf', 'two', 'm', '{}', '{}', '{}', '0.1'), \
         (3, 'tf', 'three', 'm', '{}', '{}', '{}', '0.1')",
        "INSERT INTO model_logs (model_id, position, log_id, log_name, log_sha256) VALUES \
         (1, 0, 1, 'a.csv', 'aa'), (2, 0, 2, 'b.csv', 'bb')",
        "INSERT INTO jobs (id, kind, request) VALUES (1, 'tf', '{}')",
        "DELETE FROM models WHERE id = 3",
    ] {
        sqlx::query(sql).execute(&pool).await.expect(sql);
    }
    pool.close().await;

    let pool = store::open(&file, 1).await.expect("migrates");
    let count = |sql: &'static str| {
        let pool = pool.clone();
        async move {
            sqlx::query_scalar::<_, i64>(sql)
                .fetch_one(&pool)
                .await
                .expect(sql)
        }
    };
    assert_eq!(count("SELECT count(*) FROM logs").await, 2);
    assert_eq!(
        count("SELECT sum(id) FROM models").await,
        3,
        "models 1 and 2"
    );
    assert_eq!(count("SELECT count(*) FROM model_logs").await, 2);
    assert_eq!(count("SELECT count(*) FROM jobs").await, 1);
    let check: String = sqlx::query_scalar("PRAGMA integrity_check")
        .fetch_one(&pool)
        .await
        .expect("check");
    assert_eq!(check, "ok");
    // The links still act: deleting a log clears its models' log_id, deleting a model its rows.
    sqlx::query("DELETE FROM logs WHERE id = 2")
        .execute(&pool)
        .await
        .expect("delete log");
    assert_eq!(
        count("SELECT count(*) FROM model_logs WHERE log_id IS NULL").await,
        1
    );
    sqlx::query("DELETE FROM models WHERE id = 1")
        .execute(&pool)
        .await
        .expect("delete model");
    assert_eq!(count("SELECT count(*) FROM model_logs").await, 1);
    // The newest row deleted, its id is not given again (3, deleted before the move, is not
    // known any more: the next is max + 1 then).
    let insert = "INSERT INTO models (kind, name, method, tf, result, settings, quadid_version) \
                  VALUES ('tf', 'new', 'm', '{}', '{}', '{}', '0.2') RETURNING id";
    let first: i64 = sqlx::query_scalar(insert)
        .fetch_one(&pool)
        .await
        .expect("insert");
    sqlx::query("DELETE FROM models WHERE id = $1")
        .bind(first)
        .execute(&pool)
        .await
        .expect("delete");
    let second: i64 = sqlx::query_scalar(insert)
        .fetch_one(&pool)
        .await
        .expect("insert");
    assert_eq!((first, second), (3, 4));
    pool.close().await;
}

/// Through the API, on either engine: the id of a deleted newest log or model is not the next one's.
#[tokio::test]
async fn a_deleted_newest_id_is_never_given_again() {
    let app = spawn_app().await;
    let log = app.upload_ok("a.csv", &height_log_csv(1), &[]).await;
    assert_eq!(
        app.client
            .delete(app.url(&format!("/api/logs/{log}")))
            .send()
            .await
            .expect("delete")
            .status(),
        204
    );
    let next = app.upload_ok("b.csv", &height_log_csv(2), &[]).await;
    assert!(next > log, "log id {log} given again");
    let theory = json!({"kind": "height", "mass": 0.42, "kp": 1.0, "kd": 1.3});
    let create = || async {
        let r = app.post_json("/api/models/theory", &theory).await;
        let body: Value = r.json().await.expect("json");
        body["id"].as_i64().expect("id")
    };
    let model = create().await;
    assert_eq!(
        app.client
            .delete(app.url(&format!("/api/models/{model}")))
            .send()
            .await
            .expect("delete")
            .status(),
        204
    );
    let again = create().await;
    assert!(again > model, "model id {model} given again");
    app.stop().await;
}
