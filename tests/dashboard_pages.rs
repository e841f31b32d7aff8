//! The dashboard's pages over HTTP against the real server: what they show, that they show
//! the API's numbers, that user text stays text, the downloads, compare, filters and the token
//! rule. (The same pages in a real browser: tests/dashboard_browser.rs.)

mod common;

use common::{error_of, spawn_app, spawn_app_with, TestApp};
use quadid::http::Config;
use serde_json::{json, Value};

const SAMPLE: &str = include_str!("../data/height_kp1.0.csv");
const HOSTILE: &str = "<script>alert(1)</script>";
const HOSTILE_NOTES: &str = "\"><img src=x onerror=alert(2)>";

async fn page(app: &TestApp, path: &str) -> (u16, String) {
    let r = app.get(path).await;
    let status = r.status().as_u16();
    (status, r.text().await.expect("text"))
}

/// Uploads the sample height log and fits it with kp = 1.0; returns (log id, model JSON).
async fn fitted(app: &TestApp) -> (i64, Value) {
    let log = app
        .upload_ok("height_kp1.0.csv", SAMPLE, &[("kp", "1.0")])
        .await;
    let r = app
        .post_json("/api/fits/height", &json!({"log_id": log, "kp": 1.0}))
        .await;
    assert_eq!(r.status(), 201);
    let body: Value = r.json().await.expect("json");
    (log, body["models"][0].clone())
}

async fn theory_model(app: &TestApp, name: &str) -> i64 {
    let body = json!({"kind": "height", "mass": 0.42, "kp": 1.0, "kd": 1.3, "name": name});
    let r = app.post_json("/api/models/theory", &body).await;
    assert_eq!(r.status(), 201);
    r.json::<Value>().await.expect("json")["id"]
        .as_i64()
        .expect("id")
}

#[tokio::test]
async fn the_index_lists_models_and_logs_with_their_key_numbers() {
    let app = spawn_app().await;
    let (log, model) = fitted(&app).await;
    let r = app.get("/").await;
    assert_eq!(r.status(), 200);
    assert!(r.headers()["content-type"]
        .to_str()
        .expect("ascii")
        .starts_with("text/html"));
    assert!(r.headers()["content-security-policy"]
        .to_str()
        .expect("ascii")
        .contains("script-src 'self'"));
    assert_eq!(r.headers()["x-frame-options"], "DENY");
    let html = r.text().await.expect("text");
    let id = model["id"].as_i64().expect("id");
    assert!(html.contains(&format!(
        "<a href=\"/models/{id}\">height fit of height_kp1.0.csv</a>"
    )));
    assert!(html.contains(&format!(
        "{:.2} %",
        model["fit_percent"].as_f64().expect("fit")
    )));
    assert!(html.contains(&format!("<tr data-log=\"{log}\">")));
    for form in [
        "id=\"upload-form\"",
        "id=\"fit-form\"",
        "id=\"filters\"",
        "action=\"/compare\"",
    ] {
        assert!(html.contains(form), "the index has {form}");
    }
}

#[tokio::test]
async fn a_model_page_draws_the_lab_figures_and_shows_the_apis_numbers() {
    let app = spawn_app().await;
    let (_, model) = fitted(&app).await;
    let id = model["id"].as_i64().expect("id");
    let (status, html) = page(&app, &format!("/models/{id}")).await;
    assert_eq!(status, 200);
    for plot in [
        "time-response-0",
        "bode-magnitude",
        "bode-phase",
        "pole-zero",
        "root-locus",
        "residuals-0-auto",
        "residuals-0-cross",
        "step-band",
    ] {
        assert!(
            html.contains(&format!("data-plot=\"{plot}\"")),
            "the page has the {plot} plot"
        );
    }
    // The residual tests of the model on its own log, as the validate route reports them.
    let report: serde_json::Value = app
        .post_json(
            &format!("/api/models/{id}/validate"),
            &serde_json::json!({"log_id": model["sources"][0]["log_id"]}),
        )
        .await
        .json()
        .await
        .expect("json");
    let verdict = report["validations"][0]["verdict"]
        .as_str()
        .expect("verdict");
    let escaped = verdict
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;");
    assert!(
        html.contains(&escaped),
        "the page gives the verdict {verdict}"
    );
    let fit = serde_json::to_string(&model["fit_percent"]).expect("number");
    assert!(
        html.contains(&format!("id=\"fit-percent\" data-value=\"{fit}\"")),
        "the API's fit % {fit}"
    );
    let mass = model["result"]["params"]
        .as_array()
        .expect("params")
        .iter()
        .find(|p| p["name"] == "mass_kg")
        .expect("mass")["value"]
        .clone();
    assert!(
        html.contains(&format!("data-value=\"{mass}\"")),
        "the API's mass {mass}"
    );
    assert!(
        html.contains("theory, eq 41"),
        "the theory beside the identified model"
    );
    assert!(html.contains("95 % interval"));
}

#[tokio::test]
async fn user_text_shows_as_text_on_every_page() {
    let app = spawn_app().await;
    let log = app
        .upload_ok(
            "x.csv",
            &common::height_log_csv(4),
            &[
                ("name", HOSTILE),
                ("notes", HOSTILE_NOTES),
                ("drone", HOSTILE),
            ],
        )
        .await;
    let model = theory_model(&app, HOSTILE).await;
    let r = app
        .client
        .patch(app.url(&format!("/api/models/{model}")))
        .json(&json!({"notes": HOSTILE_NOTES}))
        .send()
        .await
        .expect("patch");
    assert_eq!(r.status(), 200);
    for path in [
        "/".to_string(),
        format!("/models/{model}"),
        format!("/compare?log={log}&models={model}"),
        format!("/?drone={}", "%3Cscript%3E"),
    ] {
        let (status, html) = page(&app, &path).await;
        assert_eq!(status, 200, "{path}: {html}");
        assert!(
            !html.contains(HOSTILE) && !html.contains("<img"),
            "{path} carries raw markup from user text"
        );
        assert!(
            !html.contains("<script>"),
            "{path}: the only scripts are the page's own file"
        );
    }
    let (_, html) = page(&app, "/").await;
    assert!(
        html.contains("&lt;script&gt;alert(1)&lt;/script&gt;"),
        "the name shows as text"
    );
    assert!(
        html.contains("&quot;&gt;&lt;img src=x onerror=alert(2)&gt;"),
        "the notes show as text"
    );
}

#[tokio::test]
async fn downloads_rebuild_the_model_in_json_matlab_and_python() {
    let app = spawn_app().await;
    let id = theory_model(&app, "loop").await;
    let api: Value = app.get_json(&format!("/api/models/{id}")).await;
    let r = app.get(&format!("/models/{id}/download.json")).await;
    assert_eq!(
        r.headers()["content-disposition"],
        format!("attachment; filename=\"quadid-model-{id}.json\"").as_str()
    );
    assert_eq!(r.json::<Value>().await.expect("json"), api);
    let (_, m) = page(&app, &format!("/models/{id}/download.m")).await;
    assert!(
        m.contains(&format!("G = {};", api["matlab"].as_str().expect("matlab"))),
        "{m}"
    );
    let (_, py) = page(&app, &format!("/models/{id}/download.py")).await;
    assert!(
        py.contains("import control as ct")
            && py.contains(
                "G = ct.tf([2.380952380952381], [1.0, 3.0952380952380953, 2.380952380952381])"
            ),
        "{py}"
    );
}

#[tokio::test]
async fn compare_draws_each_model_on_the_log_with_its_fit() {
    let app = spawn_app().await;
    let log = app
        .upload_ok("kp1.csv", &common::height_log_csv(5), &[])
        .await;
    let (a, b) = (
        theory_model(&app, "light").await,
        theory_model(&app, "heavy").await,
    );
    let (status, html) = page(&app, &format!("/compare?log={log}&models={a}&models={b}")).await;
    assert_eq!(status, 200, "{html}");
    assert!(html.contains("data-plot=\"compare\""));
    assert!(
        html.contains(&format!("<tr data-model=\"{a}\">"))
            && html.contains(&format!("<tr data-model=\"{b}\">"))
    );
    assert!(
        html.contains("measured h"),
        "the log's usual columns are found by name"
    );
    let (code, kind, _) = error_of(app.get(&format!("/compare?log={log}")).await).await;
    assert_eq!((code, kind.as_str()), (400, "no_models"));
    let (code, _, _) = error_of(app.get(&format!("/compare?log=999&models={a}")).await).await;
    assert_eq!(code, 404);
}

#[tokio::test]
async fn filters_narrow_the_models_table() {
    let app = spawn_app().await;
    let log = app
        .upload_ok("kp1.csv", &common::height_log_csv(6), &[("kp", "1.0")])
        .await;
    let theory = theory_model(&app, "only theory").await;
    let (_, html) = page(&app, "/?kind=theory-height&log=&drone=").await;
    assert!(html.contains(&format!("<tr data-model=\"{theory}\">")));
    let (_, html) = page(&app, &format!("/?log={log}")).await;
    assert!(
        !html.contains("<tr data-model="),
        "no model was fitted on the log"
    );
    let (code, kind, _) = error_of(app.get("/?log=abc").await).await;
    assert_eq!((code, kind.as_str()), (400, "invalid_query"));
}

#[tokio::test]
async fn pages_are_open_with_a_token_set_and_say_that_changes_need_it() {
    let app = spawn_app_with(Config {
        token: Some("s3cret".into()),
        ..Config::default()
    })
    .await;
    let (status, html) = page(&app, "/").await;
    assert_eq!(status, 200);
    assert!(html.contains("this server needs its token for changes"));
    let r = app.get("/assets/dashboard.js").await;
    assert!(r.headers()["content-type"]
        .to_str()
        .expect("ascii")
        .starts_with("text/javascript"));
    assert!(r.text().await.expect("js").contains("Authorization"));
    let r = app
        .client
        .post(app.url("/api/models/theory"))
        .json(&json!({"kind": "height", "mass": 0.4, "kp": 1, "kd": 1}))
        .send()
        .await
        .expect("post");
    assert_eq!(r.status(), 401, "writes still need the token");
}

#[tokio::test]
async fn an_unknown_model_page_is_a_404_in_the_error_shape() {
    let app = spawn_app().await;
    let (code, kind, message) = error_of(app.get("/models/77").await).await;
    assert_eq!((code, kind.as_str()), (404, "not_found"));
    assert!(message.contains("model 77"));
}

/// A whole flight: the model page lists every candidate step with kept or rejected and why,
/// and what the fit chose (structure, noise model) in words.
#[tokio::test]
async fn a_model_page_shows_the_segments_and_the_choices_of_its_fit() {
    let app = spawn_app().await;
    let truth = quadid::synth::FlightTruth::lab(1.0, 0.5, 5);
    let csv = quadid::synth::flight_log(&truth).to_csv();
    let log = app
        .upload_ok("whole_flight.csv", &csv, &[("kp", "1.0")])
        .await;
    let r = app
        .post_json("/api/fits/height", &json!({"log_id": log, "kp": 1.0}))
        .await;
    assert_eq!(r.status(), 201);
    let model: Value = r.json().await.expect("json");
    let id = model["models"][0]["id"].as_i64().expect("id");
    let segments = model["models"][0]["result"]["segments"]
        .as_array()
        .expect("segments")
        .len();
    assert_eq!(segments, 3);
    let (status, html) = page(&app, &format!("/models/{id}")).await;
    assert_eq!(status, 200);
    let table = &html[html.find("id=\"segments\"").expect("a segments table")..];
    let table = &table[..table.find("</table>").expect("closed")];
    assert_eq!(table.matches("<tr class=").count(), segments);
    assert!(
        table.contains("take-off") && table.contains("landing"),
        "{table}"
    );
    assert_eq!(table.matches("class=\"used\"").count(), 1);
    assert!(
        html.contains("physical loop"),
        "the structure choice is explained"
    );
    assert!(
        html.contains("autoregressive") || html.contains("white"),
        "the noise model is named"
    );
}

/// The `<tr data-job="ID">` row of the index, as text.
fn job_row(html: &str, id: i64) -> String {
    let start = html
        .find(&format!("<tr data-job=\"{id}\">"))
        .unwrap_or_else(|| panic!("no row for job {id}"));
    let end = html[start..].find("</tr>").expect("row end") + start;
    html[start..end].to_string()
}

#[tokio::test]
async fn the_index_shows_queued_running_and_finished_jobs_with_their_results() {
    // No job workers: what is queued stays queued for the page to show.
    let idle = spawn_app_with(Config {
        job_workers: 0,
        ..Config::default()
    })
    .await;
    let log = idle
        .upload_ok("k.csv", &common::height_log_csv(1), &[])
        .await;
    let body = json!({"log_id": log, "input": "h_ref", "output": "h", "poles": 2, "zeros": 0, "async": true});
    let r = idle.post_json("/api/fits/tf", &body).await;
    assert_eq!(r.status(), 202);
    let job = r.json::<Value>().await.expect("json")["job"]["id"]
        .as_i64()
        .expect("job id");
    let html = idle.get("/").await.text().await.expect("text");
    assert!(
        html.contains("1 queued or running"),
        "the count of active jobs"
    );
    let row = job_row(&html, job);
    assert!(
        row.contains(">queued</span>") && row.contains(">tf<") && row.contains(&format!("#{log}")),
        "{row}"
    );
    idle.stop().await;

    // With workers, the job runs and its row links the model it stored.
    let app = spawn_app().await;
    let log = app
        .upload_ok("k.csv", &common::height_log_csv(2), &[])
        .await;
    let body = json!({"log_id": log, "input": "h_ref", "output": "h", "poles": 2, "zeros": 0, "async": true});
    let r = app.post_json("/api/fits/tf", &body).await;
    let job = r.json::<Value>().await.expect("json")["job"]["id"]
        .as_i64()
        .expect("job id");
    let asked = std::time::Instant::now();
    let done = loop {
        assert!(asked.elapsed().as_secs() < 60, "job {job} never finished");
        let j = app.get_json(&format!("/api/jobs/{job}")).await;
        match j["status"].as_str() {
            Some("done") => break j,
            Some("queued" | "running") => {
                tokio::time::sleep(std::time::Duration::from_millis(50)).await
            }
            other => panic!("job {job}: {other:?}: {j}"),
        }
    };
    let model = done["model_ids"][0].as_i64().expect("model id");
    let html = app.get("/").await.text().await.expect("text");
    assert!(html.contains("0 queued or running"));
    let row = job_row(&html, job);
    assert!(
        row.contains(">done</span>")
            && row.contains(&format!("<a href=\"/models/{model}\">model {model}</a>")),
        "{row}"
    );
}

#[tokio::test]
async fn a_joint_fit_page_shows_its_flights_their_test_and_the_richer_structure() {
    let app = spawn_app().await;
    // data/'s kp 1 log and the same drone simulated 45 % heavier at kp 2.4: the mass differs.
    let light = app
        .upload_ok("height_kp1.0.csv", SAMPLE, &[("kp", "1.0")])
        .await;
    let mut heavy = quadid::synth::FlightTruth::lab(2.4, 0.3, 5);
    heavy.mass_kg = 0.61;
    let heavy_csv = quadid::synth::flight_log(&heavy).to_csv();
    let heavy = app.upload_ok(HOSTILE, &heavy_csv, &[("kp", "2.4")]).await;
    let r = app
        .post_json(
            "/api/fits/height",
            &json!({"log_ids": [light, heavy], "joint": true, "structure": "loop", "share": "m,kd,delay"}),
        )
        .await;
    assert_eq!(r.status(), 201);
    let body: Value = r.json().await.expect("json");
    let model = &body["models"][0];
    let c = &model["result"]["consistency"];
    assert_eq!(c["consistent"], false, "{}", c["summary"]);
    let (status, html) = page(&app, &format!("/models/{}", model["id"])).await;
    assert_eq!(status, 200);
    assert!(html.contains("id=\"consistency\""));
    // Both flights in the table, the hostile log name as text.
    assert!(html.contains("height_kp1.0.csv"));
    assert!(!html.contains(HOSTILE) && html.contains("&lt;script&gt;"));
    // The three shared parameters tested, the mass found to differ.
    let tests = html
        .split("id=\"consistency-tests\"")
        .nth(1)
        .and_then(|t| t.split("</table>").next())
        .expect("the tests table");
    assert_eq!(tests.matches("<tr class=").count(), 3, "{tests}");
    assert!(tests.contains("m (mass)"));
    // The lagged loop offered beside it, with its own flights and tests.
    assert!(html.contains("The richer structure: loop_lag"));
    assert!(html.contains("id=\"richer-consistency-tests\""));
}

/// A small log of its own (distinct bytes each `k`).
fn small_log(k: usize) -> String {
    let mut csv = String::from("t,h_ref,h\n");
    for i in 0..10 {
        csv.push_str(&format!(
            "{},1,{}\n",
            i as f64 * 0.1,
            (k * 10 + i) as f64 * 1e-3
        ));
    }
    csv
}

#[tokio::test]
async fn pages_list_the_newest_models_and_logs_and_say_that_there_are_more() {
    use quadid::dashboard::RECENT;
    let app = spawn_app().await;
    // The oldest model and log, fitted on each other.
    let log = app
        .upload_ok("height_kp1.0.csv", SAMPLE, &[("kp", "1.0")])
        .await;
    let fit = json!({"log_id": log, "input": "h_ref", "output": "h", "poles": 2, "zeros": 0});
    let r = app.post_json("/api/fits/tf", &fit).await;
    assert_eq!(r.status(), 201);
    let oldest = r.json::<Value>().await.expect("json")["models"][0]["id"]
        .as_i64()
        .expect("id");
    let html = page(&app, "/").await.1;
    assert!(!html.contains("id=\"models-cut\"") && !html.contains("id=\"logs-cut\""));
    for k in 0..RECENT {
        app.upload_ok(&format!("small-{k}.csv"), &small_log(k), &[])
            .await;
        theory_model(&app, &format!("theory {k}")).await;
    }
    let (status, html) = page(&app, "/").await;
    assert_eq!(status, 200);
    assert_eq!(html.matches("<tr data-model=\"").count(), RECENT);
    assert_eq!(html.matches("<tr data-log=\"").count(), RECENT);
    assert!(html.contains("id=\"models-cut\"") && html.contains("id=\"logs-cut\""));
    // The newest are shown, the oldest left out.
    assert!(html.contains(&format!("theory {}", RECENT - 1)));
    assert!(!html.contains(&format!("<tr data-model=\"{oldest}\"")));
    assert!(!html.contains(&format!("<tr data-log=\"{log}\"")));
    // Filtering on the oldest log still finds its model, and keeps the log chosen.
    let (_, filtered) = page(&app, &format!("/?log={log}")).await;
    assert_eq!(filtered.matches("<tr data-model=\"").count(), 1);
    assert!(filtered.contains(&format!("<tr data-model=\"{oldest}\"")));
    assert!(filtered.contains(&format!("<option value=\"{log}\" selected>")));
    assert!(!filtered.contains("id=\"models-cut\""));
    // The oldest model's page offers to compare it on its own log, both chosen, beside the
    // newest others.
    let (status, html) = page(&app, &format!("/models/{oldest}")).await;
    assert_eq!(status, 200);
    let form = &html[html.find("id=\"compare-form\"").expect("the compare form")..];
    assert!(form.contains(&format!("<option value=\"{log}\" selected>")));
    assert!(form.contains(&format!("value=\"{oldest}\" checked>")));
    assert_eq!(form.matches("name=\"models\"").count(), RECENT + 1);
}
