//! `/api/fits/*`: the identification fits on stored logs (or an inline frequency table), run on
//! the bounded compute pool, each result stored as a model with its provenance.
//!
//! A request body is one typed [`FitRequest`], read through [`crate::api::FitBody`]: the data
//! (`log_id`, `log_ids`, or a table), the stored model's `name` and `notes`, how to run
//! (`async`, `each`), and the fit's own options, the CLI's under the same names, each refused
//! by name when it is unknown or out of range.
//! Options the body leaves out are taken from the logs' metadata where it has them (`input`,
//! `output` from the column mapping, `reference`, `kp`: see [`FromLogMeta`]), then from the
//! fit's own defaults.

use super::error::AppError;
use super::extract::Json;
use super::logs::{load_flight_log, load_log};
use super::models::store_models;
use super::{AppResult, AppState};
use crate::api;
use crate::identify::budget::Spent;
use crate::identify::from_meta::FromLogMeta;
pub use crate::identify::FitKind;
use crate::identify::{
    self, Fit, FitSettings, FrequencyTable, HeightFit, HeightOptions, IdentifyError, PitchFit,
    PitchSineOptions, PitchTableOptions, PitchTimeOptions, TfFit, TfOptions,
};
use crate::log::FlightLog;
use crate::store::{self, ModelSource, NewModel, StoredLog};
use axum::extract::State;
use axum::response::Response;
use serde::de::DeserializeOwned;
use serde::Deserialize;
use serde_json::Value;
use std::collections::BTreeSet;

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

/// A fit request: the data, the model's name and notes, how to run it, and the fit's options
/// `O` with the names the request set itself.
#[derive(Debug)]
struct FitRequest<O> {
    log_ids: Vec<i64>,
    name: Option<String>,
    notes: Option<String>,
    each: bool,
    table: Option<api::InlineTable>,
    table_csv: Option<String>,
    options: O,
    given: BTreeSet<String>,
}

/// The options of a fit route: bounded by the service's limits (see [`api::FitLimits`]) and
/// recorded as the model's settings.
trait RouteOptions: DeserializeOwned + api::FitLimits + Clone + Send + 'static {
    fn settings(self) -> FitSettings;
    /// The options of log `index` of `count` fitted one by one (`each`).
    fn for_log(&self, _index: usize, _count: usize) -> Self {
        self.clone()
    }
}

impl RouteOptions for HeightOptions {
    fn settings(self) -> FitSettings {
        FitSettings::Height(self)
    }
    /// A kp list as long as the logs gives each log its own kp.
    fn for_log(&self, index: usize, count: usize) -> Self {
        let mut one = self.clone();
        if self.kp.len() == count && count > 1 {
            one.kp = vec![self.kp[index]];
        }
        one
    }
}

impl RouteOptions for TfOptions {
    fn settings(self) -> FitSettings {
        FitSettings::Tf(self)
    }
}

impl RouteOptions for PitchSineOptions {
    fn settings(self) -> FitSettings {
        FitSettings::PitchSine(self)
    }
}

impl RouteOptions for PitchTimeOptions {
    fn settings(self) -> FitSettings {
        FitSettings::PitchTime(self)
    }
}

impl RouteOptions for PitchTableOptions {
    fn settings(self) -> FitSettings {
        FitSettings::PitchTable(self)
    }
}

fn invalid_body(message: impl Into<String>) -> AppError {
    AppError::invalid("invalid_body", message)
}

impl<O: RouteOptions> FitRequest<O> {
    /// Reads a body (see [`api::FitBody`]): the envelope's fields, then the rest as the fit's
    /// options, unknown ones refused by name, within the limits.
    fn parse(body: Value) -> AppResult<Self> {
        let body = api::FitBody::parse(body)?;
        let options = body.options()?;
        Ok(FitRequest {
            given: body.given(),
            log_ids: body.log_ids,
            name: body.name,
            notes: body.notes,
            each: body.each,
            table: body.table,
            table_csv: body.table_csv,
            options,
        })
    }
}

impl<O: RouteOptions + FromLogMeta> FitRequest<O> {
    /// The options for `logs`: what the request left out filled from their metadata, and the
    /// time column the logs were uploaded with. Asking for another time column is an error
    /// rather than an option silently ignored.
    fn options_for(&self, logs: &[StoredLog], options: &O) -> AppResult<O> {
        let mut o = options.clone();
        let metas: Vec<_> = logs.iter().map(|l| &l.meta).collect();
        o.fill_from_meta(&|k: &str| self.given.contains(k), &metas);
        let Some(first) = logs.first() else {
            return Ok(o);
        };
        let time = o.time_column();
        if self.given.contains("time") {
            if let Some(log) = logs.iter().find(|l| l.time_column != *time) {
                return Err(AppError::invalid(
                    "invalid_option",
                    format!(
                        "time: log {} was uploaded with time column {:?}, not {time:?}; upload it again with `time` to use another",
                        log.id, log.time_column
                    ),
                ));
            }
        }
        *time = first.time_column.clone();
        Ok(o)
    }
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
fn to_model<O>(
    fit: Fit,
    req: &FitRequest<O>,
    logs: &[StoredLog],
    settings: FitSettings,
) -> NewModel {
    NewModel {
        name: req
            .name
            .clone()
            .unwrap_or_else(|| default_name(fit.kind(), logs)),
        notes: req.notes.clone(),
        drone: logs.iter().find_map(|l| l.meta.drone.clone()),
        fit,
        settings,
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

/// Stores fits that each came from one log, or together from all of them; `spent` says why
/// their budget ran out, if it did while they ran.
fn to_models<O, F: IntoFit>(
    (fits, spent): (Vec<F>, Option<Spent>),
    req: &FitRequest<O>,
    logs: &[StoredLog],
    settings: &FitSettings,
) -> Vec<NewModel> {
    let per_log = fits.len() == logs.len() && fits.len() > 1;
    fits.into_iter()
        .enumerate()
        .map(|(i, f)| {
            let from = if per_log { &logs[i..=i] } else { logs };
            to_model(within_budget(f, spent), req, from, settings.clone())
        })
        .collect()
}

/// A fit as stored: marked `time_limit` when its budget ran out while it ran.
fn within_budget(fit: impl IntoFit, spent: Option<Spent>) -> Fit {
    let mut fit = fit.into_fit();
    if let Some(why) = spent {
        fit.out_of_budget(why);
    }
    fit
}

/// A fit on logs: its options type and the core function that runs it.
type LogFit<O, R> = fn(&[FlightLog], &O) -> Result<Vec<R>, IdentifyError>;

/// Loads the logs, fills the options, runs the fit on the compute pool (once on all the logs,
/// or on each log alone with `each`): the models to store.
async fn run_log_fit<O, R>(
    state: &AppState,
    req: FitRequest<O>,
    fit: LogFit<O, R>,
) -> AppResult<Vec<NewModel>>
where
    O: RouteOptions + FromLogMeta,
    R: IntoFit + Send + 'static,
{
    let (stored, logs) = load_logs(state, &req.log_ids).await?;
    let mut models = Vec::new();
    let runs: Vec<(usize, usize)> = match req.each {
        true => (0..stored.len()).map(|i| (i, i + 1)).collect(),
        false => vec![(0, stored.len())],
    };
    for (from, to) in runs {
        let part = &stored[from..to];
        let base = match req.each {
            true => req.options.for_log(from, stored.len()),
            false => req.options.clone(),
        };
        let opts = req.options_for(part, &base)?;
        let settings = opts.clone().settings();
        let data = logs[from..to].to_vec();
        let (fits, spent) = state.compute_within(move || fit(&data, &opts)).await?;
        models.extend(to_models((fits?, spent), &req, part, &settings));
    }
    Ok(models)
}

/// A fit route: with `"async": true` the request is queued as a job (202), otherwise the fit
/// runs now and its models are stored (201).
async fn fit_route(state: &AppState, kind: FitKind, body: Value) -> AppResult<Response> {
    /// Whether to queue the fit: the one field read before the request is parsed as its kind.
    #[derive(Deserialize)]
    struct Queue {
        #[serde(rename = "async", default)]
        queue: Option<bool>,
    }
    let queue = match body.is_object() {
        true => {
            serde_json::from_value::<Queue>(body.clone())
                .map_err(|_| invalid_body("async must be true or false"))?
                .queue
        }
        false => None,
    };
    if queue == Some(true) {
        check_before_queuing(state, kind, body.clone()).await?;
        return super::jobs::enqueue(state, kind, body).await;
    }
    let models = fit_models(state, kind, body).await?;
    store_models(state, models).await
}

/// What a synchronous fit would refuse before computing (the body, the ids, the bounds, the
/// logs, the options), refused before a job is queued too, so a 202 is never given to a
/// request that can only fail.
async fn check_before_queuing(state: &AppState, kind: FitKind, body: Value) -> AppResult<()> {
    async fn check<O: RouteOptions + FromLogMeta>(state: &AppState, body: Value) -> AppResult<()> {
        let req = FitRequest::<O>::parse(body)?;
        let (stored, _) = load_logs(state, &req.log_ids).await?;
        req.options_for(&stored, &req.options).map(drop)
    }
    match kind {
        FitKind::Height => check::<HeightOptions>(state, body).await,
        FitKind::Tf => check::<TfOptions>(state, body).await,
        FitKind::PitchSine => check::<PitchSineOptions>(state, body).await,
        FitKind::PitchTime => check::<PitchTimeOptions>(state, body).await,
        FitKind::PitchTable => FitRequest::<PitchTableOptions>::parse(body).map(drop),
        FitKind::TheoryHeight | FitKind::TheoryPitch => Err(not_fitted(kind)),
    }
}

fn not_fitted(kind: FitKind) -> AppError {
    invalid_body(format!(
        "{kind} models are built by POST /api/models/theory, not fitted"
    ))
}

/// The models a fit request gives, not yet stored: what the synchronous routes store and what
/// a job stores when it finishes. With `"each": true` every log of `log_ids` is fitted alone.
pub async fn fit_models(state: &AppState, kind: FitKind, body: Value) -> AppResult<Vec<NewModel>> {
    match kind {
        FitKind::Height => {
            let req = FitRequest::parse(body)?;
            run_log_fit(state, req, identify::fit_height).await
        }
        FitKind::Tf => run_log_fit(state, FitRequest::parse(body)?, identify::fit_tf).await,
        FitKind::PitchSine => {
            let fit: LogFit<PitchSineOptions, PitchFit> =
                |logs, o| identify::fit_pitch_sine(logs, o).map(|f| vec![f]);
            run_log_fit(state, FitRequest::parse(body)?, fit).await
        }
        FitKind::PitchTime => {
            let fit: LogFit<PitchTimeOptions, TfFit> =
                |logs, o| identify::fit_pitch_time(logs, o).map(|f| vec![f]);
            run_log_fit(state, FitRequest::parse(body)?, fit).await
        }
        FitKind::PitchTable => pitch_table_models(state, FitRequest::parse(body)?).await,
        FitKind::TheoryHeight | FitKind::TheoryPitch => Err(not_fitted(kind)),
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
    req: &FitRequest<PitchTableOptions>,
) -> AppResult<(FrequencyTable, Vec<StoredLog>)> {
    if req.each {
        return Err(invalid_body("each: a pitch table is fitted as one"));
    }
    match (&req.table, &req.table_csv, req.log_ids.as_slice()) {
        (Some(t), None, []) => {
            let table = FrequencyTable {
                name: t.name.clone(),
                points: t.points.clone(),
            };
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

async fn pitch_table_models(
    state: &AppState,
    req: FitRequest<PitchTableOptions>,
) -> AppResult<Vec<NewModel>> {
    let (table, logs) = table_of(state, &req).await?;
    let opts = req.options.clone();
    let settings = opts.clone().settings();
    let (fit, spent) = state
        .compute_within(move || identify::fit_pitch_table(&table, &opts))
        .await?;
    Ok(vec![to_model(
        within_budget(fit?, spent),
        &req,
        &logs,
        settings,
    )])
}
