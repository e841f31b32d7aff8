//! `/api/fits/*`: the identification fits on stored logs (or an inline frequency table), run on
//! the bounded compute pool, each result stored as a model with its provenance.
//!
//! A request body is the CLI's options under the same names, plus `log_id` or `log_ids`, and
//! optionally `name` and `notes` for the stored model. Options the body leaves out are taken
//! from the logs' metadata where it has them (`input`, `output` from the column mapping,
//! `reference`, `kp`), then from the fit's own defaults.

use super::error::AppError;
use super::extract::{take_text, Json};
use super::limits::{check_ids, over_limit, MAX_IDS, MAX_ITERATIONS, MAX_ORDER};
use super::logs::{load_flight_log, load_log};
use super::models::store_models;
use super::{AppResult, AppState};
pub use crate::identify::FitKind;
use crate::identify::{
    self, Fit, FitSettings, FrequencyTable, HeightFit, IdentifyError, PitchFit, TfFit,
};
use crate::log::FlightLog;
use crate::store::{self, ModelSource, NewModel, StoredLog};
use axum::extract::State;
use axum::response::Response;
use serde::de::DeserializeOwned;
use serde_json::{Map, Value};

impl From<IdentifyError> for AppError {
    fn from(e: IdentifyError) -> Self {
        let code = e.code();
        match e {
            IdentifyError::InvalidOption { .. }
            | IdentifyError::Table { .. }
            | IdentifyError::Log(_) => AppError::invalid(code, e.to_string()),
            _ => AppError::Unprocessable {
                code,
                message: e.to_string(),
            },
        }
    }
}

/// A fit result of a route, as the one fit type the store keeps.
trait IntoFit {
    fn into_fit(self) -> Fit;
}

impl IntoFit for HeightFit {
    fn into_fit(self) -> Fit {
        Fit::Height(self)
    }
}

impl IntoFit for PitchFit {
    fn into_fit(self) -> Fit {
        match self.kind {
            FitKind::PitchTable => Fit::PitchTable(self),
            _ => Fit::PitchSine(self),
        }
    }
}

impl IntoFit for TfFit {
    fn into_fit(self) -> Fit {
        match self.kind {
            FitKind::PitchTime => Fit::PitchTime(self),
            _ => Fit::Tf(self),
        }
    }
}

/// The request envelope around the options.
struct FitRequest {
    log_ids: Vec<i64>,
    name: Option<String>,
    notes: Option<String>,
    table: Option<Value>,
    table_csv: Option<String>,
    options: Map<String, Value>,
}

fn parse_request(body: Value) -> AppResult<FitRequest> {
    let Value::Object(mut body) = body else {
        return Err(AppError::invalid(
            "invalid_body",
            "the body must be a JSON object of fit options",
        ));
    };
    let bad_ids = || {
        AppError::invalid(
            "invalid_body",
            "log_id must be an integer and log_ids an array of integers",
        )
    };
    let mut log_ids: Vec<i64> = match body.remove("log_ids") {
        None | Some(Value::Null) => Vec::new(),
        Some(Value::Array(ids)) => ids
            .iter()
            .map(id_of)
            .collect::<Option<_>>()
            .ok_or_else(bad_ids)?,
        Some(_) => return Err(bad_ids()),
    };
    if let Some(v) = body.remove("log_id").filter(|v| !v.is_null()) {
        log_ids.insert(0, id_of(&v).ok_or_else(bad_ids)?);
    }
    check_ids("log_ids", &log_ids)?;
    check_option_bounds(&body)?;
    Ok(FitRequest {
        log_ids,
        name: take_text(&mut body, "name")?,
        notes: take_text(&mut body, "notes")?,
        table: body.remove("table"),
        table_csv: take_text(&mut body, "table_csv")?,
        options: body,
    })
}

/// An id as JSON writes it: an integer, or a float with no fraction (`3.0`), which JSON
/// Schema counts as an integer too.
fn id_of(v: &Value) -> Option<i64> {
    v.as_i64().or_else(|| {
        let x = v.as_f64()?;
        (x.fract() == 0.0 && x.abs() < 9.0e15).then_some(x as i64)
    })
}

/// The options that set how much work a fit does, bounded here so that no request can ask
/// for unbounded iterations or model orders.
fn check_option_bounds(options: &Map<String, Value>) -> AppResult<()> {
    for (key, limit) in [
        ("max_iterations", MAX_ITERATIONS),
        ("poles", MAX_ORDER),
        ("zeros", MAX_ORDER),
    ] {
        if let Some(n) = options.get(key).and_then(Value::as_u64) {
            if n > limit as u64 {
                return Err(over_limit(key, n, limit));
            }
        }
    }
    if let Some(Value::Array(kp)) = options.get("kp") {
        if kp.len() > MAX_IDS {
            return Err(over_limit("kp", format!("{} values", kp.len()), MAX_IDS));
        }
    }
    Ok(())
}

/// Fills options the client left out from the first log's metadata, for the fields this fit
/// has; a scalar `kp` becomes the one-element list the height fit takes.
/// A stored log's time column was chosen when it was uploaded, so the settings record that one;
/// asking for another is an error rather than an option silently ignored.
fn set_time_column(options: &mut Map<String, Value>, logs: &[StoredLog]) -> AppResult<()> {
    let Some(first) = logs.first() else {
        return Ok(());
    };
    if let Some(asked) = options.get("time") {
        if let Some(log) = logs
            .iter()
            .find(|l| asked.as_str() != Some(l.time_column.as_str()))
        {
            return Err(AppError::invalid(
                "invalid_option",
                format!(
                    "time: log {} was uploaded with time column {:?}, not {asked}; upload it again with `time` to use another",
                    log.id, log.time_column
                ),
            ));
        }
    }
    options.insert("time".into(), Value::from(first.time_column.as_str()));
    Ok(())
}

fn fill_from_logs(options: &mut Map<String, Value>, fields: &[&str], logs: &[StoredLog]) {
    let Some(first) = logs.first() else { return };
    for &field in fields {
        if options.contains_key(field) {
            continue;
        }
        let value = match field {
            "input" | "output" => first
                .meta
                .mapping
                .get(field)
                .map(|c| Value::from(c.as_str())),
            "reference" => first.meta.reference.as_ref().map(|s| Value::from(s.to_string())),
            "kp" => logs
                .iter()
                .map(|l| l.meta.kp)
                .collect::<Option<Vec<f64>>>()
                .map(Value::from),
            _ => None,
        };
        if let Some(v) = value {
            options.insert(field.to_string(), v);
        }
    }
    if let Some(k @ Value::Number(_)) = options.get("kp").cloned() {
        options.insert("kp".into(), Value::Array(vec![k]));
    }
}

fn options<T: DeserializeOwned>(options: Map<String, Value>) -> AppResult<T> {
    serde_json::from_value(Value::Object(options))
        .map_err(|e| AppError::invalid("invalid_option", e.to_string()))
}

/// The logs a request names, their records and their parsed data.
async fn load_logs(state: &AppState, ids: &[i64]) -> AppResult<(Vec<StoredLog>, Vec<FlightLog>)> {
    if ids.is_empty() {
        return Err(AppError::invalid(
            "missing_log",
            "name the data with log_id or log_ids",
        ));
    }
    let (mut stored, mut parsed) = (Vec::new(), Vec::new());
    for &id in ids {
        let (s, p) = load_flight_log(state, id).await?;
        stored.push(s);
        parsed.push(p);
    }
    Ok((stored, parsed))
}

/// A fit result as a model to store; `logs` are the logs this result came from.
fn to_model(fit: Fit, req: &FitRequest, logs: &[StoredLog], settings: &FitSettings) -> NewModel {
    let given_name = req.name.clone().filter(|n| !n.trim().is_empty());
    NewModel {
        name: given_name.unwrap_or_else(|| default_name(fit.kind(), logs)),
        notes: req.notes.clone(),
        drone: logs.iter().find_map(|l| l.meta.drone.clone()),
        fit,
        settings: settings.clone(),
        sources: logs.iter().map(source).collect(),
    }
}

fn default_name(kind: FitKind, logs: &[StoredLog]) -> String {
    let names: Vec<&str> = logs.iter().map(|l| l.name.as_str()).collect();
    match names.is_empty() {
        true => format!("{kind} fit"),
        false => format!("{kind} fit of {}", names.join(", ")),
    }
}

fn source(log: &StoredLog) -> ModelSource {
    ModelSource {
        log_id: Some(log.id),
        name: log.name.clone(),
        sha256: log.sha256.clone(),
    }
}

/// Stores fits that each came from one log, or together from all of them.
fn to_models<F: IntoFit>(
    fits: Vec<F>,
    req: &FitRequest,
    logs: &[StoredLog],
    settings: &FitSettings,
) -> Vec<NewModel> {
    let per_log = fits.len() == logs.len() && fits.len() > 1;
    fits.into_iter()
        .enumerate()
        .map(|(i, f)| {
            let from = if per_log { &logs[i..=i] } else { logs };
            to_model(f.into_fit(), req, from, settings)
        })
        .collect()
}

/// Loads the logs, fills the options, runs `fit` on the compute pool: the models to store.
async fn run_log_fit<O, F, R>(
    state: &AppState,
    body: Value,
    fields: &[&str],
    settings: fn(O) -> FitSettings,
    fit: F,
) -> AppResult<Vec<NewModel>>
where
    O: DeserializeOwned + Clone + Send + 'static,
    R: IntoFit + Send + 'static,
    F: FnOnce(&[FlightLog], &O) -> Result<Vec<R>, IdentifyError> + Send + 'static,
{
    let mut req = parse_request(body)?;
    let (stored, logs) = load_logs(state, &req.log_ids).await?;
    fill_from_logs(&mut req.options, fields, &stored);
    set_time_column(&mut req.options, &stored)?;
    let opts: O = options(std::mem::take(&mut req.options))?;
    let recorded = settings(opts.clone());
    let fits = state.compute(move || fit(&logs, &opts)).await??;
    Ok(to_models(fits, &req, &stored, &recorded))
}

/// Removes a boolean flag (`async`, `each`) from a body, false when absent.
fn take_flag(body: &mut Value, flag: &str) -> AppResult<bool> {
    let Some(map) = body.as_object_mut() else {
        return Ok(false);
    };
    match map.remove(flag) {
        None | Some(Value::Null) => Ok(false),
        Some(Value::Bool(b)) => Ok(b),
        Some(_) => Err(AppError::invalid(
            "invalid_body",
            format!("{flag} must be true or false"),
        )),
    }
}

/// A fit route: with `"async": true` the request is queued as a job (202), otherwise the fit
/// runs now and its models are stored (201).
async fn fit_route(state: &AppState, kind: FitKind, mut body: Value) -> AppResult<Response> {
    if take_flag(&mut body, "async")? {
        check_before_queuing(state, kind, &body).await?;
        return super::jobs::enqueue(state, kind, body).await;
    }
    let models = fit_models(state, kind, body).await?;
    store_models(state, models).await
}

/// What a synchronous fit would refuse before computing (the ids, the bounds, the logs, options
/// that do not read as the fit's), refused before a job is queued too, so a 202 is never given
/// to a request that can only fail.
async fn check_before_queuing(state: &AppState, kind: FitKind, body: &Value) -> AppResult<()> {
    let mut body = body.clone();
    take_flag(&mut body, "each")?;
    let mut req = parse_request(body)?;
    if kind == FitKind::PitchTable {
        return Ok(());
    }
    let (stored, _) = load_logs(state, &req.log_ids).await?;
    let fields: &[&str] = match kind {
        FitKind::Height => &["input", "output", "reference", "kp"],
        FitKind::Tf => &["input", "output", "reference"],
        _ => &["input", "output"],
    };
    fill_from_logs(&mut req.options, fields, &stored);
    set_time_column(&mut req.options, &stored)?;
    let o = std::mem::take(&mut req.options);
    match kind {
        FitKind::Height => options::<identify::HeightOptions>(o).map(drop),
        FitKind::Tf => options::<identify::TfOptions>(o).map(drop),
        FitKind::PitchSine => options::<identify::PitchSineOptions>(o).map(drop),
        _ => options::<identify::PitchTimeOptions>(o).map(drop),
    }
}

/// The models a fit request gives, not yet stored: what the synchronous routes store and what
/// a job stores when it finishes. With `"each": true` every log of `log_ids` is fitted alone.
pub async fn fit_models(
    state: &AppState,
    kind: FitKind,
    mut body: Value,
) -> AppResult<Vec<NewModel>> {
    if !take_flag(&mut body, "each")? {
        return fit_once(state, kind, body).await;
    }
    let mut models = Vec::new();
    for one in each_log(kind, body)? {
        models.extend(fit_once(state, kind, one).await?);
    }
    Ok(models)
}

/// One body per log of `log_ids`; a `kp` list as long as the logs gives each log its own kp.
fn each_log(kind: FitKind, body: Value) -> AppResult<Vec<Value>> {
    let ids = body
        .get("log_ids")
        .and_then(Value::as_array)
        .filter(|ids| !ids.is_empty() && kind != FitKind::PitchTable)
        .cloned()
        .ok_or_else(|| {
            AppError::invalid(
                "invalid_body",
                "each: give the logs to fit one by one as log_ids (not for pitch-table)",
            )
        })?;
    let kps = body.get("kp").and_then(Value::as_array).cloned();
    Ok(ids
        .iter()
        .enumerate()
        .map(|(i, id)| {
            let mut one = body.clone();
            let map = one.as_object_mut().expect("log_ids came from an object");
            map.remove("log_ids");
            map.insert("log_id".into(), id.clone());
            if let Some(kp) = kps.as_ref().filter(|k| k.len() == ids.len()) {
                map.insert("kp".into(), kp[i].clone());
            }
            one
        })
        .collect())
}

async fn fit_once(state: &AppState, kind: FitKind, body: Value) -> AppResult<Vec<NewModel>> {
    match kind {
        FitKind::Height => {
            let fields = ["input", "output", "reference", "kp"];
            run_log_fit(state, body, &fields, FitSettings::Height, |logs, o| {
                identify::fit_height(logs, o)
            })
            .await
        }
        FitKind::Tf => {
            let fields = ["input", "output", "reference"];
            run_log_fit(state, body, &fields, FitSettings::Tf, |logs, o| {
                identify::fit_tf(logs, o)
            })
            .await
        }
        FitKind::PitchSine => {
            let fit = |logs: &[FlightLog], o: &identify::PitchSineOptions| {
                identify::fit_pitch_sine(logs, o).map(|f| vec![f])
            };
            run_log_fit(state, body, &["input", "output"], FitSettings::PitchSine, fit).await
        }
        FitKind::PitchTime => {
            let fit = |logs: &[FlightLog], o: &identify::PitchTimeOptions| {
                identify::fit_pitch_time(logs, o).map(|f| vec![f])
            };
            run_log_fit(state, body, &["input", "output"], FitSettings::PitchTime, fit).await
        }
        FitKind::PitchTable => pitch_table_models(state, body).await,
        FitKind::TheoryHeight | FitKind::TheoryPitch => Err(AppError::invalid(
            "invalid_body",
            format!("{kind} models are built by POST /api/models/theory, not fitted"),
        )),
    }
}

pub async fn create_height_fit(
    State(state): State<AppState>,
    Json(body): Json<Value>,
) -> AppResult<Response> {
    fit_route(&state, FitKind::Height, body).await
}

pub async fn create_tf_fit(
    State(state): State<AppState>,
    Json(body): Json<Value>,
) -> AppResult<Response> {
    fit_route(&state, FitKind::Tf, body).await
}

pub async fn create_pitch_sine_fit(
    State(state): State<AppState>,
    Json(body): Json<Value>,
) -> AppResult<Response> {
    fit_route(&state, FitKind::PitchSine, body).await
}

pub async fn create_pitch_time_fit(
    State(state): State<AppState>,
    Json(body): Json<Value>,
) -> AppResult<Response> {
    fit_route(&state, FitKind::PitchTime, body).await
}

pub async fn create_pitch_table_fit(
    State(state): State<AppState>,
    Json(body): Json<Value>,
) -> AppResult<Response> {
    fit_route(&state, FitKind::PitchTable, body).await
}

/// The frequency table of a pitch-table request: inline JSON points, inline CSV, or a stored
/// log holding the table's CSV.
async fn table_of(
    state: &AppState,
    req: &FitRequest,
) -> AppResult<(FrequencyTable, Vec<StoredLog>)> {
    match (&req.table, &req.table_csv, req.log_ids.as_slice()) {
        (Some(t), None, []) => {
            let mut t = t.clone();
            if let Value::Object(m) = &mut t {
                m.entry("name")
                    .or_insert_with(|| Value::from("inline table"));
            }
            let table: FrequencyTable = serde_json::from_value(t)
                .map_err(|e| AppError::invalid("invalid_table", format!("table: {e}")))?;
            table.validate()?;
            Ok((table, Vec::new()))
        }
        (None, Some(csv), []) => Ok((
            FrequencyTable::from_csv("table_csv", csv.as_bytes())?,
            Vec::new(),
        )),
        (None, None, [id]) => {
            let log = load_log(state, *id).await?;
            let (_, bytes) =
                store::logs::get_with_bytes(&state.db, *id)
                    .await?
                    .ok_or(AppError::NotFound {
                        resource: "log",
                        id: *id,
                    })?;
            Ok((FrequencyTable::from_csv(&log.name, &bytes)?, vec![log]))
        }
        _ => Err(AppError::invalid(
            "invalid_table",
            "give exactly one of table (points), table_csv, or log_id (a stored table)",
        )),
    }
}

async fn pitch_table_models(state: &AppState, body: Value) -> AppResult<Vec<NewModel>> {
    let mut req = parse_request(body)?;
    let (table, logs) = table_of(state, &req).await?;
    let opts: identify::PitchTableOptions = options(std::mem::take(&mut req.options))?;
    let settings = FitSettings::PitchTable(opts.clone());
    let fit = state
        .compute(move || identify::fit_pitch_table(&table, &opts))
        .await??;
    Ok(vec![to_model(fit.into_fit(), &req, &logs, &settings)])
}
