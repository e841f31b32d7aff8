//! The `models` and `model_logs` tables: stored models and the logs they came from.

use super::group::{self, Grouped};
use super::{from_json, on_db, on_tx, retrying, to_json, Db, Page, Tx};
use crate::identify::fit::DecodeError;
use crate::identify::{Fit, FitKind, FitSettings, FitStatus};
use crate::model::TransferFunction;
use serde::{Deserialize, Serialize};
use sqlx::FromRow;
use std::future::Future;

/// One log a model was built from, as it was then: the sha256 pins the exact bytes, and
/// `log_id` becomes `None` when the log is deleted later.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSource {
    pub log_id: Option<i64>,
    pub name: String,
    pub sha256: String,
}

/// A model about to be stored: its result, the settings that replay it, where it came from.
#[derive(Debug, Clone)]
pub struct NewModel {
    pub name: String,
    pub notes: Option<String>,
    pub drone: Option<String>,
    pub fit: Fit,
    pub settings: FitSettings,
    pub sources: Vec<ModelSource>,
}

/// A stored model with its provenance. `tf` is the system stored with it (the fit's
/// [`Fit::model`] when it was made); the rest of what the API shows (kind, method, status,
/// fit %, windows) is read off `fit`.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredModel {
    pub id: i64,
    pub name: String,
    pub notes: Option<String>,
    pub drone: Option<String>,
    pub tf: TransferFunction,
    pub fit: Fit,
    pub settings: FitSettings,
    pub sources: Vec<ModelSource>,
    /// The tags set on it, sorted.
    pub tags: Vec<String>,
    pub quadid_version: String,
    pub created_at: String,
}

impl StoredModel {
    pub fn kind(&self) -> FitKind {
        self.fit.kind()
    }
}

/// A stored model's fields as the API shows them, with its result as given (whole, or with
/// parts left out by the caller).
#[derive(Serialize)]
pub struct Shown<'a> {
    id: i64,
    kind: FitKind,
    name: &'a str,
    notes: &'a Option<String>,
    method: &'a str,
    drone: &'a Option<String>,
    tf: &'a TransferFunction,
    fit_percent: Option<f64>,
    status: Option<&'a FitStatus>,
    result: serde_json::Value,
    settings: &'a FitSettings,
    window: Option<Vec<[f64; 2]>>,
    sources: &'a [ModelSource],
    tags: &'a [String],
    quadid_version: &'a str,
    created_at: &'a str,
}

impl StoredModel {
    /// The model as the API shows it, with `result` (its fit's JSON, `self.fit.encode().2`,
    /// or a part of it) as its result.
    pub fn shown(&self, result: serde_json::Value) -> Shown<'_> {
        Shown {
            id: self.id,
            kind: self.fit.kind(),
            name: &self.name,
            notes: &self.notes,
            method: self.fit.method(),
            drone: &self.drone,
            tf: &self.tf,
            fit_percent: self.fit.fit_percent(),
            status: self.fit.status(),
            result,
            settings: &self.settings,
            window: self.fit.windows(),
            sources: &self.sources,
            tags: &self.tags,
            quadid_version: &self.quadid_version,
            created_at: &self.created_at,
        }
    }
}

/// The JSON of a stored model, as the API has always shown it, its result whole.
impl Serialize for StoredModel {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.shown(self.fit.encode().2).serialize(s)
    }
}

/// Which models to list; `None` fields do not filter.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct ModelFilter {
    pub kind: Option<String>,
    pub log: Option<i64>,
    pub drone: Option<String>,
    pub tag: Option<String>,
}

pub use crate::api::ModelPatch;

/// A row as stored. `method`, `fit_percent`, `status` and `window` are written from the fit
/// for SQL to filter and sort on, and read back from the fit itself.
#[derive(FromRow)]
struct ModelRow {
    id: i64,
    kind: String,
    name: String,
    notes: Option<String>,
    drone: Option<String>,
    tf: String,
    result: String,
    result_version: i64,
    settings: String,
    quadid_version: String,
    created_at: String,
}

impl ModelRow {
    fn into_model(self, sources: Vec<ModelSource>) -> Result<StoredModel, sqlx::Error> {
        let undecodable = |column: &str, e: DecodeError| sqlx::Error::ColumnDecode {
            index: format!("models.{column} of model {}", self.id),
            source: Box::new(e),
        };
        let fit = Fit::decode(&self.kind, self.result_version, &self.result)
            .map_err(|e| undecodable("result", e))?;
        let settings = FitSettings::decode(fit.kind(), &self.settings)
            .map_err(|e| undecodable("settings", e))?;
        Ok(StoredModel {
            id: self.id,
            tf: from_json("tf", &self.tf)?,
            fit,
            settings,
            name: self.name,
            notes: self.notes,
            drone: self.drone,
            sources,
            tags: Vec::new(),
            quadid_version: self.quadid_version,
            created_at: self.created_at,
        })
    }
}

#[derive(FromRow)]
struct TagRow {
    model_id: i64,
    tag: String,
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
        "id, kind, name, notes, drone, tf, result, result_version, settings, quadid_version, created_at"
    };
}

/// Stores models and their sources in one transaction (all or none); fails with a foreign-key
/// violation if a source log is gone. The models of fits finishing together are committed
/// together ([`group`]), each fit's still all or none.
pub async fn insert_all(db: &Db, models: Vec<NewModel>) -> Result<Vec<StoredModel>, sqlx::Error> {
    group::insert(db, Models(models)).await
}

/// The models of one fit, stored all or none.
struct Models(Vec<NewModel>);

impl Grouped for Models {
    type Stored = Vec<StoredModel>;
    fn insert_in<'a>(
        &'a self,
        tx: &'a mut Tx,
    ) -> impl Future<Output = Result<Self::Stored, sqlx::Error>> + Send + 'a {
        async move {
            let mut stored = Vec::with_capacity(self.0.len());
            for model in &self.0 {
                stored.push(insert(tx, model).await?);
            }
            Ok(stored)
        }
    }
}

/// Stores one model and its sources inside `tx`.
pub async fn insert(tx: &mut Tx, model: &NewModel) -> Result<StoredModel, sqlx::Error> {
    let tf = model.fit.model();
    let (kind, version, result) = model.fit.encode();
    on_tx!(tx, conn => {
        let (id, created_at): (i64, String) = sqlx::query_as(
            "INSERT INTO models (kind, name, notes, method, drone, tf, fit_percent, status, result, \
             result_version, settings, \"window\", quadid_version) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13) RETURNING id, created_at",
        )
        .bind(kind.as_str())
        .bind(&model.name)
        .bind(&model.notes)
        .bind(model.fit.method())
        .bind(&model.drone)
        .bind(to_json(&tf))
        .bind(model.fit.fit_percent())
        .bind(model.fit.status().map(|s| s.to_string()))
        .bind(to_json(&result))
        .bind(version)
        .bind(to_json(&model.settings))
        .bind(model.fit.windows().as_ref().map(to_json))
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
        Ok(stored(model, tf, id, created_at))
    })
}

/// The stored form of `model`: what a later read gives back (its JSON is written as TEXT and
/// parsed exactly, so the values are the same).
fn stored(model: &NewModel, tf: TransferFunction, id: i64, created_at: String) -> StoredModel {
    StoredModel {
        id,
        name: model.name.clone(),
        notes: model.notes.clone(),
        drone: model.drone.clone(),
        tf,
        fit: model.fit.clone(),
        settings: model.settings.clone(),
        sources: model.sources.clone(),
        tags: Vec::new(),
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

/// Gives each row its sources and tags (all in model id order) and makes the domain models.
fn join(
    rows: Vec<ModelRow>,
    sources: Vec<SourceRow>,
    tags: Vec<TagRow>,
) -> Result<Vec<StoredModel>, sqlx::Error> {
    let mut sources = sources.into_iter().map(source_of).peekable();
    let mut tags = tags.into_iter().map(|t| (t.model_id, t.tag)).peekable();
    let mut models = Vec::with_capacity(rows.len());
    for row in rows {
        while sources.next_if(|(m, _)| *m < row.id).is_some() {}
        while tags.next_if(|(m, _)| *m < row.id).is_some() {}
        let mut own = Vec::new();
        while let Some((_, s)) = sources.next_if(|(m, _)| *m == row.id) {
            own.push(s);
        }
        let mut own_tags = Vec::new();
        while let Some((_, t)) = tags.next_if(|(m, _)| *m == row.id) {
            own_tags.push(t);
        }
        let mut model = row.into_model(own)?;
        model.tags = own_tags;
        models.push(model);
    }
    Ok(models)
}

/// A model's row with its sources and tags as JSON arrays, so that one query (one round trip,
/// one snapshot) reads a whole model.
#[derive(FromRow)]
struct WholeModelRow {
    #[sqlx(flatten)]
    row: ModelRow,
    /// [[log_id, log_name, log_sha256], …] in their order.
    sources: String,
    /// [tag, …] sorted.
    tags: String,
}

/// The model with this id, if any.
pub async fn get(db: &Db, id: i64) -> Result<Option<StoredModel>, sqlx::Error> {
    let row: Option<WholeModelRow> = match db {
        Db::Sqlite(p) => {
            sqlx::query_as(concat!(
                "SELECT ",
                model_columns!(),
                ", (SELECT json_group_array(json_array(log_id, log_name, log_sha256) ORDER BY position) \
                 FROM model_logs WHERE model_id = models.id) AS sources, \
                 (SELECT json_group_array(tag ORDER BY tag) FROM model_tags \
                 WHERE model_id = models.id) AS tags FROM models WHERE id = $1"
            ))
            .bind(id)
            .fetch_optional(p)
            .await?
        }
        Db::Postgres(p) => {
            sqlx::query_as(concat!(
                "SELECT ",
                model_columns!(),
                ", (SELECT coalesce(json_agg(json_build_array(log_id, log_name, log_sha256) \
                 ORDER BY position), '[]'::json)::text FROM model_logs \
                 WHERE model_id = models.id) AS sources, \
                 (SELECT coalesce(json_agg(tag ORDER BY tag), '[]'::json)::text FROM model_tags \
                 WHERE model_id = models.id) AS tags FROM models WHERE id = $1"
            ))
            .bind(id)
            .fetch_optional(p)
            .await?
        }
    };
    let Some(whole) = row else {
        return Ok(None);
    };
    let undecodable = |column: &str, e: serde_json::Error| sqlx::Error::ColumnDecode {
        index: column.into(),
        source: Box::new(e),
    };
    let sources: Vec<(Option<i64>, String, String)> =
        serde_json::from_str(&whole.sources).map_err(|e| undecodable("sources", e))?;
    let tags: Vec<String> =
        serde_json::from_str(&whole.tags).map_err(|e| undecodable("tags", e))?;
    let sources = sources
        .into_iter()
        .map(|(log_id, name, sha256)| ModelSource {
            log_id,
            name,
            sha256,
        })
        .collect();
    let mut model = whole.row.into_model(sources)?;
    model.tags = tags;
    Ok(Some(model))
}

/// Model `id`'s transfer function alone, if there is such a model: what a step response, a
/// Bode plot or the poles need, without decoding the fit result beside it.
pub async fn get_tf(db: &Db, id: i64) -> Result<Option<TransferFunction>, sqlx::Error> {
    let tf: Option<(String,)> = on_db!(db, p => sqlx::query_as("SELECT tf FROM models WHERE id = $1")
        .bind(id)
        .fetch_optional(p)
        .await)?;
    tf.map(|(text,)| from_json("models.tf", &text)).transpose()
}

/// The conditions of [`list`] and [`newest`], written once for the page and for its sources.
macro_rules! model_conditions {
    () => {
        "($1 IS NULL OR kind = $1) AND ($2 IS NULL OR drone = $2) \
         AND ($3 IS NULL OR id IN (SELECT model_id FROM model_logs WHERE log_id = $3)) \
         AND ($6 IS NULL OR id IN (SELECT model_id FROM model_tags WHERE tag = $6)) \
         AND id > $4"
    };
}

/// [`list`]'s page: the first `$5` ids after `$4`.
macro_rules! model_filter {
    () => {
        concat!(model_conditions!(), " ORDER BY id LIMIT $5")
    };
}

/// The lowest id among the last `$5` that `model_conditions!` lets through: where
/// [`newest`]'s page starts.
macro_rules! oldest_of_newest {
    () => {
        concat!(
            "SELECT min(id) FROM (SELECT id FROM models WHERE ",
            model_conditions!(),
            " ORDER BY id DESC LIMIT $5) AS newest"
        )
    };
}

/// The same parameters to each statement of a page: the filter's, and the page's.
macro_rules! bound {
    ($query:expr, $filter:expr, $page:expr) => {
        $query
            .bind(&$filter.kind)
            .bind(&$filter.drone)
            .bind($filter.log)
            .bind($page.after)
            .bind($page.limit)
            .bind(&$filter.tag)
    };
}

/// One page of the models matching `filter`, in id order (oldest first).
pub async fn list(
    db: &Db,
    filter: &ModelFilter,
    page: Page,
) -> Result<Vec<StoredModel>, sqlx::Error> {
    let (rows, sources, tags): (Vec<ModelRow>, Vec<SourceRow>, Vec<TagRow>) = on_db!(db, p => {
        let rows = bound!(
            sqlx::query_as(concat!("SELECT ", model_columns!(), " FROM models WHERE ", model_filter!())),
            filter,
            page
        )
        .fetch_all(p)
        .await?;
        // The page again as a subquery keeps the sources to one statement on both engines,
        // with no list of ids to bind.
        let sources = bound!(
            sqlx::query_as(concat!(
                "SELECT model_id, log_id, log_name, log_sha256 FROM model_logs \
                 WHERE model_id IN (SELECT id FROM models WHERE ",
                model_filter!(),
                ") ORDER BY model_id, position"
            )),
            filter,
            page
        )
        .fetch_all(p)
        .await?;
        let tags = bound!(
            sqlx::query_as(concat!(
                "SELECT model_id, tag FROM model_tags \
                 WHERE model_id IN (SELECT id FROM models WHERE ",
                model_filter!(),
                ") ORDER BY model_id, tag"
            )),
            filter,
            page
        )
        .fetch_all(p)
        .await?;
        (rows, sources, tags)
    });
    join(rows, sources, tags)
}

/// The newest `limit` models matching `filter`, in id order (oldest first): what a page that
/// shows the recent models reads, in time and memory bounded by `limit` however many are
/// stored. It is [`list`]'s page from the oldest of them, so that a model stored meanwhile
/// (a newer id) changes nothing, and one deleted meanwhile is replaced by the next newer.
pub async fn newest(
    db: &Db,
    filter: &ModelFilter,
    limit: usize,
) -> Result<Vec<StoredModel>, sqlx::Error> {
    let page = Page {
        after: 0,
        limit: i64::try_from(limit).unwrap_or(i64::MAX),
    };
    let oldest: Option<i64> = on_db!(db, p => bound!(
        sqlx::query_scalar(oldest_of_newest!()),
        filter,
        page
    )
    .fetch_one(p)
    .await)?;
    match oldest {
        Some(id) => {
            let from = Page {
                after: id - 1,
                ..page
            };
            list(db, filter, from).await
        }
        None => Ok(Vec::new()),
    }
}

/// The kinds of model stored, each once, in order.
pub async fn kinds(db: &Db) -> Result<Vec<String>, sqlx::Error> {
    on_db!(db, p => sqlx::query_scalar("SELECT DISTINCT kind FROM models ORDER BY kind")
        .fetch_all(p)
        .await)
}

/// Changes the name, notes and/or tags (a list replaces them); `None` when there is no such
/// model. The tags are stored as given: the caller checks and normalises them.
pub async fn patch(
    db: &Db,
    id: i64,
    patch: &ModelPatch,
) -> Result<Option<StoredModel>, sqlx::Error> {
    let changed = retrying!(async {
        let mut tx = db.begin_write().await?;
        let done = on_tx!(&mut tx, conn => {
            let done = sqlx::query(
                "UPDATE models SET name = COALESCE($1, name), notes = COALESCE($2, notes) WHERE id = $3",
            )
            .bind(&patch.name)
            .bind(&patch.notes)
            .bind(id)
            .execute(&mut *conn)
            .await?
            .rows_affected();
            if let (Some(tags), true) = (&patch.tags, done > 0) {
                sqlx::query("DELETE FROM model_tags WHERE model_id = $1")
                    .bind(id)
                    .execute(&mut *conn)
                    .await?;
                for tag in tags {
                    sqlx::query("INSERT INTO model_tags (model_id, tag) VALUES ($1, $2)")
                        .bind(id)
                        .bind(tag)
                        .execute(&mut *conn)
                        .await?;
                }
            }
            Ok::<_, sqlx::Error>(done)
        })?;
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

#[cfg(test)]
mod tests {
    use super::group::{lock, queue, write_queue};
    use super::*;
    use crate::identify::fit::{HeightSpec, TheorySpec};
    use crate::model::height::HeightScheme;

    /// A fit's models: `count` theory models of mass `mass`, their sources the log `source`.
    fn fit(mass: f64, count: usize, source: Option<i64>) -> Vec<NewModel> {
        let spec = TheorySpec::Height(HeightSpec {
            mass,
            kp: 1.0,
            kd: 1.3,
            scheme: HeightScheme::default(),
        });
        let (fit, name) = spec.build().expect("builds");
        (0..count)
            .map(|i| NewModel {
                name: format!("{name} {i}"),
                notes: None,
                drone: None,
                fit: fit.clone(),
                settings: FitSettings::Theory(spec),
                sources: source
                    .map(|id| ModelSource {
                        log_id: Some(id),
                        name: "gone.csv".into(),
                        sha256: "0".repeat(64),
                    })
                    .into_iter()
                    .collect(),
            })
            .collect()
    }

    /// The models of fits waiting in the queue go in together and come back as they would one
    /// fit at a time: 12 fits of 1 to 3 models each, each model its own id and its own fit's
    /// mass; one fit whose source log does not exist (a foreign-key violation, as when the
    /// log is deleted while it is fitted) fails alone and leaves none of its models, the
    /// others stored. The queue is marked as written so that all join before its writer is
    /// started.
    #[tokio::test]
    async fn models_of_fits_waiting_together_are_stored_together_and_a_bad_fit_fails_alone() {
        let dir = tempfile::tempdir().expect("temp dir");
        let db = Db::connect(&dir.path().join("m.db").display().to_string(), 4)
            .await
            .expect("open");
        stored_together_and_a_bad_fit_alone(db).await;
    }

    /// The same on PostgreSQL (`QUADID_TEST_POSTGRES`).
    #[tokio::test]
    async fn on_postgres_models_of_fits_waiting_together_are_stored_together() {
        if let Some(db) = super::super::fresh_postgres("quadid_group").await {
            stored_together_and_a_bad_fit_alone(db).await;
        }
    }

    async fn stored_together_and_a_bad_fit_alone(db: Db) {
        let q = queue::<Models>(&db);
        lock(&q).writing = true;
        let tasks: Vec<_> = (0..12)
            .map(|k| {
                let source = (k == 5).then_some(9_999);
                let models = fit(0.3 + 0.01 * k as f64, 1 + k % 3, source);
                let db = db.clone();
                tokio::spawn(async move { (k, insert_all(&db, models).await) })
            })
            .collect();
        let started = std::time::Instant::now();
        while lock(&q).waiting.len() < 12 {
            assert!(started.elapsed().as_secs() < 10, "the fits did not queue");
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
        tokio::spawn(write_queue(db.clone(), q));
        let mut ids = Vec::new();
        for task in tasks {
            match task.await.expect("task") {
                (5, Err(e)) => assert!(e.to_string().to_lowercase().contains("foreign key"), "{e}"),
                (5, Ok(_)) => panic!("a fit on a log that does not exist was stored"),
                (k, Err(e)) => panic!("fit {k}: {e}"),
                (k, Ok(stored)) => {
                    assert_eq!(stored.len(), 1 + k % 3);
                    for m in stored {
                        let read = get(&db, m.id).await.expect("reads").expect("stored");
                        assert_eq!(read.fit, m.fit);
                        let expected = fit(0.3 + 0.01 * k as f64, 1, None).remove(0).fit;
                        assert_eq!(m.fit, expected, "fit {k}");
                        ids.push(m.id);
                    }
                }
            }
        }
        // 12 fits of 1, 2, 3, 1, … models: 24, less fit 5's 3.
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), 24 - 3);
        assert_eq!(db.count("models").await.expect("count"), 21);
    }
}
