//! The `models` and `model_logs` tables: stored models and the logs they came from.

use super::{from_json, to_json};
use crate::model::TransferFunction;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use sqlx::{FromRow, SqliteConnection, SqlitePool};

/// One log a model was built from, as it was then: the sha256 pins the exact bytes, and
/// `log_id` becomes `None` when the log is deleted later.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSource {
    pub log_id: Option<i64>,
    pub name: String,
    pub sha256: String,
}

/// A model about to be stored.
#[derive(Debug, Clone)]
pub struct NewModel {
    pub kind: String,
    pub name: String,
    pub notes: Option<String>,
    pub method: String,
    pub drone: Option<String>,
    pub tf: TransferFunction,
    pub fit_percent: Option<f64>,
    pub status: Option<String>,
    pub result: Value,
    pub settings: Value,
    pub window: Option<Value>,
    pub sources: Vec<ModelSource>,
}

/// A stored model with its provenance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StoredModel {
    pub id: i64,
    pub kind: String,
    pub name: String,
    pub notes: Option<String>,
    pub method: String,
    pub drone: Option<String>,
    pub tf: TransferFunction,
    pub fit_percent: Option<f64>,
    pub status: Option<String>,
    pub result: Value,
    pub settings: Value,
    pub window: Option<Value>,
    pub sources: Vec<ModelSource>,
    pub quadid_version: String,
    pub created_at: String,
}

/// Which models to list; `None` fields do not filter.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct ModelFilter {
    pub kind: Option<String>,
    pub log: Option<i64>,
    pub drone: Option<String>,
}

/// The fields a client may change after creation.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelPatch {
    pub name: Option<String>,
    pub notes: Option<String>,
}

#[derive(FromRow)]
struct ModelRow {
    id: i64,
    kind: String,
    name: String,
    notes: Option<String>,
    method: String,
    drone: Option<String>,
    tf: String,
    fit_percent: Option<f64>,
    status: Option<String>,
    result: String,
    settings: String,
    window: Option<String>,
    quadid_version: String,
    created_at: String,
}

impl ModelRow {
    fn into_model(self, sources: Vec<ModelSource>) -> Result<StoredModel, sqlx::Error> {
        Ok(StoredModel {
            id: self.id,
            tf: from_json("tf", &self.tf)?,
            result: from_json("result", &self.result)?,
            settings: from_json("settings", &self.settings)?,
            window: self.window.map(|w| from_json("window", &w)).transpose()?,
            kind: self.kind,
            name: self.name,
            notes: self.notes,
            method: self.method,
            drone: self.drone,
            fit_percent: self.fit_percent,
            status: self.status,
            sources,
            quadid_version: self.quadid_version,
            created_at: self.created_at,
        })
    }
}

#[derive(FromRow)]
struct SourceRow {
    model_id: i64,
    log_id: Option<i64>,
    log_name: String,
    log_sha256: String,
}

macro_rules! model_columns {
    () => {
        "id, kind, name, notes, method, drone, tf, fit_percent, status, result, settings, window, \
         quadid_version, created_at"
    };
}

/// Stores a model and its sources; fails with a foreign-key violation if a source log is gone.
pub async fn insert(
    conn: &mut SqliteConnection,
    model: &NewModel,
) -> Result<StoredModel, sqlx::Error> {
    let (id,): (i64,) = sqlx::query_as(
        "INSERT INTO models (kind, name, notes, method, drone, tf, fit_percent, status, result, \
         settings, window, quadid_version) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING id",
    )
    .bind(&model.kind)
    .bind(&model.name)
    .bind(&model.notes)
    .bind(&model.method)
    .bind(&model.drone)
    .bind(to_json(&model.tf))
    .bind(model.fit_percent.filter(|f| f.is_finite()))
    .bind(&model.status)
    .bind(to_json(&model.result))
    .bind(to_json(&model.settings))
    .bind(model.window.as_ref().map(to_json))
    .bind(env!("CARGO_PKG_VERSION"))
    .fetch_one(&mut *conn)
    .await?;
    for (position, source) in model.sources.iter().enumerate() {
        sqlx::query(
            "INSERT INTO model_logs (model_id, position, log_id, log_name, log_sha256) VALUES (?, ?, ?, ?, ?)",
        )
        .bind(id)
        .bind(position as i64)
        .bind(source.log_id)
        .bind(&source.name)
        .bind(&source.sha256)
        .execute(&mut *conn)
        .await?;
    }
    fetch(conn, id).await?.ok_or(sqlx::Error::RowNotFound)
}

async fn fetch(conn: &mut SqliteConnection, id: i64) -> Result<Option<StoredModel>, sqlx::Error> {
    let row: Option<ModelRow> = sqlx::query_as(concat!(
        "SELECT ",
        model_columns!(),
        " FROM models WHERE id = ?"
    ))
    .bind(id)
    .fetch_optional(&mut *conn)
    .await?;
    let Some(row) = row else { return Ok(None) };
    let sources = sources_of(conn, &[id])
        .await?
        .into_iter()
        .map(|(_, s)| s)
        .collect();
    row.into_model(sources).map(Some)
}

/// The sources of the given models, in each model's order.
async fn sources_of(
    conn: &mut SqliteConnection,
    ids: &[i64],
) -> Result<Vec<(i64, ModelSource)>, sqlx::Error> {
    // json_each turns one bound JSON array into a set, so the id list stays a parameter.
    let rows: Vec<SourceRow> = sqlx::query_as(
        "SELECT model_id, log_id, log_name, log_sha256 FROM model_logs \
         WHERE model_id IN (SELECT value FROM json_each(?)) ORDER BY model_id, position",
    )
    .bind(to_json(&ids))
    .fetch_all(conn)
    .await?;
    Ok(rows
        .into_iter()
        .map(|r| {
            (
                r.model_id,
                ModelSource {
                    log_id: r.log_id,
                    name: r.log_name,
                    sha256: r.log_sha256,
                },
            )
        })
        .collect())
}

/// The model with this id, if any.
pub async fn get(pool: &SqlitePool, id: i64) -> Result<Option<StoredModel>, sqlx::Error> {
    fetch(&mut *pool.acquire().await?, id).await
}

/// The models matching `filter`, oldest first.
pub async fn list(
    pool: &SqlitePool,
    filter: &ModelFilter,
) -> Result<Vec<StoredModel>, sqlx::Error> {
    let mut conn = pool.acquire().await?;
    let rows: Vec<ModelRow> = sqlx::query_as(concat!(
        "SELECT ",
        model_columns!(),
        " FROM models WHERE (?1 IS NULL OR kind = ?1) AND (?2 IS NULL OR drone = ?2) \
         AND (?3 IS NULL OR id IN (SELECT model_id FROM model_logs WHERE log_id = ?3)) ORDER BY id"
    ))
    .bind(&filter.kind)
    .bind(&filter.drone)
    .bind(filter.log)
    .fetch_all(&mut *conn)
    .await?;
    let ids: Vec<i64> = rows.iter().map(|r| r.id).collect();
    let mut sources = sources_of(&mut conn, &ids).await?.into_iter().peekable();
    let mut models = Vec::with_capacity(rows.len());
    for row in rows {
        let mut own = Vec::new();
        while let Some((_, s)) = sources.next_if(|(m, _)| *m == row.id) {
            own.push(s);
        }
        models.push(row.into_model(own)?);
    }
    Ok(models)
}

/// Changes the name and/or notes; `None` when there is no such model.
pub async fn patch(
    conn: &mut SqliteConnection,
    id: i64,
    patch: &ModelPatch,
) -> Result<Option<StoredModel>, sqlx::Error> {
    let done = sqlx::query(
        "UPDATE models SET name = COALESCE(?, name), notes = COALESCE(?, notes) WHERE id = ?",
    )
    .bind(&patch.name)
    .bind(&patch.notes)
    .bind(id)
    .execute(&mut *conn)
    .await?;
    if done.rows_affected() == 0 {
        return Ok(None);
    }
    fetch(conn, id).await
}

/// Deletes a model and its source rows; false when there was none.
pub async fn delete(conn: &mut SqliteConnection, id: i64) -> Result<bool, sqlx::Error> {
    let done = sqlx::query("DELETE FROM models WHERE id = ?")
        .bind(id)
        .execute(conn)
        .await?;
    Ok(done.rows_affected() > 0)
}
