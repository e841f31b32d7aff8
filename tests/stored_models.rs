//! Models stored by quadid 0.1 read back as typed fits: `tests/fixtures/models_0.1.json` holds
//! the `models` rows (and their sources) that quadid 0.1's server wrote for one fit of every
//! kind and both theoretical models on data/'s logs, taken from its SQLite file. Inserted as
//! they were, before the result's schema version was recorded, they must decode, give back
//! the same result JSON the API answered with, and rebuild the same system from the fit.

mod common;

use common::{fresh_db, suite_engine, Engine};
use quadid::identify::{Fit, FitKind};
use quadid::store::{self, Db, ModelFilter, Page};
use serde_json::Value;

fn fixture() -> Vec<Value> {
    serde_json::from_str(include_str!("fixtures/models_0.1.json")).expect("the fixture is JSON")
}

fn text(row: &Value, key: &str) -> Option<String> {
    row[key].as_str().map(str::to_string)
}

/// Inserts a row as quadid 0.1 did: no `result_version` column.
async fn insert_old(db: &Db, row: &Value) {
    const SQL: &str = "INSERT INTO models (id, kind, name, notes, method, drone, tf, fit_percent, \
        status, result, settings, \"window\", quadid_version) \
        VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13)";
    macro_rules! bind_all {
        ($q:expr) => {
            $q.bind(row["id"].as_i64())
                .bind(text(row, "kind"))
                .bind(text(row, "name"))
                .bind(text(row, "notes"))
                .bind(text(row, "method"))
                .bind(text(row, "drone"))
                .bind(text(row, "tf"))
                .bind(row["fit_percent"].as_f64())
                .bind(text(row, "status"))
                .bind(text(row, "result"))
                .bind(text(row, "settings"))
                .bind(text(row, "window"))
                .bind(text(row, "quadid_version"))
        };
    }
    match db {
        Db::Sqlite(p) => bind_all!(sqlx::query(SQL)).execute(p).await.map(drop),
        Db::Postgres(p) => bind_all!(sqlx::query(SQL)).execute(p).await.map(drop),
    }
    .expect("a quadid 0.1 row inserts");
}

/// A fresh database of the suite's engine with the fixture's rows in it (the first part is
/// kept for as long as the database is used), or none when that engine is not set up.
async fn fixture_db() -> Option<(common::TestDb, Db)> {
    let test_db = fresh_db(suite_engine()).await?;
    let db = Db::connect(&test_db.url, 2)
        .await
        .expect("opens and migrates");
    for row in &fixture() {
        insert_old(&db, row).await;
    }
    Some((test_db, db))
}

async fn set_column(db: &Db, sql: &'static str, id: i64) {
    match db {
        Db::Sqlite(p) => sqlx::query(sql).bind(id).execute(p).await.map(drop),
        Db::Postgres(p) => sqlx::query(sql).bind(id).execute(p).await.map(drop),
    }
    .expect("updates");
}

#[tokio::test]
async fn rows_written_by_quadid_0_1_read_back_as_typed_fits() {
    let engine = suite_engine();
    let Some((_test_db, db)) = fixture_db().await else {
        eprintln!("skipped: QUADID_TEST_POSTGRES is not set");
        return;
    };
    let rows = fixture();
    let models = store::models::list(&db, &ModelFilter::default(), Page::ALL)
        .await
        .expect("every row decodes");
    assert_eq!(models.len(), rows.len());
    let mut kinds = Vec::new();
    for (row, m) in rows.iter().zip(&models) {
        let kind = text(row, "kind").expect("a kind");
        kinds.push(m.kind());
        assert_eq!(m.kind().as_str(), kind);
        // What the API shows is what quadid 0.1 stored, field for field.
        let shown = serde_json::to_value(m).expect("serialises");
        let result: Value = serde_json::from_str(&text(row, "result").expect("result")).unwrap();
        let settings: Value = serde_json::from_str(&text(row, "settings").unwrap()).unwrap();
        assert_eq!(shown["result"], result, "model {} ({kind}): result", m.id);
        assert_eq!(
            shown["settings"], settings,
            "model {} ({kind}): settings",
            m.id
        );
        assert_eq!(shown["method"].as_str(), row["method"].as_str(), "{kind}");
        assert_eq!(shown["status"].as_str(), row["status"].as_str(), "{kind}");
        assert_eq!(shown["fit_percent"].as_f64(), row["fit_percent"].as_f64());
        let window: Option<Value> = text(row, "window").map(|w| serde_json::from_str(&w).unwrap());
        assert_eq!(
            shown["window"],
            window.unwrap_or(Value::Null),
            "{kind}: window"
        );
        // The system rebuilt from the typed fit is the one stored with it: the same numbers
        // (a height loop's Padé form included), not merely close ones.
        assert_eq!(m.fit.model(), m.tf, "model {} ({kind}): system", m.id);
    }
    for kind in FitKind::ALL {
        assert!(kinds.contains(&kind), "the fixture has a {kind} model");
    }
    // Typed answers without a key: the height fits give their mass, the pitch fits eq 48.
    for m in &models {
        match &m.fit {
            Fit::Height(h) => {
                assert!(h.mass_kg > 0.0 && h.status.is_converged(), "{}", m.id);
                assert_eq!(m.fit.height_loop().map(|l| l.0), Some(h.mass_kg));
            }
            Fit::PitchSine(_) | Fit::PitchTable(_) | Fit::PitchTime(_) | Fit::TheoryPitch(_) => {
                assert!(m.fit.pitch_model().is_some(), "{}: eq 48's form", m.id)
            }
            _ => {}
        }
    }
    if engine == Engine::Sqlite {
        // A row from a newer quadid, or of a kind this build does not know, is an error that
        // names the model rather than a guess.
        let id = models[0].id;
        set_column(
            &db,
            "UPDATE models SET result_version = 99 WHERE id = $1",
            id,
        )
        .await;
        let err = store::models::get(&db, id).await.expect_err("too new");
        let message = format!("{err}");
        assert!(message.contains(&format!("model {id}")), "{message}");
        assert!(message.contains("99"), "{message}");
        set_column(
            &db,
            "UPDATE models SET result_version = 1, kind = 'bode' WHERE id = $1",
            id,
        )
        .await;
        let message = format!(
            "{}",
            store::models::get(&db, id).await.expect_err("unknown")
        );
        assert!(message.contains("\"bode\""), "{message}");
    }
    db.close().await;
}

#[tokio::test]
async fn the_newest_models_are_the_last_of_the_whole_list_and_the_kinds_each_once() {
    let Some((_test_db, db)) = fixture_db().await else {
        eprintln!("skipped: QUADID_TEST_POSTGRES is not set");
        return;
    };
    let ids = |models: &[store::StoredModel]| models.iter().map(|m| m.id).collect::<Vec<_>>();
    let all = store::models::list(&db, &ModelFilter::default(), Page::ALL)
        .await
        .expect("lists");
    assert!(all.len() >= 5, "the fixture has models of several kinds");
    for limit in [0, 1, 3, all.len(), all.len() + 5] {
        let newest = store::models::newest(&db, &ModelFilter::default(), limit)
            .await
            .expect("reads");
        let tail = &all[all.len().saturating_sub(limit)..];
        assert_eq!(ids(&newest), ids(tail), "the newest {limit}");
        // Sources and tags go with their own models.
        for (n, t) in newest.iter().zip(tail) {
            assert_eq!(n.sources.len(), t.sources.len(), "model {}", n.id);
        }
    }
    let kind = all[0].kind().as_str().to_string();
    let of_kind = ModelFilter {
        kind: Some(kind.clone()),
        ..Default::default()
    };
    let listed = store::models::list(&db, &of_kind, Page::ALL).await.unwrap();
    let newest = store::models::newest(&db, &of_kind, 1).await.unwrap();
    assert_eq!(ids(&newest), ids(&listed[listed.len() - 1..]), "{kind}");
    let mut kinds: Vec<String> = all.iter().map(|m| m.kind().as_str().to_string()).collect();
    kinds.sort();
    kinds.dedup();
    assert_eq!(store::models::kinds(&db).await.expect("kinds"), kinds);
    db.close().await;
}
