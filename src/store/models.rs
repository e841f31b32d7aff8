//! The `models` and `model_logs` tables: stored models and the logs they came from.

use super::{from_json, on_db, on_tx, retrying, to_json, Db, Page, Tx};
use crate::model::TransferFunction;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use sqlx::FromRow;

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
        "id, kind, name, notes, method, drone, tf, fit_percent, status, result, settings, \"window\", \
         quadid_version, created_at"
    };
}

/// Stores models and their sources in one transaction (all or none); fails with a foreign-key
/// violation if a source log is gone.
pub async fn insert_all(db: &Db, models: &[NewModel]) -> Result<Vec<StoredModel>, sqlx::Error> {
    retrying!(async {
        let mut tx = db.begin_write().await?;
        let mut stored = Vec::with_capacity(models.len());
        for model in models {
            stored.push(insert(&mut tx, model).await?);
        }
        tx.commit().await?;
        Ok(stored)
    })
}

/// Stores one model and its sources inside `tx`.
pub async fn insert(tx: &mut Tx, model: &NewModel) -> Result<StoredModel, sqlx::Error> {
    on_tx!(tx, conn => {
        let (id, created_at): (i64, String) = sqlx::query_as(
            "INSERT INTO models (kind, name, notes, method, drone, tf, fit_percent, status, result, \
             settings, \"window\", quadid_version) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12) RETURNING id, created_at",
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
                "INSERT INTO model_logs (model_id, position, log_id, log_name, log_sha256) \
                 VALUES ($1, $2, $3, $4, $5)",
            )
            .bind(id)
            .bind(position as i64)
            .bind(source.log_id)
            .bind(&source.name)
            .bind(&source.sha256)
            .execute(&mut *conn)
            .await?;
        }
        Ok(stored(model, id, created_at))
    })
}

/// The stored form of `model`: what a later read gives back (its JSON is written as TEXT and
/// parsed exactly, so the values are the same).
fn stored(model: &NewModel, id: i64, created_at: String) -> StoredModel {
    StoredModel {
        id,
        kind: model.kind.clone(),
        name: model.name.clone(),
        notes: model.notes.clone(),
        method: model.method.clone(),
        drone: model.drone.clone(),
        tf: model.tf.clone(),
        fit_percent: model.fit_percent.filter(|f| f.is_finite()),
        status: model.status.clone(),
        result: model.result.clone(),
        settings: model.settings.clone(),
        window: model.window.clone(),
        sources: model.sources.clone(),
        quadid_version: env!("CARGO_PKG_VERSION").to_string(),
        created_at,
    }
}

fn source_of(r: SourceRow) -> (i64, ModelSource) {
    (
        r.model_id,
        ModelSource {
            log_id: r.log_id,
            name: r.log_name,
            sha256: r.log_sha256,
        },
    )
}

/// Gives each row its sources (both in model id order) and makes the domain models.
fn join(rows: Vec<ModelRow>, sources: Vec<SourceRow>) -> Result<Vec<StoredModel>, sqlx::Error> {
    let mut sources = sources.into_iter().map(source_of).peekable();
    let mut models = Vec::with_capacity(rows.len());
    for row in rows {
        while sources.next_if(|(m, _)| *m < row.id).is_some() {}
        let mut own = Vec::new();
        while let Some((_, s)) = sources.next_if(|(m, _)| *m == row.id) {
            own.push(s);
        }
        models.push(row.into_model(own)?);
    }
    Ok(models)
}

/// The model with this id, if any.
pub async fn get(db: &Db, id: i64) -> Result<Option<StoredModel>, sqlx::Error> {
    let (rows, sources): (Vec<ModelRow>, Vec<SourceRow>) = on_db!(db, p => {
        let rows = sqlx::query_as(concat!("SELECT ", model_columns!(), " FROM models WHERE id = $1"))
            .bind(id)
            .fetch_all(p)
            .await?;
        let sources = sqlx::query_as(
            "SELECT model_id, log_id, log_name, log_sha256 FROM model_logs \
             WHERE model_id = $1 ORDER BY position",
        )
        .bind(id)
        .fetch_all(p)
        .await?;
        (rows, sources)
    });
    Ok(join(rows, sources)?.pop())
}

/// The filter of [`list`], written once for the page and for its sources.
macro_rules! model_filter {
    () => {
        "($1 IS NULL OR kind = $1) AND ($2 IS NULL OR drone = $2) \
         AND ($3 IS NULL OR id IN (SELECT model_id FROM model_logs WHERE log_id = $3)) \
         AND id > $4 ORDER BY id LIMIT $5"
    };
}

/// One page of the models matching `filter`, in id order (oldest first).
pub async fn list(
    db: &Db,
    filter: &ModelFilter,
    page: Page,
) -> Result<Vec<StoredModel>, sqlx::Error> {
    let (rows, sources): (Vec<ModelRow>, Vec<SourceRow>) = on_db!(db, p => {
        let rows = sqlx::query_as(concat!("SELECT ", model_columns!(), " FROM models WHERE ", model_filter!()))
            .bind(&filter.kind)
            .bind(&filter.drone)
            .bind(filter.log)
            .bind(page.after)
            .bind(page.limit)
            .fetch_all(p)
            .await?;
        // The page again as a subquery keeps the sources to one statement on both engines,
        // with no list of ids to bind.
        let sources = sqlx::query_as(concat!(
            "SELECT model_id, log_id, log_name, log_sha256 FROM model_logs \
             WHERE model_id IN (SELECT id FROM models WHERE ",
            model_filter!(),
            ") ORDER BY model_id, position"
        ))
        .bind(&filter.kind)
        .bind(&filter.drone)
        .bind(filter.log)
        .bind(page.after)
        .bind(page.limit)
        .fetch_all(p)
        .await?;
        (rows, sources)
    });
    join(rows, sources)
}

/// Changes the name and/or notes; `None` when there is no such model.
pub async fn patch(
    db: &Db,
    id: i64,
    patch: &ModelPatch,
) -> Result<Option<StoredModel>, sqlx::Error> {
    let changed = retrying!(async {
        let mut tx = db.begin_write().await?;
        let done = on_tx!(&mut tx, conn => sqlx::query(
            "UPDATE models SET name = COALESCE($1, name), notes = COALESCE($2, notes) WHERE id = $3",
        )
        .bind(&patch.name)
        .bind(&patch.notes)
        .bind(id)
        .execute(conn)
        .await?
        .rows_affected());
        tx.commit().await?;
        Ok::<_, sqlx::Error>(done > 0)
    })?;
    if !changed {
        return Ok(None);
    }
    get(db, id).await
}

/// Deletes a model and its source rows; false when there was none.
pub async fn delete(db: &Db, id: i64) -> Result<bool, sqlx::Error> {
    retrying!(async {
        let mut tx = db.begin_write().await?;
        let done = on_tx!(&mut tx, conn => sqlx::query("DELETE FROM models WHERE id = $1")
            .bind(id)
            .execute(conn)
            .await?
            .rows_affected());
        tx.commit().await?;
        Ok::<_, sqlx::Error>(done > 0)
    })
}
