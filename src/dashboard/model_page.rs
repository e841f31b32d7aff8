//! `GET /models/{id}`: one model's page: what it is and where it came from, its parameters with
//! their 95 % intervals, the lab's figures, the theoretical model beside it, and the forms to
//! rename, delete, download and compare it.

use super::html::{drone_link, log_option, page, percent, sig, Html};
use super::plots;
use super::summary::{self, Theory};
use crate::identify::FitStatus;
use crate::log::FlightLog;
use crate::model::TransferFunction;
use crate::store::{StoredLog, StoredModel};

/// Everything the page shows, loaded before rendering (which is pure and CPU-bound).
pub struct PageData {
    pub model: StoredModel,
    /// The model's source logs that still exist, parsed.
    pub logs: Vec<FlightLog>,
    /// The newest stored models and logs, newest first, for the compare form (the model and
    /// its own log are offered there whether or not they are among them).
    pub recent_models: Vec<StoredModel>,
    pub recent_logs: Vec<StoredLog>,
    pub token_required: bool,
}

pub fn render(d: &PageData) -> String {
    let m = &d.model;
    let theory = summary::theory(m);
    let mut body = Html::new();
    header(&mut body, m);
    actions(&mut body, m);
    choices(&mut body, m);
    parameters(&mut body, m);
    consistency_section(&mut body, m);
    body.append(plots::section(m, &d.logs, theory.as_ref()));
    theory_section(&mut body, m, theory.as_ref());
    compare_form(&mut body, d);
    page(
        &format!("model {}: {}", m.id, m.name),
        d.token_required,
        body,
    )
}

/// A CSS class for a fit status the page knows; anything else gets the neutral one.
fn status_class(status: Option<&FitStatus>) -> &'static str {
    match status {
        Some(FitStatus::Converged) => "status converged",
        Some(FitStatus::IterationLimit | FitStatus::TimeLimit) => "status iteration-limit",
        Some(FitStatus::Failed { .. }) => "status failed",
        _ => "status",
    }
}

fn header(h: &mut Html, m: &StoredModel) {
    h.raw("<h1>Model ")
        .int(m.id)
        .raw(": <span id=\"model-name\">")
        .text(&m.name)
        .raw("</span></h1>");
    h.raw("<dl class=\"facts\"><dt>kind</dt><dd id=\"model-kind\">")
        .text(m.kind().as_str())
        .raw("</dd>");
    let status = m.fit.status();
    h.raw("<dt>status</dt><dd><span id=\"model-status\" class=\"")
        .raw(status_class(status))
        .raw("\">")
        .text(&status.map_or("none (theoretical)".into(), |s| s.to_string()))
        .raw("</span></dd>");
    h.raw("<dt>fit</dt><dd><span id=\"fit-percent\" data-value=\"");
    if let Some(f) = m.fit.fit_percent() {
        h.exact(f);
    }
    h.raw("\">")
        .text(&percent(m.fit.fit_percent()))
        .raw("</span></dd>");
    h.raw("<dt>source logs</dt><dd>");
    source_links(h, m);
    h.raw("</dd><dt>method</dt><dd>")
        .text(m.fit.method())
        .raw("</dd>");
    if let Some(drone) = &m.drone {
        h.raw("<dt>drone</dt><dd>");
        drone_link(h, drone);
        h.raw("</dd>");
    }
    h.raw("<dt>tags</dt><dd id=\"model-tags\">");
    if m.tags.is_empty() {
        h.raw("—");
    }
    for t in &m.tags {
        h.raw("<a class=\"tag\" href=\"/?tag=")
            .text(&super::html::path_segment(t))
            .raw("\">")
            .text(t)
            .raw("</a> ");
    }
    h.raw("</dd>");
    h.raw("<dt>notes</dt><dd id=\"model-notes\">")
        .text(m.notes.as_deref().unwrap_or("—"))
        .raw("</dd>");
    h.raw("<dt>system</dt><dd><code id=\"model-matlab\">")
        .text(&m.tf.to_matlab())
        .raw("</code></dd>");
    h.raw("<dt>created</dt><dd>")
        .text(&m.created_at)
        .raw(" (quadid ")
        .text(&m.quadid_version)
        .raw(")</dd></dl>");
}

/// What the fit chose on its own and why: its warnings, the structure, the initial condition,
/// the noise model, and every candidate step of the logs, kept or rejected with the reason.
fn choices(h: &mut Html, m: &StoredModel) {
    let (warnings, notes, segments) = (m.fit.warnings(), m.fit.choices(), m.fit.segments());
    if warnings.is_empty() && segments.is_empty() && notes.is_empty() {
        return;
    }
    h.raw("<section id=\"choices\"><h2>What the fit chose, and why</h2>");
    if !warnings.is_empty() {
        h.raw("<ul id=\"warnings\" class=\"warnings\">");
        for w in warnings {
            h.raw("<li class=\"warning\">").text(w).raw("</li>");
        }
        h.raw("</ul>");
    }
    h.raw("<dl class=\"facts\">");
    for (label, value) in notes {
        h.raw("<dt>")
            .text(label)
            .raw("</dt><dd>")
            .text(value)
            .raw("</dd>");
    }
    h.raw("</dl>");
    if !segments.is_empty() {
        h.raw("<table id=\"segments\"><thead><tr><th>log</th><th>step at (s)</th><th>from → to (m)</th><th>window (s)</th><th></th><th>why</th></tr></thead><tbody>");
        for s in segments {
            h.raw("<tr class=\"")
                .raw(if s.used {
                    "used"
                } else if s.kept {
                    "kept"
                } else {
                    "rejected"
                })
                .raw("\"><td>")
                .text(&s.log)
                .raw("</td><td>")
                .text(&format!("{:.2}", s.step_time_s))
                .raw("</td><td>")
                .text(&format!("{:.3} → {:.3}", s.from_m, s.to_m))
                .raw("</td><td>")
                .text(&format!("{:.2}–{:.2}", s.window[0], s.window[1]))
                .raw("</td><td>")
                .text(if s.used {
                    "used"
                } else if s.kept {
                    "kept"
                } else {
                    "rejected"
                })
                .raw("</td><td>")
                .text(&s.reason)
                .raw("</td></tr>");
        }
        h.raw("</tbody></table>");
    }
    h.raw("</section>");
}

fn source_links(h: &mut Html, m: &StoredModel) {
    if m.sources.is_empty() {
        h.raw("none (built from parameters)");
    }
    for (i, s) in m.sources.iter().enumerate() {
        if i > 0 {
            h.raw(", ");
        }
        match s.log_id {
            Some(id) => h
                .raw("<a href=\"/?log=")
                .int(id)
                .raw("\">")
                .text(&s.name)
                .raw("</a>"),
            None => h.text(&s.name).raw(" (deleted)"),
        };
    }
}

fn actions(h: &mut Html, m: &StoredModel) {
    h.raw("<section class=\"actions\"><h2>Rename, download, delete</h2>");
    h.raw("<form id=\"rename-form\" class=\"inline\" data-model=\"")
        .int(m.id)
        .raw("\">");
    h.raw("<label>name <input name=\"name\" required value=\"")
        .text(&m.name)
        .raw("\"></label>");
    h.raw("<label>notes <input name=\"notes\" value=\"")
        .text(m.notes.as_deref().unwrap_or(""))
        .raw("\"></label>");
    h.raw("<label>tags <input name=\"tags\" placeholder=\"reference, group 3\" value=\"")
        .text(&m.tags.join(", "))
        .raw("\"></label>");
    h.raw("<button type=\"submit\">Save</button></form><p class=\"downloads\">Download: ");
    for (ext, what) in [
        ("json", "JSON"),
        ("m", "MATLAB tf(...)"),
        ("py", "python-control"),
    ] {
        h.raw("<a download href=\"/models/")
            .int(m.id)
            .raw("/download.")
            .text(ext)
            .raw("\">")
            .text(what)
            .raw("</a> ");
    }
    h.raw("</p><button type=\"button\" class=\"danger\" id=\"delete-model\" data-model=\"")
        .int(m.id)
        .raw("\">Delete this model</button></section>");
}

fn parameters(h: &mut Html, m: &StoredModel) {
    h.raw("<section><h2>Parameters</h2>");
    let params = summary::params(m);
    if params.is_empty() {
        h.raw("<p>A model built from parameters: nothing was estimated, so there are no intervals.</p>");
        quantity_table(h, &summary::key_params(m));
        h.raw("</section>");
        return;
    }
    h.raw("<table id=\"params\"><thead><tr><th>parameter</th><th>value</th><th>unit</th><th>95 % interval</th>")
        .raw("<th>std. error</th></tr></thead><tbody>");
    for p in params {
        let (label, unit) = summary::describe(&p.name);
        h.raw("<tr data-param=\"")
            .text(&p.name)
            .raw("\"><td>")
            .text(&label)
            .raw("</td><td class=\"num\" data-value=\"");
        h.exact(p.value)
            .raw("\">")
            .num(p.value)
            .raw("</td><td>")
            .text(unit)
            .raw("</td><td class=\"num\">[");
        h.num(p.ci95[0])
            .raw(", ")
            .num(p.ci95[1])
            .raw("]</td><td class=\"num\">")
            .num(p.std_error)
            .raw("</td></tr>");
    }
    h.raw("</tbody></table>");
    derived(h, m, &params);
    h.raw("</section>");
}

/// A joint loop fit's flights, each fitted on its own, and the test of what they share; and,
/// when they disagree, the richer structure fitted beside it.
fn consistency_section(h: &mut Html, m: &StoredModel) {
    let crate::identify::Fit::Height(f) = &m.fit else {
        return;
    };
    let Some(c) = &f.consistency else { return };
    h.raw("<section id=\"consistency\"><h2>The flights, each on its own</h2>");
    consistency_tables(h, c, "consistency");
    if let Some(r) = &c.richer {
        h.raw("<h3>The richer structure: ")
            .text(&r.structure)
            .raw("</h3><p id=\"richer\" class=\"")
            .raw(if r.supported { "pass" } else { "fail" })
            .raw("\">")
            .text(&r.summary)
            .raw(" (ΔAIC ")
            .text(&format!("{:+.1}", r.delta_aic))
            .raw(", fit ")
            .text(&percent(Some(r.fit_percent)))
            .raw(")</p>");
        consistency_tables(h, &r.consistency, "richer-consistency");
    }
    h.raw("</section>");
}

/// The per-flight estimates of the shared parameters and their homogeneity tests.
fn consistency_tables(
    h: &mut Html,
    c: &crate::identify::height::consistency::Consistency,
    id: &'static str,
) {
    let names: Vec<&str> = c.tests.iter().map(|t| t.parameter.as_str()).collect();
    h.raw("<table id=\"")
        .raw(id)
        .raw("-flights\"><thead><tr><th>log</th><th>kp</th><th>fit</th>");
    for n in &names {
        h.raw("<th>")
            .text(&summary::describe(n).0)
            .raw(" [95 %]</th>");
    }
    h.raw("</tr></thead><tbody>");
    for fl in &c.per_flight {
        h.raw("<tr><td>")
            .text(&fl.log)
            .raw("</td><td class=\"num\">")
            .num(fl.kp)
            .raw("</td><td class=\"num\">")
            .text(&percent(Some(fl.fit_percent)))
            .raw("</td>");
        for n in &names {
            h.raw("<td class=\"num\">");
            if let Some(p) = fl.params.iter().find(|p| p.name == *n) {
                h.num(p.value)
                    .raw(" [")
                    .num(p.ci95[0])
                    .raw(", ")
                    .num(p.ci95[1])
                    .raw("]");
            }
            h.raw("</td>");
        }
        h.raw("</tr>");
    }
    h.raw("</tbody></table>");
    h.raw("<table id=\"").raw(id).raw("-tests\"><thead><tr><th>shared</th><th>joint</th><th>weighted mean</th><th>χ²</th><th>dof</th><th>p</th><th></th></tr></thead><tbody>");
    for t in &c.tests {
        h.raw("<tr class=\"")
            .raw(if t.consistent { "pass" } else { "fail" })
            .raw("\"><td>")
            .text(&summary::describe(&t.parameter).0)
            .raw("</td><td class=\"num\">")
            .num(t.joint)
            .raw("</td><td class=\"num\">")
            .num(t.weighted_mean)
            .raw("</td><td class=\"num\">")
            .num(t.chi2)
            .raw("</td><td class=\"num\">")
            .int(t.dof as i64)
            .raw("</td><td class=\"num\">")
            .num(t.p_value)
            .raw("</td><td>")
            .text(if t.consistent {
                "consistent"
            } else {
                "differs"
            })
            .raw("</td></tr>");
    }
    h.raw("</tbody></table><p class=\"")
        .raw(if c.consistent { "pass" } else { "fail" })
        .raw("\">")
        .text(&c.summary)
        .raw("</p>");
}

/// Quantities the result derives from the parameters (ωn, ζ, kp/m, kd/m), without intervals.
fn derived(h: &mut Html, m: &StoredModel, params: &[crate::identify::Param]) {
    let values: Vec<_> = m
        .fit
        .derived()
        .into_iter()
        .filter(|(k, _)| !params.iter().any(|p| p.name == *k))
        .collect();
    let rows = summary::named(&values);
    if !rows.is_empty() {
        h.raw("<h3>Derived</h3>");
        quantity_table(h, &rows);
    }
}

fn quantity_table(h: &mut Html, rows: &[summary::Quantity]) {
    h.raw("<table class=\"quantities\"><tbody>");
    for q in rows {
        h.raw("<tr data-param=\"")
            .text(&q.key)
            .raw("\"><td>")
            .text(&q.label)
            .raw("</td><td class=\"num\" data-value=\"");
        h.exact(q.value)
            .raw("\">")
            .num(q.value)
            .raw("</td><td>")
            .text(q.unit)
            .raw("</td></tr>");
    }
    h.raw("</tbody></table>");
}

/// Poles as `−1.519 ± 0.1647i, −3.2`.
pub fn roots_text(roots: &[faer::c64]) -> String {
    let shown: Vec<String> = roots
        .iter()
        .filter(|z| z.im >= 0.0)
        .map(|z| {
            if z.im > 0.0 {
                format!("{} ± {}i", sig(z.re), sig(z.im))
            } else {
                sig(z.re)
            }
        })
        .collect();
    if shown.is_empty() {
        "none".into()
    } else {
        shown.join(", ")
    }
}

fn theory_section(h: &mut Html, m: &StoredModel, theory: Option<&Theory>) {
    h.raw("<section id=\"theory\"><h2>Theoretical model beside the identified one</h2>");
    let Some(t) = theory else {
        let why = if !m.kind().is_fitted() {
            "This model is itself a theoretical one."
        } else {
            "A free transfer-function fit has no physical model to set beside it."
        };
        h.raw("<p>").text(why).raw("</p></section>");
        return;
    };
    h.raw("<p>")
        .text(&t.description)
        .raw("</p><table><thead><tr><th></th><th>identified</th><th>")
        .text(&t.name)
        .raw("</th></tr></thead><tbody>");
    for q in &t.params {
        let fitted = m.fit.identified(&q.key);
        h.raw("<tr><td>")
            .text(&q.label)
            .raw(if q.unit.is_empty() { "" } else { " (" })
            .text(q.unit)
            .raw(if q.unit.is_empty() { "" } else { ")" });
        h.raw("</td><td class=\"num\">")
            .text(&fitted.map_or("—".into(), sig))
            .raw("</td><td class=\"num\">")
            .num(q.value)
            .raw("</td></tr>");
    }
    let rational = m.fit.rational_part();
    let in_loop = m.fit.delay_in_loop();
    system_rows(h, &rational, m.fit.delay(), in_loop, &t.tf);
    h.raw("</tbody></table></section>");
}

fn system_rows(
    h: &mut Html,
    identified: &TransferFunction,
    delay: f64,
    in_loop: bool,
    theory: &TransferFunction,
) {
    let rows: [(&str, String, String); 4] = [
        (
            "poles",
            roots_text(&identified.poles()),
            roots_text(&theory.poles()),
        ),
        (
            "zeros",
            roots_text(&identified.zeros()),
            roots_text(&theory.zeros()),
        ),
        ("DC gain", sig(identified.dc_gain()), sig(theory.dc_gain())),
        ("delay (s)", sig(delay), sig(theory.delay())),
    ];
    for (name, a, b) in rows {
        h.raw("<tr><td>")
            .text(name)
            .raw("</td><td class=\"num\">")
            .text(&a)
            .raw("</td><td class=\"num\">")
            .text(&b)
            .raw("</td></tr>");
    }
    // A delay inside the loop is not an input delay of the closed loop: say so instead.
    let shown = if in_loop {
        identified.clone()
    } else {
        identified
            .delayed(delay)
            .unwrap_or_else(|_| identified.clone())
    };
    h.raw("<tr><td>system</td><td><code>")
        .text(&shown.to_matlab())
        .raw("</code>");
    if in_loop && delay > 0.0 {
        h.raw(" with the delay of ")
            .num(delay)
            .raw(" s inside the loop");
    }
    h.raw("</td><td><code>")
        .text(&theory.to_matlab())
        .raw("</code></td></tr>");
}

fn compare_form(h: &mut Html, d: &PageData) {
    let own = d.model.sources.iter().find(|s| s.log_id.is_some());
    let own_id = own.and_then(|s| s.log_id);
    h.raw("<section><h2>Compare with other models on a log</h2><form action=\"/compare\" method=\"get\" id=\"compare-form\">");
    h.raw("<label>log <select name=\"log\">");
    // The model's own log, first when it is older than the logs listed.
    if let Some(own) = own.filter(|s| !d.recent_logs.iter().any(|l| Some(l.id) == s.log_id)) {
        log_option(h, own_id.unwrap_or_default(), &own.name, true);
    }
    for log in &d.recent_logs {
        log_option(h, log.id, &log.name, Some(log.id) == own_id);
    }
    h.raw("</select></label><fieldset><legend>models</legend>");
    if !d.recent_models.iter().any(|o| o.id == d.model.id) {
        model_check(h, &d.model, true);
    }
    for other in &d.recent_models {
        model_check(h, other, other.id == d.model.id);
    }
    h.raw("</fieldset><button type=\"submit\">Compare</button></form></section>");
}

fn model_check(h: &mut Html, m: &StoredModel, checked: bool) {
    h.raw("<label class=\"check\"><input type=\"checkbox\" name=\"models\" value=\"")
        .int(m.id);
    h.raw(if checked { "\" checked> " } else { "\"> " });
    h.int(m.id)
        .raw(": ")
        .text(&m.name)
        .raw(" (")
        .text(m.kind().as_str())
        .raw(")</label>");
}
