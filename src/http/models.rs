//! `/api/models`: stored models (listing, reading, renaming, deleting) and theoretical models
//! built from physical parameters with the model core.

use super::extract::{Json, Path, Query};
use super::page::{listing, PageRequest};
use super::respond::created;
use super::{AppError, AppResult, AppState};
use crate::api::{ModelPatch, TheoryRequest};
use crate::identify::FitSettings;
use crate::model::TransferFunction;
use crate::store::{self, ModelFilter, NewModel, StoredModel};
use axum::body::Bytes;
use axum::extract::State;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// A stored model as the API shows it: the record plus a MATLAB expression of its system.
/// Its result's long arrays (the simulated output of every window, how each sine point was
/// read) are left out, and named in `omitted`, unless `?include=` asks for them: a model is
/// then its parameters, intervals, provenance and fit figures.
pub struct ModelView {
    pub model: StoredModel,
    pub matlab: String,
    pub include: Include,
}

/// The long arrays of a stored result, shown only when asked for.
pub const LONG_ARRAYS: [&str; 2] = ["simulation", "readings"];

/// Which of [`LONG_ARRAYS`] a model's representation carries.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Include {
    arrays: [bool; LONG_ARRAYS.len()],
}

impl Include {
    /// Every long array (downloads, which are the whole record).
    pub const ALL: Include = Include {
        arrays: [true; LONG_ARRAYS.len()],
    };

    /// `?include=simulation,readings`: a comma-separated list of [`LONG_ARRAYS`] (no spaces,
    /// as the contract's pattern says); empty or absent is none.
    pub fn parse(text: Option<&str>) -> AppResult<Self> {
        let mut include = Include::default();
        let text = text.unwrap_or("");
        for name in text.split(',').filter(|_| !text.is_empty()) {
            let Some(i) = LONG_ARRAYS.iter().position(|a| *a == name) else {
                return Err(AppError::invalid(
                    "invalid_include",
                    format!(
                        "include: expected a comma-separated list of {}, got {name:?}",
                        LONG_ARRAYS.join(", ")
                    ),
                ));
            };
            include.arrays[i] = true;
        }
        Ok(include)
    }
}

impl ModelView {
    pub fn with(model: StoredModel, include: Include) -> Self {
        let matlab = model.tf.to_matlab();
        Self {
            model,
            matlab,
            include,
        }
    }
}

impl From<StoredModel> for ModelView {
    fn from(model: StoredModel) -> Self {
        Self::with(model, Include::default())
    }
}

impl Serialize for ModelView {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct View<'a> {
            #[serde(flatten)]
            model: store::models::Shown<'a>,
            matlab: &'a str,
            #[serde(skip_serializing_if = "Vec::is_empty")]
            omitted: Vec<&'static str>,
        }
        let mut result = self.model.fit.encode().2;
        let mut omitted = Vec::new();
        if let Some(fields) = result.as_object_mut() {
            for (name, shown) in LONG_ARRAYS.iter().zip(self.include.arrays) {
                if !shown && fields.remove(*name).is_some() {
                    omitted.push(*name);
                }
            }
        }
        View {
            model: self.model.shown(result),
            matlab: &self.matlab,
            omitted,
        }
        .serialize(s)
    }
}

/// The model with this id, or a 404 naming it.
pub async fn load_model(state: &AppState, id: i64) -> AppResult<StoredModel> {
    store::models::get(&state.db, id)
        .await?
        .ok_or(AppError::NotFound {
            resource: "model",
            id,
        })
}

/// The transfer function of the model with this id, or a 404 naming it.
/// Kept in the model cache once read (see [`super::cache`]).
pub async fn load_tf(state: &AppState, id: i64) -> AppResult<TransferFunction> {
    if let Some(tf) = state.models.get_tf(id) {
        return Ok(tf);
    }
    let generation = state.models.generation();
    let tf = store::models::get_tf(&state.db, id)
        .await?
        .ok_or(AppError::NotFound {
            resource: "model",
            id,
        })?;
    state.models.put_tf(id, generation, &tf);
    Ok(tf)
}

/// Maps a foreign-key failure on insert: a source log was deleted while the model was built.
fn insert_error(e: sqlx::Error) -> AppError {
    if store::is_foreign_key_violation(&e) {
        AppError::Conflict {
            code: "log_deleted",
            message: "a source log was deleted while the model was built".into(),
        }
    } else {
        e.into()
    }
}

/// Stores a model in one transaction and answers 201 with it.
pub async fn store_model(state: &AppState, model: NewModel) -> AppResult<Response> {
    let stored = store::models::insert_all(&state.db, vec![model])
        .await
        .map_err(insert_error)?
        .remove(0);
    Ok(created(
        &format!("/api/models/{}", stored.id),
        &ModelView::from(stored),
    ))
}

/// The answer of the fit routes: every model the fit produced.
#[derive(Serialize)]
pub struct ModelList {
    pub models: Vec<ModelView>,
}

/// Stores several models in one transaction (all or none) and answers 201 with them.
pub async fn store_models(state: &AppState, models: Vec<NewModel>) -> AppResult<Response> {
    let stored: Vec<ModelView> = store::models::insert_all(&state.db, models)
        .await
        .map_err(insert_error)?
        .into_iter()
        .map(ModelView::from)
        .collect();
    let location = stored
        .first()
        .map(|m| format!("/api/models/{}", m.model.id))
        .unwrap_or_default();
    Ok(created(&location, &ModelList { models: stored }))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ListQuery {
    kind: Option<String>,
    log: Option<i64>,
    drone: Option<String>,
    tag: Option<String>,
    limit: Option<String>,
    cursor: Option<String>,
    include: Option<String>,
}

/// `GET /api/models`: one page, `{"models": [...], "next": cursor or null}`.
pub async fn list_models(
    State(state): State<AppState>,
    Query(q): Query<ListQuery>,
) -> AppResult<Response> {
    let page = PageRequest::parse(q.limit.as_deref(), q.cursor.as_deref())?;
    let include = Include::parse(q.include.as_deref())?;
    let filter = ModelFilter {
        kind: q.kind,
        log: q.log,
        drone: q.drone,
        tag: q.tag,
    };
    let models = store::models::list(&state.db, &filter, page.fetch()).await?;
    let (models, next) = page.finish(models, |m| m.id);
    let views: Vec<ModelView> = models
        .into_iter()
        .map(|m| ModelView::with(m, include))
        .collect();
    Ok(listing("models", &views, next).into_response())
}

/// `?include=` of a model's representation (other parameters are ignored, as they always were
/// on this route).
#[derive(Debug, Deserialize)]
pub struct ViewQuery {
    include: Option<String>,
}

pub async fn get_model(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    Query(q): Query<ViewQuery>,
) -> AppResult<Response> {
    let include = Include::parse(q.include.as_deref())?;
    // The default representation is what clients ask for again and again: kept encoded.
    let cacheable = include == Include::default();
    if let Some(body) = cacheable.then(|| state.models.get(id)).flatten() {
        return Ok(json_body(body));
    }
    let generation = state.models.generation();
    let view = ModelView::with(load_model(&state, id).await?, include);
    if !cacheable {
        return Ok(axum::Json(view).into_response());
    }
    let body = serde_json::to_vec(&view)
        .map(Bytes::from)
        .map_err(|e| AppError::Internal(format!("encoding model {id}: {e}")))?;
    state.models.put(id, generation, body.clone());
    Ok(json_body(body))
}

/// An encoded JSON body, answered as `axum::Json` answers.
fn json_body(body: Bytes) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/json"),
        )],
        body,
    )
        .into_response()
}

pub async fn update_model(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    Json(patch): Json<ModelPatch>,
) -> AppResult<Response> {
    let patch = patch.checked()?;
    let patched = store::models::patch(&state.db, id, &patch).await;
    state.models.invalidate();
    let model = patched?.ok_or(AppError::NotFound {
        resource: "model",
        id,
    })?;
    Ok(axum::Json(ModelView::from(model)).into_response())
}

pub async fn delete_model(
    State(state): State<AppState>,
    Path(id): Path<i64>,
) -> AppResult<StatusCode> {
    let deleted = store::models::delete(&state.db, id).await;
    state.models.invalidate();
    if !deleted? {
        return Err(AppError::NotFound {
            resource: "model",
            id,
        });
    }
    Ok(StatusCode::NO_CONTENT)
}

/// `POST /api/models/theory`: `kind` (`height` or `pitch`), its parameters, and optionally
/// `name`, `notes` and `drone`. Unknown fields are refused, so a misspelt gain is not ignored.
pub async fn create_theory_model(
    State(state): State<AppState>,
    Json(body): Json<Value>,
) -> AppResult<Response> {
    let TheoryRequest {
        name,
        notes,
        drone,
        theory,
    } = TheoryRequest::parse(body)?;
    let (fit, default_name) = theory.build()?;
    let model = NewModel {
        name: name.unwrap_or(default_name),
        notes,
        drone,
        fit,
        settings: FitSettings::Theory(theory),
        sources: Vec::new(),
    };
    store_model(&state, model).await
}
