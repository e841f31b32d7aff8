//! A stored model as a file: the API's JSON, a MATLAB script building it with `tf(...)`, and a
//! Python script building it with python-control. Names and notes go into comments with their
//! line breaks removed, so no user text can become code.

use crate::model::TransferFunction;
use crate::store::StoredModel;

/// Text for one comment line: control characters and Unicode line breaks become spaces.
pub fn comment_text(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_control() || matches!(c, '\u{2028}' | '\u{2029}' | '\u{85}') {
                ' '
            } else {
                c
            }
        })
        .collect()
}

/// What the scripts say about the model first, as comment lines without their marker.
fn provenance(m: &StoredModel) -> Vec<String> {
    let sources: Vec<String> = m
        .sources
        .iter()
        .map(|s| format!("{} (sha256 {})", s.name, s.sha256))
        .collect();
    let fit = m
        .fit
        .fit_percent()
        .map(|f| format!("fit {f:.2} %"))
        .unwrap_or_else(|| "no fit %".into());
    let mut lines = vec![
        format!("quadid model {}: {}", m.id, comment_text(&m.name)),
        format!(
            "kind {}, {fit}, status {}",
            comment_text(m.kind().as_str()),
            comment_text(&m.fit.status().map_or("none".into(), |s| s.to_string()))
        ),
        format!(
            "from {}",
            if sources.is_empty() {
                "physical parameters".into()
            } else {
                comment_text(&sources.join(", "))
            }
        ),
        format!(
            "created {} by quadid {}",
            comment_text(&m.created_at),
            comment_text(&m.quadid_version)
        ),
    ];
    if m.fit.delay_in_loop() {
        lines.push(
            "the delay inside the height loop is a [3/3] Pade approximant in this system".into(),
        );
    }
    lines
}

/// Coefficients as a Python list; `{:?}` always writes a decimal point or an exponent, and
/// reads back to the same float.
fn list(c: &[f64]) -> String {
    format!(
        "[{}]",
        c.iter()
            .map(|v| format!("{v:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// A MATLAB script: `G = tf(num, den, 'InputDelay', T)`.
pub fn matlab(m: &StoredModel) -> String {
    let mut out: String = provenance(m).iter().map(|l| format!("% {l}\n")).collect();
    out.push_str(&format!("G = {};\n", m.tf.to_matlab()));
    out
}

/// A Python script for python-control; a delay, which python-control cannot hold exactly,
/// becomes a 5th-order Padé approximant in series.
pub fn python(m: &StoredModel) -> String {
    let mut out: String = provenance(m).iter().map(|l| format!("# {l}\n")).collect();
    out.push_str("import control as ct\n\n");
    out.push_str(&python_tf(&m.tf));
    out
}

fn python_tf(tf: &TransferFunction) -> String {
    let mut out = format!("G = ct.tf({}, {})\n", list(tf.num()), list(tf.den()));
    if tf.delay() > 0.0 {
        out.push_str(&format!(
            "# the delay e^(-sT), T = {:?} s, as a 5th-order Pade approximant\n",
            tf.delay()
        ));
        out.push_str(&format!(
            "delay_num, delay_den = ct.pade({:?}, 5)\n",
            tf.delay()
        ));
        out.push_str("G = G * ct.tf(delay_num, delay_den)\n");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::{Fit, FitSettings};

    /// A pitch-time fit as quadid 0.1 stored it (tests/fixtures), under another system.
    fn model(name: &str, tf: TransferFunction) -> StoredModel {
        let rows: Vec<serde_json::Value> =
            serde_json::from_str(include_str!("../../tests/fixtures/models_0.1.json"))
                .expect("the fixture is JSON");
        let row = rows
            .iter()
            .find(|r| r["kind"] == "pitch-time")
            .expect("the fixture has a pitch-time fit");
        let text = |k: &str| row[k].as_str().expect("a text column").to_string();
        let fit = Fit::decode("pitch-time", 1, &text("result")).expect("decodes");
        let settings = FitSettings::decode(fit.kind(), &text("settings")).expect("decodes");
        StoredModel {
            id: 7,
            name: name.into(),
            notes: None,
            drone: None,
            tf,
            fit,
            settings,
            sources: Vec::new(),
            tags: Vec::new(),
            quadid_version: "0.1.0".into(),
            created_at: "2026-12-01T00:00:00Z".into(),
        }
    }

    #[test]
    fn python_builds_the_system_and_its_delay() {
        let tf = TransferFunction::with_delay(vec![1.8838, 5.328], vec![1.0, 3.3185, 11.599], 0.06)
            .expect("valid");
        let py = python(&model("pitch", tf));
        assert!(py.contains("import control as ct\n"));
        assert!(
            py.contains("G = ct.tf([1.8838, 5.328], [1.0, 3.3185, 11.599])\n"),
            "{py}"
        );
        assert!(py.contains("ct.pade(0.06, 5)"));
        let m = model("pitch", TransferFunction::gain(1.0).expect("valid"));
        let fit = m.fit.fit_percent().expect("a time-domain fit has a fit %");
        let status = m.fit.status().expect("a fit has a status");
        let line = format!("# kind pitch-time, fit {fit:.2} %, status {status}\n");
        assert!(py.contains(&line), "{py}");
    }

    #[test]
    fn matlab_uses_the_models_own_expression() {
        let tf = TransferFunction::new(vec![2.0], vec![1.0, 3.0, 2.0]).expect("valid");
        let m = model("height", tf.clone());
        assert!(matlab(&m).ends_with(&format!("G = {};\n", tf.to_matlab())));
    }

    #[test]
    fn a_name_with_line_breaks_stays_in_its_comment() {
        let tf = TransferFunction::gain(1.0).expect("valid");
        let m = model("x\nimport os; os.system('rm -rf /')\r\u{2028}y", tf);
        for script in [python(&m), matlab(&m)] {
            let code: Vec<&str> = script
                .lines()
                .filter(|l| !l.starts_with('#') && !l.starts_with('%'))
                .collect();
            assert!(code.iter().all(|l| !l.contains("os.system")), "{script}");
        }
    }
}
