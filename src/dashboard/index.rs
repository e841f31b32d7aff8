//! `GET /`: the stored models (kind, source logs, key parameters, fit %, status, created) with
//! filters by kind, log and drone; the fit jobs queued, running and recent; the stored logs;
//! and the forms to upload a log, fit it and compare models on a log.

use super::html::{drone_link, log_option, page, percent, Html};
use super::summary;
use super::RECENT;
use crate::store::jobs::{Job, JobStatus};
use crate::store::{ModelFilter, StoredLog, StoredModel};

/// The fits the dashboard offers, as `(route name, label)`.
const FITS: [(&str, &str); 5] = [
    ("height", "height loop"),
    ("pitch-sine", "pitch: sinusoids"),
    ("pitch-time", "pitch: time response"),
    ("tf", "transfer function"),
    ("pitch-table", "pitch: frequency table"),
];

pub struct IndexData {
    /// The newest models the filter lets through, newest first.
    pub models: Vec<StoredModel>,
    /// Whether older ones were left out.
    pub more_models: bool,
    /// Every kind stored, for the filter's choices.
    pub kinds: Vec<String>,
    /// The newest logs, newest first.
    pub logs: Vec<StoredLog>,
    /// Whether older ones were left out.
    pub more_logs: bool,
    /// Queued and running fit jobs and the most recent ones, newest first.
    pub jobs: Vec<Job>,
    pub filter: ModelFilter,
    pub token_required: bool,
}

pub fn render(d: &IndexData) -> String {
    let mut body = Html::new();
    body.raw("<h1>Models and logs</h1><div class=\"forms\">");
    upload_form(&mut body);
    fit_form(&mut body, &d.logs);
    body.raw("</div>");
    models_section(&mut body, d);
    jobs_section(&mut body, &d.jobs);
    logs_section(&mut body, &d.logs, d.more_logs);
    page("models and logs", d.token_required, body)
}

fn upload_form(h: &mut Html) {
    h.raw("<section class=\"card\"><h2>Upload a log</h2><form id=\"upload-form\" enctype=\"multipart/form-data\">")
        .raw("<label class=\"file\">file (CSV or MAT v5) <input type=\"file\" name=\"file\" id=\"upload-file\" required accept=\".csv,.mat,.txt\"></label>")
        .raw("<label>name <input name=\"name\" placeholder=\"the file's name\"></label>")
        .raw("<label>kp flown <input name=\"kp\" id=\"upload-kp\" inputmode=\"decimal\" placeholder=\"1.0\"></label>")
        .raw("<label>drone <input name=\"drone\"></label>")
        .raw("<label>time column <input name=\"time\" placeholder=\"t\"></label>")
        .raw("<label>columns <input name=\"columns\" placeholder=\"input=h_ref,output=h\"></label>")
        .raw("<label>reference <input name=\"reference\" placeholder=\"1@0,1.5@5 (value@time)\"></label>")
        .raw("<label>notes <input name=\"notes\"></label>")
        .raw("<button type=\"submit\" id=\"upload-submit\">Upload</button></form></section>");
}

fn fit_form(h: &mut Html, logs: &[StoredLog]) {
    h.raw("<section class=\"card\"><h2>Fit a model</h2><form id=\"fit-form\"><label>log <select name=\"log_id\" id=\"fit-log\" required>");
    log_options(h, logs);
    h.raw("</select></label><label>fit <select name=\"kind\" id=\"fit-kind\">");
    for (value, label) in FITS {
        h.raw("<option value=\"")
            .raw(value)
            .raw("\">")
            .raw(label)
            .raw("</option>");
    }
    h.raw("</select></label>")
        .raw("<label data-kinds=\"height\">kp <input name=\"kp\" id=\"fit-kp\" data-type=\"list\" placeholder=\"from the log\"></label>")
        .raw("<label data-kinds=\"height tf pitch-sine pitch-time\">input column <input name=\"input\" data-type=\"text\" placeholder=\"h_ref / theta_ref\"></label>")
        .raw("<label data-kinds=\"height tf pitch-sine pitch-time\">output column <input name=\"output\" data-type=\"text\" placeholder=\"h / theta\"></label>")
        .raw("<label data-kinds=\"height\">structure <select name=\"structure\" data-type=\"text\"><option value=\"\">best</option>")
        .raw("<option>loop</option><option>theory</option><option>free</option></select></label>")
        .raw("<label data-kinds=\"height tf pitch-sine pitch-time pitch-table\">delay <input name=\"delay\" data-type=\"delay\" placeholder=\"estimate, none or seconds\"></label>")
        .raw("<label data-kinds=\"height tf pitch-time\">window (s) <input name=\"window\" data-type=\"window\" placeholder=\"start,end\"></label>")
        .raw("<label data-kinds=\"tf\">poles <input name=\"poles\" data-type=\"int\" placeholder=\"2\"></label>")
        .raw("<label data-kinds=\"tf\">zeros <input name=\"zeros\" data-type=\"int\" placeholder=\"0\"></label>")
        .raw("<label>model name <input name=\"name\" data-type=\"text\" placeholder=\"automatic\"></label>")
        .raw("<label class=\"wide\">more options (JSON) <input name=\"extra\" data-type=\"json\" placeholder='{\"vz_max\": 1.0}'></label>")
        .raw("<button type=\"submit\" id=\"fit-submit\">Fit</button></form></section>");
}

fn models_section(h: &mut Html, d: &IndexData) {
    h.raw("<section><h2>Models</h2>");
    filter_form(h, d);
    if d.models.is_empty() {
        h.raw(
            "<p class=\"empty\">No models here yet: upload a log and fit it above.</p></section>",
        );
        return;
    }
    h.raw("<form action=\"/compare\" method=\"get\" id=\"index-compare\"><table id=\"models\"><thead><tr><th>compare</th>")
        .raw("<th>id</th><th>name</th><th>kind</th><th>source logs</th><th>key parameters</th><th>fit</th><th>status</th>")
        .raw("<th>created</th></tr></thead><tbody>");
    for m in &d.models {
        model_row(h, m);
    }
    h.raw("</tbody></table>");
    if d.more_models {
        h.raw("<p class=\"note\" id=\"models-cut\">The newest ")
            .int(RECENT as i64)
            .raw(" shown: narrow them with the filters above, or page through them all with <code>GET /api/models</code>.</p>");
    }
    h.raw("<label>compare the ticked models on log <select name=\"log\">");
    log_options(h, &d.logs);
    h.raw("</select></label> <button type=\"submit\">Compare</button></form></section>");
}

fn filter_form(h: &mut Html, d: &IndexData) {
    h.raw("<form method=\"get\" action=\"/\" class=\"inline\" id=\"filters\"><label>kind <select name=\"kind\"><option value=\"\">any</option>");
    for kind in &d.kinds {
        let selected = d.filter.kind.as_deref() == Some(kind.as_str());
        h.raw("<option value=\"")
            .text(kind)
            .raw(if selected { "\" selected>" } else { "\">" })
            .text(kind)
            .raw("</option>");
    }
    h.raw("</select></label><label>log <select name=\"log\"><option value=\"\">any</option>");
    // A log filtered on that is older than the logs listed.
    if let Some(id) = d
        .filter
        .log
        .filter(|id| !d.logs.iter().any(|l| l.id == *id))
    {
        h.raw("<option value=\"")
            .int(id)
            .raw("\" selected>")
            .int(id)
            .raw("</option>");
    }
    for log in &d.logs {
        log_option(h, log.id, &log.name, d.filter.log == Some(log.id));
    }
    h.raw("</select></label><label>drone <input name=\"drone\" value=\"")
        .text(d.filter.drone.as_deref().unwrap_or(""))
        .raw("\"></label><label>tag <input name=\"tag\" value=\"")
        .text(d.filter.tag.as_deref().unwrap_or(""))
        .raw("\"></label>");
    h.raw("<button type=\"submit\">Filter</button> <a href=\"/\">clear</a></form>");
}

fn model_row(h: &mut Html, m: &StoredModel) {
    h.raw("<tr data-model=\"")
        .int(m.id)
        .raw("\"><td><input type=\"checkbox\" name=\"models\" value=\"")
        .int(m.id)
        .raw("\"></td>");
    h.raw("<td>")
        .int(m.id)
        .raw("</td><td><a href=\"/models/")
        .int(m.id)
        .raw("\">")
        .text(&m.name)
        .raw("</a></td>");
    h.raw("<td>").text(m.kind().as_str()).raw("</td><td>");
    for (i, s) in m.sources.iter().enumerate() {
        h.raw(if i > 0 { ", " } else { "" }).text(&s.name);
    }
    h.raw("</td><td class=\"params\">");
    for q in summary::key_params(m) {
        h.raw("<span>")
            .text(summary::short(&q.label))
            .raw(" = ")
            .num(q.value)
            .raw(if q.unit.is_empty() { "" } else { " " })
            .text(q.unit)
            .raw("</span> ");
    }
    h.raw("</td><td class=\"num\">")
        .text(&percent(m.fit.fit_percent()))
        .raw("</td><td>")
        .text(&m.fit.status().map_or("—".into(), |s| s.to_string()));
    h.raw("</td><td>").text(&m.created_at).raw("</td></tr>");
}

/// A `<select>`'s options, one per stored log: "ID: name".
fn log_options(h: &mut Html, logs: &[StoredLog]) {
    for log in logs {
        log_option(h, log.id, &log.name, false);
    }
}

/// The fits queued with `"async": true`: what each is, where it stands, and what it gave.
fn jobs_section(h: &mut Html, jobs: &[Job]) {
    if jobs.is_empty() {
        return;
    }
    let active = jobs
        .iter()
        .filter(|j| matches!(j.status, JobStatus::Queued | JobStatus::Running))
        .count();
    h.raw("<section><h2>Fit jobs</h2><p>")
        .int(active as i64)
        .raw(" queued or running; the most recent below (reload for news, or GET /api/jobs).</p>");
    h.raw("<table id=\"jobs\"><thead><tr><th>id</th><th>fit</th><th>logs</th><th>status</th>")
        .raw(
            "<th>attempts</th><th>result</th><th>created</th><th>updated</th></tr></thead><tbody>",
        );
    for job in jobs {
        h.raw("<tr data-job=\"")
            .int(job.id)
            .raw("\"><td>")
            .int(job.id)
            .raw("</td><td>")
            .text(&job.kind)
            .raw("</td><td>");
        let logs = job_logs(&job.request);
        match logs.is_empty() {
            true => h.raw("—"),
            false => h.text(
                &logs
                    .iter()
                    .map(|l| format!("#{l}"))
                    .collect::<Vec<_>>()
                    .join(", "),
            ),
        };
        h.raw("</td><td><span class=\"status job-")
            .raw(job.status.as_str())
            .raw("\">")
            .raw(job.status.as_str())
            .raw("</span></td><td class=\"num\">")
            .int(job.attempts)
            .raw("</td><td>");
        if let Some(ids) = &job.model_ids {
            for (k, id) in ids.iter().enumerate() {
                if k > 0 {
                    h.raw(", ");
                }
                h.raw("<a href=\"/models/")
                    .int(*id)
                    .raw("\">model ")
                    .int(*id)
                    .raw("</a>");
            }
        }
        if let Some(e) = &job.error {
            h.raw("<span class=\"error\">")
                .text(&e.code)
                .raw(": ")
                .text(&e.message)
                .raw("</span>");
        }
        h.raw("</td><td>")
            .text(&job.created_at)
            .raw("</td><td>")
            .text(&job.updated_at)
            .raw("</td></tr>");
    }
    h.raw("</tbody></table></section>");
}

/// The log ids a job's request names (`log_id` or `log_ids`), for the table.
fn job_logs(request: &serde_json::Value) -> Vec<i64> {
    let one = request.get("log_id").and_then(|v| v.as_f64());
    let many = request.get("log_ids").and_then(|v| v.as_array());
    let ids = one
        .into_iter()
        .chain(many.into_iter().flatten().filter_map(|v| v.as_f64()));
    ids.filter(|v| v.fract() == 0.0 && v.abs() < 9e15)
        .map(|v| v as i64)
        .collect()
}

fn logs_section(h: &mut Html, logs: &[StoredLog], more: bool) {
    h.raw("<section><h2>Logs</h2>");
    if logs.is_empty() {
        h.raw("<p class=\"empty\">No logs yet: upload one above (data/height_kp1.0.csv is a sample).</p></section>");
        return;
    }
    if more {
        h.raw("<p class=\"note\" id=\"logs-cut\">The newest ")
            .int(RECENT as i64)
            .raw(" shown; <code>GET /api/logs</code> pages through them all.</p>");
    }
    h.raw("<table id=\"logs\"><thead><tr><th>id</th><th>name</th><th>format</th><th>samples</th><th>sample time</th>")
        .raw("<th>duration</th><th>kp</th><th>drone</th><th>columns</th><th>notes</th><th>created</th><th></th></tr></thead><tbody>");
    for log in logs {
        h.raw("<tr data-log=\"")
            .int(log.id)
            .raw("\"><td>")
            .int(log.id)
            .raw("</td><td class=\"log-name\"><a href=\"/?log=")
            .int(log.id)
            .raw("\">");
        h.text(&log.name)
            .raw("</a></td><td>")
            .text(&log.format)
            .raw("</td><td class=\"num\">")
            .int(log.samples);
        h.raw("</td><td class=\"num\">")
            .num(log.sample_time)
            .raw(" s</td><td class=\"num\">")
            .num(log.duration)
            .raw(" s</td><td class=\"num\">");
        match log.meta.kp {
            Some(kp) => h.num(kp),
            None => h.raw("—"),
        };
        h.raw("</td><td>");
        match &log.meta.drone {
            Some(drone) => drone_link(h, drone),
            None => {
                h.raw("—");
            }
        }
        h.raw("</td><td>").text(&log.columns.join(", "));
        h.raw("</td><td>")
            .text(log.meta.notes.as_deref().unwrap_or(""))
            .raw("</td><td>")
            .text(&log.created_at);
        h.raw("</td><td><button type=\"button\" class=\"danger small\" data-delete-log=\"")
            .int(log.id)
            .raw("\">delete</button></td></tr>");
    }
    h.raw("</tbody></table></section>");
}
