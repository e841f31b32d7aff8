//! What a fit takes from its logs' metadata when the request leaves it out: the columns the log
//! was uploaded with as `input` and `output`, its reference schedule, the kp it was flown with.
//! A typed merge over the options: the request's own values always win.

use super::{HeightOptions, PitchSineOptions, PitchTimeOptions, TfOptions};
use crate::log::LogMeta;

/// Which options a request set itself (by their names in the API and the CLI).
pub trait Given {
    fn has(&self, option: &str) -> bool;
}

impl<F: Fn(&str) -> bool> Given for F {
    fn has(&self, option: &str) -> bool {
        self(option)
    }
}

/// Options that default from the logs' metadata.
pub trait FromLogMeta {
    /// Fills the options the request did not set from `metas` (the first log's mapping and
    /// schedule; every log's kp, when every log has one).
    fn fill_from_meta(&mut self, given: &dyn Given, metas: &[&LogMeta]);
    /// The log's time column the options name.
    fn time_column(&mut self) -> &mut String;
}

/// The mapped `input` and `output` columns of the first log, where the request set none.
fn columns(input: &mut String, output: &mut String, given: &dyn Given, metas: &[&LogMeta]) {
    let Some(first) = metas.first() else { return };
    for (role, field) in [("input", input), ("output", output)] {
        if let (false, Some(column)) = (given.has(role), first.column(role)) {
            *field = column.to_string();
        }
    }
}

impl FromLogMeta for HeightOptions {
    fn fill_from_meta(&mut self, given: &dyn Given, metas: &[&LogMeta]) {
        columns(&mut self.input, &mut self.output, given, metas);
        if !given.has("reference") {
            if let Some(s) = metas.first().and_then(|m| m.reference.as_ref()) {
                self.reference = Some(s.clone());
            }
        }
        if !given.has("kp") {
            if let Some(kp) = metas.iter().map(|m| m.kp).collect::<Option<Vec<f64>>>() {
                self.kp = kp;
            }
        }
    }
    fn time_column(&mut self) -> &mut String {
        &mut self.time
    }
}

impl FromLogMeta for TfOptions {
    fn fill_from_meta(&mut self, given: &dyn Given, metas: &[&LogMeta]) {
        columns(&mut self.input, &mut self.output, given, metas);
        if !given.has("reference") {
            if let Some(s) = metas.first().and_then(|m| m.reference.as_ref()) {
                self.reference = Some(s.clone());
            }
        }
    }
    fn time_column(&mut self) -> &mut String {
        &mut self.time
    }
}

impl FromLogMeta for PitchSineOptions {
    fn fill_from_meta(&mut self, given: &dyn Given, metas: &[&LogMeta]) {
        columns(&mut self.input, &mut self.output, given, metas);
    }
    fn time_column(&mut self) -> &mut String {
        &mut self.time
    }
}

impl FromLogMeta for PitchTimeOptions {
    fn fill_from_meta(&mut self, given: &dyn Given, metas: &[&LogMeta]) {
        columns(&mut self.input, &mut self.output, given, metas);
    }
    fn time_column(&mut self) -> &mut String {
        &mut self.time
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn meta(kp: Option<f64>) -> LogMeta {
        LogMeta {
            kp,
            mapping: BTreeMap::from([("output".to_string(), "alt".to_string())]),
            reference: Some("0@0,1@5".parse().expect("a schedule")),
            ..LogMeta::default()
        }
    }

    #[test]
    fn what_the_request_sets_wins_and_the_rest_comes_from_the_logs() {
        let (a, b) = (meta(Some(1.0)), meta(Some(2.4)));
        let mut o = HeightOptions::default();
        o.fill_from_meta(&|k: &str| k == "input", &[&a, &b]);
        assert_eq!((o.input.as_str(), o.output.as_str()), ("h_ref", "alt"));
        assert_eq!(o.kp, vec![1.0, 2.4]);
        assert_eq!(
            o.reference.map(|s| s.to_string()).as_deref(),
            Some("0@0,1@5")
        );

        let mut given = HeightOptions {
            kp: vec![3.0],
            output: "h".into(),
            ..HeightOptions::default()
        };
        given.fill_from_meta(&|k: &str| ["kp", "output", "reference"].contains(&k), &[&a]);
        assert_eq!(
            (given.kp, given.output, given.reference),
            (vec![3.0], "h".into(), None)
        );

        // A kp on only some of the logs is no kp list: the fit then asks for one.
        let mut partial = HeightOptions::default();
        partial.fill_from_meta(&|_: &str| false, &[&a, &meta(None)]);
        assert!(partial.kp.is_empty());
    }
}
