//! Bad input, unknown ids and missing credentials: each a 4xx in the one JSON error shape whose
//! message says what is wrong and where, and none of them stores anything.
#![cfg(feature = "server")]

mod common;

use common::{error_of, height_log_csv, spawn_app, spawn_app_with};
use quadid::http::Config;
use serde_json::json;

#[tokio::test]
async fn a_ragged_csv_row_is_a_400_naming_the_line_and_stores_nothing() {
    let app = spawn_app().await;
    let r = app
        .upload(
            "bad.csv",
            "t,h_ref,h\n0,0,0.1\n0.065,1,0.2,9\n0.13,1,0.3\n",
            &[],
        )
        .await;
    let (status, code, message) = error_of(r).await;
    assert_eq!((status, code.as_str()), (400, "ragged_row"));
    assert!(
        message.contains("bad.csv") && message.contains("line 3"),
        "{message}"
    );
    assert_eq!(app.count("logs").await, 0);
}

#[tokio::test]
async fn a_value_that_is_not_a_number_is_located_by_line_and_column() {
    let app = spawn_app().await;
    let r = app
        .upload("bad.csv", "t,h_ref,h\n0,0,0.1\n0.065,1,abc\n", &[])
        .await;
    let (status, code, message) = error_of(r).await;
    assert_eq!((status, code.as_str()), (400, "non_numeric"));
    assert!(
        message.contains("line 3") && message.contains("'h'") && message.contains("abc"),
        "{message}"
    );
}

#[tokio::test]
async fn a_nan_sample_is_refused_with_its_row_and_column() {
    let app = spawn_app().await;
    let r = app
        .upload(
            "nan.csv",
            "t,h_ref,h\n0,0,0.1\n0.065,1,NaN\n0.13,1,0.2\n",
            &[],
        )
        .await;
    let (status, code, message) = error_of(r).await;
    assert_eq!((status, code.as_str()), (400, "non_finite"));
    assert!(
        message.contains("'h'") && message.contains("NaN"),
        "{message}"
    );
    assert_eq!(app.count("logs").await, 0);
}

#[tokio::test]
async fn a_missing_time_column_lists_the_columns_there_are() {
    let app = spawn_app().await;
    let r = app
        .upload("k.csv", &height_log_csv(1), &[("time", "time")])
        .await;
    let (status, code, message) = error_of(r).await;
    assert_eq!((status, code.as_str()), (400, "missing_column"));
    assert!(
        message.contains("'time'") && message.contains("h_ref"),
        "{message}"
    );
}

#[tokio::test]
async fn unknown_columns_are_400s_wherever_they_are_named() {
    let app = spawn_app().await;
    let (status, code, message) = error_of(
        app.upload("k.csv", &height_log_csv(1), &[("columns", "input=nope")])
            .await,
    )
    .await;
    assert_eq!(
        (status, code.as_str()),
        (400, "unknown_column"),
        "{message}"
    );
    assert!(
        message.contains("columns: input") && message.contains("'nope'"),
        "{message}"
    );
    assert_eq!(app.count("logs").await, 0);

    let id = app.upload_ok("k.csv", &height_log_csv(1), &[]).await;
    let (status, code, message) =
        error_of(app.get(&format!("/api/logs/{id}/data?columns=h,zz")).await).await;
    assert_eq!((status, code.as_str()), (400, "unknown_column"));
    assert!(
        message.contains("'zz'") && message.contains("available: h_ref, h"),
        "{message}"
    );

    let m: serde_json::Value = app
        .post_json(
            "/api/models/theory",
            &json!({"kind": "height", "mass": 0.4, "kp": 1.0, "kd": 0.5}),
        )
        .await
        .json()
        .await
        .expect("json");
    let sim = json!({"input": {"type": "log", "log_id": id, "input": "h_ref", "output": "zz"}});
    let (status, code, _) = error_of(
        app.post_json(&format!("/api/models/{}/simulate", m["id"]), &sim)
            .await,
    )
    .await;
    assert_eq!((status, code.as_str()), (400, "unknown_column"));
}

#[tokio::test]
async fn bad_metadata_is_refused_before_anything_is_stored() {
    let app = spawn_app().await;
    for (field, value, expected) in [
        ("kp", "fast", "invalid_kp"),
        ("reference", "1@x", "bad_number"),
        ("columns", "input", "invalid_columns"),
        ("colour", "red", "unknown_field"),
    ] {
        let (status, code, message) = error_of(
            app.upload("k.csv", &height_log_csv(1), &[(field, value)])
                .await,
        )
        .await;
        assert_eq!(status, 400, "{field}: {message}");
        assert!(
            code == expected || field == "reference",
            "{field}: {code} {message}"
        );
    }
    assert_eq!(app.count("logs").await, 0);
}

#[tokio::test]
async fn a_wrong_content_type_is_415() {
    let app = spawn_app().await;
    for ct in ["text/plain", "application/json", "image/png"] {
        let r = app
            .client
            .post(app.url("/api/logs"))
            .header("content-type", ct)
            .body("t,h\n0,1\n1,2\n")
            .send()
            .await
            .expect("post");
        let (status, code, message) = error_of(r).await;
        assert_eq!(
            (status, code.as_str()),
            (415, "unsupported_media_type"),
            "{ct}"
        );
        assert!(
            message.contains(ct) && message.contains("text/csv"),
            "{message}"
        );
    }
    let r = app
        .client
        .post(app.url("/api/models/theory"))
        .header("content-type", "text/plain")
        .body("{}")
        .send()
        .await
        .expect("post");
    assert_eq!(error_of(r).await.0, 415);
    assert_eq!(app.count("logs").await, 0);
}

#[tokio::test]
async fn a_body_over_the_limit_is_413_in_the_error_shape() {
    let app = spawn_app_with(Config {
        body_limit: 32 * 1024,
        ..Config::default()
    })
    .await;
    let big = height_log_csv(1).repeat(8);
    assert!(big.len() > 32 * 1024);
    let raw = app
        .client
        .post(app.url("/api/logs"))
        .header("content-type", "text/csv")
        .body(big.clone())
        .send()
        .await
        .expect("post");
    let (status, code, message) = error_of(raw).await;
    assert_eq!((status, code.as_str()), (413, "payload_too_large"));
    assert!(message.contains("32768"), "{message}");
    let (status, code, _) = error_of(app.upload("big.csv", &big, &[]).await).await;
    assert_eq!((status, code.as_str()), (413, "payload_too_large"));
    let json_body =
        json!({"input": {"type": "series", "time": vec![0.0; 5000], "values": vec![0.0; 5000]}});
    let (status, _, _) = error_of(app.post_json("/api/models/1/simulate", &json_body).await).await;
    assert_eq!(status, 413);
    assert_eq!(app.count("logs").await, 0);
}

#[tokio::test]
async fn unknown_ids_are_404s_that_name_the_id() {
    let app = spawn_app().await;
    for path in [
        "/api/logs/77",
        "/api/logs/77/data",
        "/api/models/77",
        "/api/models/77/bode",
        "/api/models/77/poles",
        "/api/models/77/step",
    ] {
        let (status, code, message) = error_of(app.get(path).await).await;
        assert_eq!((status, code.as_str()), (404, "not_found"), "{path}");
        assert!(message.contains("77"), "{message}");
    }
    for path in ["/api/logs/77", "/api/models/77"] {
        assert_eq!(
            error_of(
                app.client
                    .delete(app.url(path))
                    .send()
                    .await
                    .expect("delete")
            )
            .await
            .0,
            404
        );
    }
    let (status, _, message) = error_of(
        app.post_json("/api/fits/height", &json!({"log_id": 77, "kp": 1.0}))
            .await,
    )
    .await;
    assert_eq!(status, 404, "{message}");
    let (status, code, _) = error_of(app.get("/api/nothing").await).await;
    assert_eq!((status, code.as_str()), (404, "no_route"));
}

#[tokio::test]
async fn malformed_json_and_bad_parameters_are_400s() {
    let app = spawn_app().await;
    let r = app
        .client
        .post(app.url("/api/models/theory"))
        .header("content-type", "application/json")
        .body("{\"kind\": ")
        .send()
        .await
        .expect("post");
    let (status, code, _) = error_of(r).await;
    assert_eq!((status, code.as_str()), (400, "invalid_json"));
    let (status, _, message) = error_of(
        app.post_json(
            "/api/models/theory",
            &json!({"kind": "height", "mass": -1.0, "kp": 1.0, "kd": 1.0}),
        )
        .await,
    )
    .await;
    assert_eq!(status, 400);
    assert!(message.contains("mass"), "{message}");
    let typo = json!({"kind": "height", "mass": 0.4, "kp": 1.0, "kd": 1.0, "shceme": "pd"});
    let (status, _, message) = error_of(app.post_json("/api/models/theory", &typo).await).await;
    assert_eq!(status, 400);
    assert!(message.contains("shceme"), "{message}");
    let rocket = json!({"kind": "rocket"});
    let (status, _, message) = error_of(app.post_json("/api/models/theory", &rocket).await).await;
    assert_eq!(status, 400);
    assert!(message.contains("rocket"), "{message}");
    let (status, code, _) = error_of(app.get("/api/logs/abc").await).await;
    assert_eq!((status, code.as_str()), (400, "invalid_path"));
    let (status, code, _) = error_of(app.get("/api/models?log=x").await).await;
    assert_eq!((status, code.as_str()), (400, "invalid_query"));
    let (status, code, _) = error_of(
        app.client
            .put(app.url("/api/logs"))
            .send()
            .await
            .expect("put"),
    )
    .await;
    assert_eq!((status, code.as_str()), (405, "method_not_allowed"));
    assert_eq!(app.count("models").await, 0);
}

#[tokio::test]
async fn a_fit_that_cannot_run_stores_no_model() {
    let app = spawn_app().await;
    let id = app.upload_ok("k.csv", &height_log_csv(1), &[]).await;
    let (status, code, message) = error_of(
        app.post_json("/api/fits/height", &json!({"log_id": id}))
            .await,
    )
    .await;
    assert_eq!(
        (status, code.as_str()),
        (400, "invalid_option"),
        "{message}"
    );
    assert!(message.contains("kp"), "{message}");
    let (status, code, message) = error_of(
        app.post_json(
            "/api/fits/tf",
            &json!({"log_id": id, "input": "h_ref", "output": "nope"}),
        )
        .await,
    )
    .await;
    assert_eq!(status, 400, "{code}: {message}");
    assert!(message.contains("nope"), "{message}");
    let (status, code, _) = error_of(
        app.post_json("/api/fits/tf", &json!({"log_id": id, "polse": 2}))
            .await,
    )
    .await;
    assert_eq!((status, code.as_str()), (400, "invalid_option"));
    assert_eq!(app.count("models").await, 0);
}

#[tokio::test]
async fn writes_need_the_token_when_one_is_set_and_reads_stay_open() {
    let app = spawn_app_with(Config {
        token: Some("s3cret".into()),
        ..Config::default()
    })
    .await;
    let (status, code, _) = error_of(app.upload("k.csv", &height_log_csv(1), &[]).await).await;
    assert_eq!((status, code.as_str()), (401, "unauthorized"));
    let wrong = app
        .client
        .post(app.url("/api/models/theory"))
        .bearer_auth("guess")
        .json(&json!({"kind": "height", "mass": 0.4, "kp": 1.0, "kd": 0.5}))
        .send()
        .await
        .expect("post");
    assert_eq!(wrong.headers()["www-authenticate"], "Bearer");
    assert_eq!(error_of(wrong).await.0, 401);
    assert_eq!(
        error_of(
            app.client
                .delete(app.url("/api/logs/1"))
                .send()
                .await
                .expect("delete")
        )
        .await
        .0,
        401
    );
    assert_eq!((app.count("logs").await, app.count("models").await), (0, 0));

    assert_eq!(app.get("/api/logs").await.status(), 200);
    assert_eq!(app.get("/api/models").await.status(), 200);
    let right = app
        .client
        .post(app.url("/api/models/theory"))
        .bearer_auth("s3cret")
        .json(&json!({"kind": "height", "mass": 0.4, "kp": 1.0, "kd": 0.5}))
        .send()
        .await
        .expect("post");
    assert_eq!(right.status(), 201);
}

#[tokio::test]
async fn a_fit_asking_for_another_time_column_than_the_log_has_is_a_400_and_stores_nothing() {
    let app = spawn_app().await;
    let id = app.upload_ok("k.csv", &height_log_csv(1), &[]).await;
    let body = json!({"log_id": id, "kp": 1.0, "time": "clock"});
    let (status, code, message) = error_of(app.post_json("/api/fits/height", &body).await).await;
    assert_eq!(
        (status, code.as_str()),
        (400, "invalid_option"),
        "{message}"
    );
    assert!(
        message.contains("time") && message.contains("\"t\""),
        "{message}"
    );
    assert_eq!(app.count("models").await, 0);
    // Naming the log's own time column is fine, and the settings record it.
    let ok = json!({"log_id": id, "kp": 1.0, "time": "t", "structure": "theory"});
    let r = app.post_json("/api/fits/height", &ok).await;
    assert_eq!(r.status(), 201);
    let created: serde_json::Value = r.json().await.expect("json");
    assert_eq!(created["models"][0]["settings"]["time"], "t");
}
