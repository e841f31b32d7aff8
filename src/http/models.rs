//! `/api/models`: stored models (listing, reading, renaming, deleting) and theoretical models
//! built from physical parameters with the model core.

use super::extract::{Json, Path, Query};
use super::respond::created;
use super::{AppError, AppResult, AppState};
use crate::model::height::{HeightLoop, HeightScheme};
use crate::model::pitch::PitchModel;
use crate::model::TransferFunction;
use crate::store::{self, ModelFilter, ModelPatch, NewModel, StoredModel};
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

/// A stored model as the API shows it: the record plus a MATLAB expression of its system.
#[derive(Serialize)]
pub struct ModelView {
    #[serde(flatten)]
    pub model: StoredModel,
    pub matlab: String,
}

impl From<StoredModel> for ModelView {
    fn from(model: StoredModel) -> Self {
        let matlab = model.tf.to_matlab();
        Self { model, matlab }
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
    let mut tx = store::begin_write(&state.db).await?;
    let stored = store::models::insert(&mut tx, &model)
        .await
        .map_err(insert_error)?;
    tx.commit().await?;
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
    let mut tx = store::begin_write(&state.db).await?;
    let mut stored = Vec::with_capacity(models.len());
    for model in &models {
        stored.push(ModelView::from(
            store::models::insert(&mut tx, model)
                .await
                .map_err(insert_error)?,
        ));
    }
    tx.commit().await?;
    let location = stored
        .first()
        .map(|m| format!("/api/models/{}", m.model.id))
        .unwrap_or_default();
    Ok(created(&location, &ModelList { models: stored }))
}

pub async fn list_models(
    State(state): State<AppState>,
    Query(filter): Query<ModelFilter>,
) -> AppResult<Response> {
    let models = store::models::list(&state.db, &filter).await?;
    let views: Vec<ModelView> = models.into_iter().map(ModelView::from).collect();
    Ok(axum::Json(views).into_response())
}

pub async fn get_model(State(state): State<AppState>, Path(id): Path<i64>) -> AppResult<Response> {
    Ok(axum::Json(ModelView::from(load_model(&state, id).await?)).into_response())
}

pub async fn update_model(
    State(state): State<AppState>,
    Path(id): Path<i64>,
    Json(patch): Json<ModelPatch>,
) -> AppResult<Response> {
    if patch.name.as_deref().is_some_and(|n| n.trim().is_empty()) {
        return Err(AppError::invalid(
            "invalid_name",
            "a model's name cannot be blank",
        ));
    }
    let mut tx = store::begin_write(&state.db).await?;
    let model = store::models::patch(&mut tx, id, &patch)
        .await?
        .ok_or(AppError::NotFound {
            resource: "model",
            id,
        })?;
    tx.commit().await?;
    Ok(axum::Json(ModelView::from(model)).into_response())
}

pub async fn delete_model(
    State(state): State<AppState>,
    Path(id): Path<i64>,
) -> AppResult<StatusCode> {
    let mut tx = store::begin_write(&state.db).await?;
    if !store::models::delete(&mut tx, id).await? {
        return Err(AppError::NotFound {
            resource: "model",
            id,
        });
    }
    tx.commit().await?;
    Ok(StatusCode::NO_CONTENT)
}

/// The physical system a theoretical model describes.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
enum Theory {
    /// The closed height loop of section 2.9 from the mass and the gains.
    Height {
        mass: f64,
        kp: f64,
        kd: f64,
        #[serde(default)]
        scheme: HeightScheme,
    },
    /// The pitch model of eq 48.
    Pitch(PitchModel),
}

#[derive(Debug, Clone, Deserialize)]
pub struct TheoryRequest {
    name: Option<String>,
    notes: Option<String>,
    drone: Option<String>,
    #[serde(flatten)]
    theory: Theory,
}

impl Theory {
    /// The transfer function, the stored kind, a default name and the derived quantities.
    fn build(&self) -> AppResult<(TransferFunction, &'static str, String, Value)> {
        match *self {
            Theory::Height {
                mass,
                kp,
                kd,
                scheme,
            } => {
                let lp = HeightLoop::new(mass, kp, kd, scheme)?;
                let (wn, zeta) = lp.wn_zeta();
                let name = format!("height loop m={mass} kp={kp} kd={kd}");
                Ok((
                    lp.closed_loop()?,
                    "theory-height",
                    name,
                    json!({ "loop": lp, "wn": wn, "zeta": zeta }),
                ))
            }
            Theory::Pitch(p) => {
                if !(p.wn.is_finite() && p.wn > 0.0 && p.zeta.is_finite()) {
                    return Err(AppError::invalid(
                        "invalid_model",
                        "wn must be finite and > 0 rad/s, zeta finite",
                    ));
                }
                let name = format!("pitch k={} a={} wn={} zeta={}", p.k, p.a, p.wn, p.zeta);
                Ok((
                    p.transfer_function()?,
                    "theory-pitch",
                    name,
                    json!({ "pitch": p }),
                ))
            }
        }
    }
}

pub async fn create_theory_model(
    State(state): State<AppState>,
    Json(req): Json<TheoryRequest>,
) -> AppResult<Response> {
    let (tf, kind, default_name, result) = req.theory.build()?;
    let settings = match &req.theory {
        Theory::Height {
            mass,
            kp,
            kd,
            scheme,
        } => json!({ "mass": mass, "kp": kp, "kd": kd, "scheme": scheme }),
        Theory::Pitch(p) => json!(p),
    };
    let model = NewModel {
        kind: kind.to_string(),
        name: req
            .name
            .filter(|n| !n.trim().is_empty())
            .unwrap_or(default_name),
        notes: req.notes,
        method: "theory".to_string(),
        drone: req.drone,
        tf,
        fit_percent: None,
        status: None,
        result,
        settings,
        window: None,
        sources: Vec::new(),
    };
    store_model(&state, model).await
}
