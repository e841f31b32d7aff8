//! The dashboard in a real browser: headless Chromium, driven over WebDriver by Debian's
//! chromedriver, against the real server on 127.0.0.1:0 with its own SQLite file and a token.
//! It uploads a sample log through the page's form, fits it from the page, opens the model's
//! page, checks the numbers shown against the API's and that the plots are there, and saves
//! screenshots to target/test-artifacts/. Without chromium and chromedriver it says it is
//! skipped; CI installs them (.ci/run).

mod common;
mod webdriver;

use common::{spawn_app_with, TestApp};
use quadid::http::Config;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use webdriver::{find_program, Driver, Session};

const TOKEN: &str = "dashboard-test-token";
const SAMPLE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/height_kp1.0.csv");
const WAIT: Duration = Duration::from_secs(20);
/// A fit takes about a second; on a loaded two-core machine, much longer.
const FIT_WAIT: Duration = Duration::from_secs(90);
/// A log name and notes that would run script if the pages did not escape them.
const HOSTILE_NAME: &str = "<script>alert(1)</script>";
const HOSTILE_NOTES: &str = "\"><img src=x onerror=\"window.__xss=1\">";

/// Fails the scenario with a message instead of panicking, so the browser is always closed.
macro_rules! ensure {
    ($cond:expr, $($msg:tt)+) => {
        let holds: bool = $cond;
        if !holds {
            return Err(format!($($msg)+));
        }
    };
}

/// Where the screenshots go: `test-artifacts/` in the target directory.
fn artifacts() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .map(|t| t.join("test-artifacts"))
        .unwrap_or_else(|| PathBuf::from("target/test-artifacts"));
    std::fs::create_dir_all(&dir).expect("create the artefact directory");
    dir
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_newcomer_uploads_fits_and_sees_the_plots_in_a_real_browser() {
    let (Some(chromium), Some(chromedriver)) =
        (find_program("chromium"), find_program("chromedriver"))
    else {
        println!("skipped: chromium not installed (apt-get install chromium chromium-driver)");
        return;
    };
    let started = Instant::now();
    let app = spawn_app_with(Config {
        token: Some(TOKEN.into()),
        ..Config::default()
    })
    .await;
    let work = tempfile::tempdir().expect("temp dir");
    let driver = Driver::start(&chromedriver, work.path())
        .await
        .expect("chromedriver starts");
    let session = driver
        .session(&chromium, &work.path().join("profile"))
        .await
        .expect("a Chromium session");
    let outcome = tokio::time::timeout(Duration::from_secs(240), scenario(&app, &session)).await;
    let _ = session.quit().await;
    drop(driver);
    match outcome {
        Ok(Ok(())) => println!(
            "browser scenario passed in {:.1} s",
            started.elapsed().as_secs_f64()
        ),
        Ok(Err(e)) => panic!("{e}"),
        Err(_) => panic!("the browser scenario did not finish within 240 s"),
    }
    app.stop().await;
}

async fn scenario(app: &TestApp, s: &Session) -> Result<(), String> {
    s.goto(&app.url("/")).await?;
    s.wait_until("return document.body.dataset.ready === 'true';", WAIT)
        .await?;
    let log_id = upload_through_the_form(app, s).await?;
    let model_id = fit_through_the_form(s, log_id).await?;
    check_the_model_page(app, s, model_id).await?;
    s.screenshot_page(&artifacts().join("dashboard.png"))
        .await?;
    rename_from_the_page(app, s, model_id).await?;
    let hostile = check_hostile_names_stay_text(app, s).await?;
    s.screenshot_page(&artifacts().join("dashboard-index.png"))
        .await?;
    delete_from_the_page(app, s, hostile).await
}

/// The model page's rename form writes through the API; the new name shows as text.
async fn rename_from_the_page(app: &TestApp, s: &Session, id: i64) -> Result<(), String> {
    let renamed = "kp 1.0 <b>step</b>";
    let field = s.wait_for("#rename-form input[name='name']", WAIT).await?;
    s.clear(&field).await?;
    s.send_keys(&field, renamed).await?;
    s.click(&s.wait_for("#rename-form button", WAIT).await?)
        .await?;
    let script =
        format!("return document.querySelector('#model-name').textContent === {renamed:?};");
    s.wait_until(&script, WAIT).await?;
    let bold = s.find_all("#model-name b").await?;
    ensure!(bold.is_empty(), "the new name's markup became an element");
    let api: Value = app
        .get(&format!("/api/models/{id}"))
        .await
        .json()
        .await
        .map_err(|e| e.to_string())?;
    ensure!(
        api["name"] == renamed,
        "the API has the new name: {}",
        api["name"]
    );
    Ok(())
}

/// A log's delete button asks first, then deletes through the API and the row goes.
async fn delete_from_the_page(app: &TestApp, s: &Session, log: i64) -> Result<(), String> {
    s.click(
        &s.wait_for(&format!("button[data-delete-log='{log}']"), WAIT)
            .await?,
    )
    .await?;
    let asked = s.wait_for_alert(WAIT).await?;
    ensure!(
        asked == format!("Delete log {log}?"),
        "the page should ask before deleting, it asked {asked:?}"
    );
    s.accept_alert().await?;
    let gone = format!("return document.body.dataset.ready === 'true' && !document.querySelector('tr[data-log=\"{log}\"]');");
    s.wait_until(&gone, WAIT).await?;
    let r = app.get(&format!("/api/logs/{log}")).await;
    ensure!(
        r.status() == 404,
        "the log is gone from the API: {}",
        r.status()
    );
    Ok(())
}

async fn status_text(s: &Session) -> Result<String, String> {
    let el = s.wait_for("#status", WAIT).await?;
    s.text(&el).await
}

/// Without the token the upload is refused and the page says why; with it, the log is stored.
async fn upload_through_the_form(app: &TestApp, s: &Session) -> Result<i64, String> {
    let file = s.wait_for("#upload-file", WAIT).await?;
    s.send_keys(&file, SAMPLE).await?;
    s.send_keys(&s.wait_for("#upload-kp", WAIT).await?, "1.0")
        .await?;
    s.click(&s.wait_for("#upload-submit", WAIT).await?).await?;
    s.wait_until(
        "return document.querySelector('#status').className === 'error';",
        WAIT,
    )
    .await?;
    let refused = status_text(s).await?;
    ensure!(
        refused.contains("unauthorized"),
        "an upload without the token should be refused, the page said {refused:?}"
    );
    s.send_keys(&s.wait_for("#token", WAIT).await?, TOKEN)
        .await?;
    s.click(&s.wait_for("#upload-submit", WAIT).await?).await?;
    // The page reloads after a stored upload and shows the log in its table.
    s.wait_until("return document.body.dataset.ready === 'true' && !!document.querySelector('#logs tr[data-log]');", WAIT).await?;
    let said = status_text(s).await?;
    ensure!(
        said.starts_with("Stored log"),
        "the page should confirm the upload, it said {said:?}"
    );
    let kept = s
        .execute("return document.querySelector('#token').value;", json!([]))
        .await?;
    ensure!(
        kept == TOKEN,
        "the page should keep the token across pages, it has {kept}"
    );
    let logs: Value = app
        .client
        .get(app.url("/api/logs"))
        .send()
        .await
        .map_err(|e| e.to_string())?
        .json()
        .await
        .map_err(|e| e.to_string())?;
    ensure!(
        logs["logs"].as_array().map(Vec::len) == Some(1),
        "the API should list the one uploaded log: {logs}"
    );
    ensure!(
        logs["logs"][0]["name"] == "height_kp1.0.csv" && logs["logs"][0]["kp"] == 1.0,
        "the log's name and kp: {}",
        logs["logs"][0]
    );
    logs["logs"][0]["id"]
        .as_i64()
        .ok_or_else(|| "no log id".to_string())
}

/// Picks the log, a height fit and kp = 1.0 in the fit form; the page opens the new model.
async fn fit_through_the_form(s: &Session, log_id: i64) -> Result<i64, String> {
    s.click(
        &s.wait_for(&format!("#fit-log option[value='{log_id}']"), WAIT)
            .await?,
    )
    .await?;
    s.click(&s.wait_for("#fit-kind option[value='height']", WAIT).await?)
        .await?;
    s.send_keys(&s.wait_for("#fit-kp", WAIT).await?, "1.0")
        .await?;
    s.click(&s.wait_for("#fit-submit", WAIT).await?).await?;
    s.wait_until("return /\\/models\\/\\d+$/.test(location.pathname) && document.body.dataset.ready === 'true';", FIT_WAIT).await?;
    let url = s.current_url().await?;
    let id = url.rsplit('/').next().and_then(|t| t.parse::<i64>().ok());
    id.ok_or_else(|| format!("the fit should open /models/ID, it opened {url}"))
}

/// The numbers of `GET /api/models/{id}` appear on the page, exactly in `data-value` and
/// rounded in the text; the figures are drawn with their titles and axis labels.
async fn check_the_model_page(app: &TestApp, s: &Session, id: i64) -> Result<(), String> {
    let api: Value = app
        .client
        .get(app.url(&format!("/api/models/{id}")))
        .send()
        .await
        .map_err(|e| e.to_string())?
        .json()
        .await
        .map_err(|e| e.to_string())?;
    let fit = api["fit_percent"]
        .as_f64()
        .ok_or("the API model has a fit %")?;
    let shown = s.wait_for("#fit-percent", WAIT).await?;
    ensure!(
        s.text(&shown).await? == format!("{fit:.2} %"),
        "fit % shown {:?}, API {fit}",
        s.text(&shown).await?
    );
    ensure!(
        s.attribute(&shown, "data-value")
            .await?
            .and_then(|v| v.parse::<f64>().ok())
            == Some(fit),
        "the fit % data-value is the API's"
    );
    let params = api["result"]["params"]
        .as_array()
        .ok_or("the API model has params")?;
    let mass = params
        .iter()
        .find(|p| p["name"] == "mass_kg")
        .and_then(|p| p["value"].as_f64())
        .ok_or("a mass")?;
    let cell = s.wait_for("tr[data-param='mass_kg'] td.num", WAIT).await?;
    ensure!(
        s.attribute(&cell, "data-value")
            .await?
            .and_then(|v| v.parse::<f64>().ok())
            == Some(mass),
        "the mass data-value is the API's {mass}"
    );
    let text = s.text(&cell).await?;
    let rounded: f64 = text
        .parse()
        .map_err(|_| format!("the mass shown is not a number: {text:?}"))?;
    ensure!(
        (rounded - mass).abs() <= 5e-4 * mass.abs(),
        "mass shown {text}, API {mass}"
    );
    ensure!(
        (mass - 0.42).abs() < 0.03,
        "the sample log was flown with m = 0.42 kg; the fit says {mass}"
    );
    check_the_plots(s).await
}

async fn check_the_plots(s: &Session) -> Result<(), String> {
    let plots = s
        .execute(
            "return Array.from(document.querySelectorAll('svg.plot')).map(p => ({id: p.dataset.plot, \
             width: p.getBoundingClientRect().width, text: p.textContent, lines: p.querySelectorAll('polyline').length, \
             marks: p.querySelectorAll('circle, path, rect').length}));",
            json!([]),
        )
        .await?;
    let plots = plots.as_array().cloned().unwrap_or_default();
    let find = |id: &str| plots.iter().find(|p| p["id"] == id).cloned();
    let expected = [
        ("time-response-0", "time (s)"),
        ("bode-magnitude", "magnitude |G(jω)| (dB)"),
        ("bode-phase", "phase ∠G(jω) (deg)"),
        ("pole-zero", "real part σ (1/s)"),
        ("root-locus", "Root locus over kp"),
        ("residuals-0-auto", "Residual autocorrelation"),
        ("residuals-0-cross", "Input-residual cross-correlation"),
        ("step-band", "95 % band"),
    ];
    for (id, label) in expected {
        let p = find(id).ok_or_else(|| {
            format!(
                "no {id} plot among {:?}",
                plots.iter().map(|p| p["id"].clone()).collect::<Vec<_>>()
            )
        })?;
        ensure!(
            p["text"].as_str().unwrap_or("").contains(label),
            "the {id} plot lacks {label:?}"
        );
        ensure!(
            p["width"].as_f64().unwrap_or(0.0) > 300.0,
            "the {id} plot is drawn {}px wide",
            p["width"]
        );
        ensure!(
            p["lines"].as_u64().unwrap_or(0) + p["marks"].as_u64().unwrap_or(0) > 2,
            "the {id} plot has no data drawn"
        );
    }
    let figure8 = find("time-response-0").unwrap_or_default();
    let text = figure8["text"].as_str().unwrap_or("");
    ensure!(
        text.contains("measured h")
            && text.contains("identified model")
            && text.contains("theory, eq 41"),
        "figure 8's legend: {text}"
    );
    Ok(())
}

/// A log named like a script and notes like an attribute break-out show as text and run nothing.
async fn check_hostile_names_stay_text(app: &TestApp, s: &Session) -> Result<i64, String> {
    let form = reqwest::multipart::Form::new()
        .part(
            "file",
            reqwest::multipart::Part::bytes(common::height_log_csv(9).into_bytes())
                .file_name("x.csv"),
        )
        .text("name", HOSTILE_NAME)
        .text("notes", HOSTILE_NOTES);
    let r = app
        .client
        .post(app.url("/api/logs"))
        .bearer_auth(TOKEN)
        .multipart(form)
        .send()
        .await
        .map_err(|e| e.to_string())?;
    ensure!(
        r.status() == 201,
        "the API stores the hostile log: {}",
        r.status()
    );
    s.goto(&app.url("/")).await?;
    s.wait_until("return document.body.dataset.ready === 'true';", WAIT)
        .await?;
    ensure!(
        s.alert_text().await.is_none(),
        "an alert opened: the log's name ran as script"
    );
    let ran = s.execute("return window.__xss === 1;", json!([])).await?;
    ensure!(ran == Value::Bool(false), "the notes' onerror handler ran");
    let names = s.execute("return Array.from(document.querySelectorAll('#logs td.log-name')).map(td => td.textContent);", json!([])).await?;
    ensure!(
        names
            .as_array()
            .is_some_and(|n| n.iter().any(|t| t == HOSTILE_NAME)),
        "the hostile name shows as text: {names}"
    );
    let log: Value = r_json(app, "/api/logs").await?;
    let id = log["logs"]
        .as_array()
        .and_then(|l| l.iter().find(|l| l["name"] == HOSTILE_NAME))
        .and_then(|l| l["id"].as_i64());
    id.ok_or_else(|| format!("the hostile log is listed by the API: {log}"))
}

async fn r_json(app: &TestApp, path: &str) -> Result<Value, String> {
    app.get(path).await.json().await.map_err(|e| e.to_string())
}
