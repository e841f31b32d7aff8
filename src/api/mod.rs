//! The service's request bodies as the core reads them: each route's JSON decoded into its
//! type, and every check that needs only the body (ids bounded and unique, ranges, the size of
//! a generated signal) made before anything is allocated or computed.
//!
//! The routes of `http` read their bodies through [`decode`] and these types and nothing else,
//! and the fuzz target `request_body` (replayed on stable by `tests/fuzz_replay.rs`) feeds
//! arbitrary bytes through the same functions: what the fuzzer tries is what a client's request
//! meets. An upload's metadata fields are read here too ([`parse_meta`]). What needs the store
//! (does the log exist, which columns it has) stays with the routes.

pub mod limits;
mod upload;

pub use upload::{parse_mapping, parse_meta, UploadFields};

use crate::identify::pitch::FreqPoint;
use crate::identify::{
    HeightOptions, PitchSineOptions, PitchTableOptions, PitchTimeOptions, TfOptions, TheorySpec,
};
use crate::log::ReferenceSchedule;
use crate::simulate::{pulse_input, sine_input, time_grid};
use limits::{
    check_grid, check_ids, check_points, over_limit, MAX_IDS, MAX_ITERATIONS, MAX_LAGS, MAX_ORDER,
    MAX_TAGS, MAX_TAG_CHARS,
};
use serde::de::DeserializeOwned;
use serde::Deserialize;
use serde_json::{Map, Value};
use std::collections::BTreeSet;

/// A request the service refuses (a 400): a code for programs and a message naming what is
/// wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct RequestError {
    pub code: &'static str,
    pub message: String,
}

impl RequestError {
    pub fn new(code: &'static str, message: impl Into<String>) -> Self {
        Self {
            code,
            message: message.into(),
        }
    }
}

/// A JSON request body read into `T`.
///
/// Every body of the API is an object: anything else is refused here, since serde would
/// otherwise read an array into a struct field by field. An error names the line, column and
/// field (as axum's own `Json` does). JSON Schema counts `3.0` as an integer and serde does
/// not, so a body that fails to read is read again with every integral number written as an
/// integer (floats take integers too, so nothing else changes); if that does not help, the
/// first error stands.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, RequestError> {
    let first = bytes.iter().find(|b| !b.is_ascii_whitespace());
    if first.is_some_and(|b| *b != b'{') {
        return Err(RequestError::new(
            "invalid_json",
            "the body must be a JSON object",
        ));
    }
    from_slice(bytes).or_else(|e| integral_floats_as_integers(bytes).ok_or(e))
}

/// serde_json with the path of a bad field, worded as axum words its JSON rejections.
fn from_slice<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, RequestError> {
    use serde_json::error::Category;
    let syntax = |e: &dyn std::fmt::Display| {
        RequestError::new(
            "invalid_json",
            format!("Failed to parse the request body as JSON: {e}"),
        )
    };
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value: T =
        serde_path_to_error::deserialize(&mut de).map_err(|e| match e.inner().classify() {
            Category::Data => RequestError::new(
                "invalid_json",
                format!("Failed to deserialize the JSON body into the target type: {e}"),
            ),
            Category::Syntax | Category::Eof | Category::Io => syntax(&e),
        })?;
    de.end().map_err(|e| syntax(&e))?;
    Ok(value)
}

fn integral_floats_as_integers<T: DeserializeOwned>(bytes: &[u8]) -> Option<T> {
    fn fix(v: &mut Value) -> bool {
        match v {
            Value::Number(n) if !(n.is_i64() || n.is_u64()) => {
                let Some(x) = n.as_f64() else { return false };
                if x.fract() == 0.0 && x.abs() < 9.0e15 {
                    *v = Value::from(x as i64);
                    return true;
                }
                false
            }
            Value::Array(items) => items.iter_mut().fold(false, |a, i| fix(i) | a),
            Value::Object(map) => map.values_mut().fold(false, |a, i| fix(i) | a),
            _ => false,
        }
    }
    let mut value: Value = serde_json::from_slice(bytes).ok()?;
    fix(&mut value).then_some(())?;
    serde_json::from_value(value).ok()
}

/// A text field given blank is not given.
fn text(t: Option<String>) -> Option<String> {
    t.filter(|t| !t.trim().is_empty())
}

/// A log id as JSON writes it: an integer, or a float with no fraction (`3.0`), which JSON
/// Schema counts as an integer too.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogId(pub i64);

impl<'de> Deserialize<'de> for LogId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Value::deserialize(d)?;
        v.as_i64()
            .or_else(|| {
                let x = v.as_f64()?;
                (x.fract() == 0.0 && x.abs() < 9.0e15).then_some(x as i64)
            })
            .map(LogId)
            .ok_or_else(|| serde::de::Error::custom(format!("expected an integer id, got {v}")))
    }
}

/// `log_id` first, then `log_ids`, as every route that takes logs reads them.
fn log_ids(log_id: Option<LogId>, log_ids: Option<&[LogId]>) -> Vec<i64> {
    log_id
        .iter()
        .chain(log_ids.into_iter().flatten())
        .map(|i| i.0)
        .collect()
}

// ---------------------------------------------------------------------------------------------
// The fit routes (`/api/fits/*`)

/// What every fit route takes beside the fit's own options.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Envelope {
    log_id: Option<LogId>,
    log_ids: Option<Vec<LogId>>,
    name: Option<String>,
    notes: Option<String>,
    /// Read by the route before the body is parsed (it picks the answer's shape).
    #[serde(rename = "async")]
    _queue: Option<bool>,
    each: Option<bool>,
    table: Option<InlineTable>,
    table_csv: Option<String>,
}

/// The fields of [`Envelope`], by which a body is split from the fit's options.
const ENVELOPE: [&str; 8] = [
    "log_id",
    "log_ids",
    "name",
    "notes",
    "async",
    "each",
    "table",
    "table_csv",
];

/// A frequency table given inline, named `inline table` unless it says otherwise.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InlineTable {
    #[serde(default = "inline_table")]
    pub name: String,
    pub points: Vec<FreqPoint>,
}

fn inline_table() -> String {
    "inline table".into()
}

/// A fit route's body: the data (`log_id`, `log_ids`, or a table), the stored model's `name`
/// and `notes`, how to run it (`each`), and the fit's own options, not yet read (their type
/// is the route's: see [`FitBody::options`]). A `null` field is a field not given.
#[derive(Debug, Clone)]
pub struct FitBody {
    /// `log_id` first, then `log_ids`; at most [`MAX_IDS`], none repeated.
    pub log_ids: Vec<i64>,
    pub name: Option<String>,
    pub notes: Option<String>,
    pub each: bool,
    pub table: Option<InlineTable>,
    pub table_csv: Option<String>,
    /// The fit's options as given.
    pub options: Map<String, Value>,
}

impl FitBody {
    /// Splits a body into the envelope's fields, checked, and the fit's options.
    pub fn parse(body: Value) -> Result<Self, RequestError> {
        let Value::Object(body) = body else {
            return Err(RequestError::new(
                "invalid_body",
                "the body must be a JSON object of fit options",
            ));
        };
        let (envelope, options): (Map<String, Value>, Map<String, Value>) = body
            .into_iter()
            .filter(|(_, v)| !v.is_null())
            .partition(|(k, _)| ENVELOPE.contains(&k.as_str()));
        let e: Envelope = serde_json::from_value(Value::Object(envelope))
            .map_err(|e| RequestError::new("invalid_body", e.to_string()))?;
        let log_ids = log_ids(e.log_id, e.log_ids.as_deref());
        check_ids("log_ids", &log_ids)?;
        Ok(Self {
            log_ids,
            name: text(e.name),
            notes: text(e.notes),
            each: e.each.unwrap_or(false),
            table: e.table,
            table_csv: e.table_csv,
            options,
        })
    }

    /// The names of the options the body gave.
    pub fn given(&self) -> BTreeSet<String> {
        self.options.keys().cloned().collect()
    }

    /// The fit's options as `O` (unknown ones refused by name), within the service's limits.
    pub fn options<O: DeserializeOwned + FitLimits>(&self) -> Result<O, RequestError> {
        let options: O = serde_json::from_value(Value::Object(self.options.clone()))
            .map_err(|e| RequestError::new("invalid_option", e.to_string()))?;
        options.check_limits()?;
        Ok(options)
    }
}

/// The iterations and model orders a fit's options ask for, against the service's limits.
pub trait FitLimits {
    fn check_limits(&self) -> Result<(), RequestError>;
}

fn check_iterations(n: usize) -> Result<(), RequestError> {
    match n > MAX_ITERATIONS {
        true => Err(over_limit("max_iterations", n, MAX_ITERATIONS)),
        false => Ok(()),
    }
}

impl FitLimits for HeightOptions {
    fn check_limits(&self) -> Result<(), RequestError> {
        if self.kp.len() > MAX_IDS {
            let found = format!("{} values", self.kp.len());
            return Err(over_limit("kp", found, MAX_IDS));
        }
        check_iterations(self.max_iterations)
    }
}

impl FitLimits for TfOptions {
    fn check_limits(&self) -> Result<(), RequestError> {
        for (key, n) in [("poles", self.poles), ("zeros", self.zeros)] {
            if n > MAX_ORDER {
                return Err(over_limit(key, n, MAX_ORDER));
            }
        }
        check_iterations(self.max_iterations)
    }
}

impl FitLimits for PitchSineOptions {
    fn check_limits(&self) -> Result<(), RequestError> {
        check_iterations(self.max_iterations)
    }
}

impl FitLimits for PitchTimeOptions {
    fn check_limits(&self) -> Result<(), RequestError> {
        check_iterations(self.max_iterations)
    }
}

impl FitLimits for PitchTableOptions {
    fn check_limits(&self) -> Result<(), RequestError> {
        check_iterations(self.max_iterations)
    }
}

// ---------------------------------------------------------------------------------------------
// The models (`/api/models`)

/// `POST /api/models/theory`: a model from the report's formulas, and what is said of it.
#[derive(Debug, Clone)]
pub struct TheoryRequest {
    pub name: Option<String>,
    pub notes: Option<String>,
    pub drone: Option<String>,
    pub theory: TheorySpec,
}

impl TheoryRequest {
    /// `kind` (`height` or `pitch`) and its parameters, beside `name`, `notes` and `drone`.
    /// Unknown fields are refused, so a misspelt gain is not ignored.
    pub fn parse(body: Value) -> Result<Self, RequestError> {
        /// What the request says of the model beside the system it describes.
        #[derive(Deserialize)]
        struct About {
            name: Option<String>,
            notes: Option<String>,
            drone: Option<String>,
        }
        let invalid = |e: serde_json::Error| RequestError::new("invalid_body", e.to_string());
        let Value::Object(body) = body else {
            return Err(RequestError::new(
                "invalid_body",
                "the body must be a JSON object",
            ));
        };
        let (about, system): (Map<String, Value>, Map<String, Value>) = body
            .into_iter()
            .partition(|(k, _)| ["name", "notes", "drone"].contains(&k.as_str()));
        let about: About = serde_json::from_value(Value::Object(about)).map_err(invalid)?;
        let theory = serde_json::from_value(Value::Object(system)).map_err(invalid)?;
        Ok(Self {
            name: text(about.name),
            notes: text(about.notes),
            drone: text(about.drone),
            theory,
        })
    }
}

/// `PATCH /api/models/{id}`: what a stored model's owner may change.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelPatch {
    pub name: Option<String>,
    pub notes: Option<String>,
    /// Replaces the model's tags.
    pub tags: Option<Vec<String>>,
}

impl ModelPatch {
    /// The patch checked: a name not blank, tags trimmed, sorted and without repeats, each 1 to
    /// [`MAX_TAG_CHARS`] characters without control characters, at most [`MAX_TAGS`].
    pub fn checked(mut self) -> Result<Self, RequestError> {
        if self.name.as_deref().is_some_and(|n| n.trim().is_empty()) {
            return Err(RequestError::new(
                "invalid_name",
                "a model's name cannot be blank",
            ));
        }
        if let Some(tags) = self.tags.take() {
            self.tags = Some(normalise_tags(tags)?);
        }
        Ok(self)
    }
}

fn normalise_tags(tags: Vec<String>) -> Result<Vec<String>, RequestError> {
    let bad = |m: String| RequestError::new("invalid_tag", m);
    if tags.len() > MAX_TAGS {
        return Err(bad(format!("tags: at most {MAX_TAGS}, got {}", tags.len())));
    }
    let mut out: Vec<String> = Vec::with_capacity(tags.len());
    for t in tags {
        let t = t.trim().to_string();
        if t.is_empty() || t.chars().count() > MAX_TAG_CHARS || t.chars().any(char::is_control) {
            return Err(bad(format!(
                "tags: each must be 1 to {MAX_TAG_CHARS} characters without control characters, got {t:?}"
            )));
        }
        out.push(t);
    }
    out.sort();
    out.dedup();
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// Simulation, comparison, validation

fn one() -> f64 {
    1.0
}

/// The input signal of a simulation.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Input {
    Step {
        #[serde(default = "one")]
        amplitude: f64,
        #[serde(default)]
        start: f64,
    },
    Pulse {
        #[serde(default = "one")]
        amplitude: f64,
        #[serde(default)]
        start: f64,
        width: f64,
    },
    Sine {
        #[serde(default = "one")]
        amplitude: f64,
        omega: f64,
        #[serde(default)]
        phase: f64,
    },
    Series {
        time: Vec<f64>,
        values: Vec<f64>,
    },
    Log(LogInput),
}

/// A stored log's signals; the columns default to the log's mapping (`input`, `output`) and
/// the input to its reference schedule.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogInput {
    pub log_id: i64,
    pub input: Option<String>,
    pub output: Option<String>,
    pub window: Option<[f64; 2]>,
}

/// `POST /api/models/{id}/simulate`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulateRequest {
    pub input: Input,
    /// End of the time grid in seconds (generated inputs only; default 10).
    pub t_end: Option<f64>,
    /// Step of the time grid in seconds (generated inputs only; default t_end / 1000).
    pub dt: Option<f64>,
    /// A confidence level (%): the band of the response beside it (`lower`, `upper`).
    pub ci: Option<f64>,
}

/// A generated input: its time grid and its values.
pub type Signal = (Vec<f64>, Vec<f64>);

impl SimulateRequest {
    /// Time and input of a generated signal (a step, pulse or sinusoid on the time grid, or a
    /// series as given), checked and bounded before it is made; `None` for a log's input,
    /// which the store holds.
    pub fn generated(&self) -> Result<Option<Signal>, RequestError> {
        // The grid of the step, pulse and sinusoid, bounded before it is made.
        let grid = || {
            let t_end = self.t_end.unwrap_or(10.0);
            let dt = self.dt.unwrap_or(t_end / 1000.0);
            check_grid(t_end, dt).map(|()| time_grid(t_end, dt))
        };
        let signal = match self.input {
            Input::Log(_) => return Ok(None),
            Input::Series {
                ref time,
                ref values,
            } => {
                check_points("input.time", time.len())?;
                check_points("input.values", values.len())?;
                (time.clone(), values.clone())
            }
            Input::Step { amplitude, start } => {
                let t = grid()?;
                let u = t
                    .iter()
                    .map(|&x| if x >= start { amplitude } else { 0.0 })
                    .collect();
                (t, u)
            }
            Input::Pulse {
                amplitude,
                start,
                width,
            } => {
                let t = grid()?;
                let u = pulse_input(&t, start, width, amplitude);
                (t, u)
            }
            Input::Sine {
                amplitude,
                omega,
                phase,
            } => {
                let t = grid()?;
                let u = sine_input(&t, amplitude, omega, phase);
                (t, u)
            }
        };
        Ok(Some(signal))
    }
}

/// `POST /api/compare`: several stored models on one stored log.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompareRequest {
    pub log_id: i64,
    /// At least one and at most [`MAX_IDS`], none repeated (see [`CompareRequest::check`]).
    pub model_ids: Vec<i64>,
    pub input: Option<String>,
    pub output: Option<String>,
    pub window: Option<[f64; 2]>,
}

impl CompareRequest {
    /// At least one model, at most [`MAX_IDS`], none twice.
    pub fn check(&self) -> Result<(), RequestError> {
        if self.model_ids.is_empty() {
            let message = "model_ids must name at least one model";
            return Err(RequestError::new("no_models", message));
        }
        check_ids("model_ids", &self.model_ids)
    }
}

/// `POST /api/models/{id}/validate`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValidateRequest {
    log_id: Option<LogId>,
    log_ids: Option<Vec<LogId>>,
    /// The gain the logs were flown with; default each log's own (its metadata), else the
    /// model's.
    pub kp: Option<f64>,
    pub window: Option<[f64; 2]>,
    pub input: Option<String>,
    pub output: Option<String>,
    pub reference: Option<ReferenceSchedule>,
    /// The lags of the correlation tests (1 to [`MAX_LAGS`]), by default
    /// [`crate::identify::validate::DEFAULT_LAGS`].
    lags: Option<usize>,
}

impl ValidateRequest {
    /// The logs to validate on (`log_id` first, then `log_ids`) and the lags, checked: at least
    /// one log, at most [`MAX_IDS`], none twice; `kp` finite and above 0.
    pub fn check(&self) -> Result<(Vec<i64>, usize), RequestError> {
        let ids = log_ids(self.log_id, self.log_ids.as_deref());
        if ids.is_empty() {
            return Err(RequestError::new(
                "no_logs",
                "name the logs to validate on with log_id or log_ids",
            ));
        }
        check_ids("log_ids", &ids)?;
        let lags = self.lags.unwrap_or(crate::identify::validate::DEFAULT_LAGS);
        if lags == 0 || lags > MAX_LAGS {
            return Err(RequestError::new(
                "invalid_option",
                format!("lags: must be 1 to {MAX_LAGS}, got {lags}"),
            ));
        }
        if let Some(kp) = self.kp.filter(|k| !(k.is_finite() && *k > 0.0)) {
            return Err(RequestError::new(
                "invalid_option",
                format!("kp: must be finite and > 0, got {kp}"),
            ));
        }
        Ok((ids, lags))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_body_that_is_not_an_object_is_refused_and_integral_floats_are_integers() {
        let e = decode::<CompareRequest>(b" [1, 2]").expect_err("an array");
        assert_eq!(e.message, "the body must be a JSON object");
        let r: CompareRequest = decode(br#"{"log_id": 3.0, "model_ids": [1, 2e0]}"#).unwrap();
        assert_eq!((r.log_id, r.model_ids), (3, vec![1, 2]));
        let e = decode::<CompareRequest>(br#"{"log_id": 3.5, "model_ids": [1]}"#).unwrap_err();
        assert!(e.message.contains("log_id"), "{}", e.message);
        let e = decode::<CompareRequest>(br#"{"log_id": 1, "model_ids": [1]} x"#).unwrap_err();
        assert!(
            e.message
                .starts_with("Failed to parse the request body as JSON: trailing"),
            "{}",
            e.message
        );
    }

    #[test]
    fn a_fit_body_splits_its_envelope_from_the_options() {
        let body = serde_json::json!({
            "log_ids": [2, 3], "log_id": 1, "name": " ", "kp": 0.5, "window": null
        });
        let b = FitBody::parse(body).unwrap();
        assert_eq!(b.log_ids, vec![1, 2, 3]);
        assert_eq!(b.name, None);
        assert_eq!(b.given(), BTreeSet::from(["kp".to_string()]));
        let e = FitBody::parse(serde_json::json!({"log_ids": [1, 1]})).unwrap_err();
        assert_eq!(e.code, "duplicate_id");
        let e = FitBody::parse(serde_json::json!({"max_iterations": 5000}))
            .unwrap()
            .options::<TfOptions>()
            .unwrap_err();
        assert_eq!(e.code, "over_limit");
    }

    #[test]
    fn a_generated_signal_is_bounded_before_it_is_made() {
        let step: SimulateRequest =
            decode(br#"{"input": {"type": "step", "start": 0.5}, "t_end": 1, "dt": 0.25}"#)
                .unwrap();
        let (t, u) = step.generated().unwrap().unwrap();
        assert_eq!(t, vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(u, vec![0.0, 0.0, 1.0, 1.0, 1.0]);
        let huge: SimulateRequest =
            decode(br#"{"input": {"type": "sine", "omega": 1}, "t_end": 1e12, "dt": 1e-9}"#)
                .unwrap();
        assert_eq!(huge.generated().unwrap_err().code, "over_limit");
    }

    #[test]
    fn tags_are_trimmed_sorted_and_bounded() {
        let p = ModelPatch {
            tags: Some(vec![" b".into(), "a".into(), "b".into()]),
            ..ModelPatch::default()
        };
        assert_eq!(p.checked().unwrap().tags.unwrap(), vec!["a", "b"]);
        let many = ModelPatch {
            tags: Some((0..=MAX_TAGS).map(|i| i.to_string()).collect()),
            ..ModelPatch::default()
        };
        assert_eq!(many.checked().unwrap_err().code, "invalid_tag");
    }
}
