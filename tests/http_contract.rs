//! api/openapi.yaml and the router held to each other, both ways.
#![cfg(feature = "server")]

use axum::body::Body;
use axum::http::{Method, Request};
use quadid::http::routes::routes;
use quadid::http::{app, openapi, AppState, Config};
use serde_json::Value;
use std::collections::BTreeSet;
use tower::ServiceExt;

const METHODS: [&str; 7] = ["get", "post", "put", "patch", "delete", "head", "options"];

/// (METHOD, path) of every operation in the spec.
fn documented() -> BTreeSet<(String, String)> {
    let paths = openapi::spec()["paths"]
        .as_object()
        .expect("the spec has paths");
    let mut out = BTreeSet::new();
    for (path, item) in paths {
        for method in METHODS {
            if item.get(method).is_some() {
                out.insert((method.to_ascii_uppercase(), path.clone()));
            }
        }
    }
    out
}

fn served() -> BTreeSet<(String, String)> {
    routes()
        .into_iter()
        .map(|r| (r.method.to_string(), r.path.to_string()))
        .collect()
}

#[test]
fn every_route_in_the_router_is_in_the_spec() {
    let missing: Vec<_> = served().difference(&documented()).cloned().collect();
    assert!(
        missing.is_empty(),
        "routes not in api/openapi.yaml: {missing:?}"
    );
}

#[test]
fn every_operation_in_the_spec_is_in_the_router() {
    let missing: Vec<_> = documented().difference(&served()).cloned().collect();
    assert!(
        missing.is_empty(),
        "operations in api/openapi.yaml with no route: {missing:?}"
    );
}

#[test]
fn route_paths_are_unique_per_method() {
    let all = routes();
    assert_eq!(
        all.len(),
        served().len(),
        "a method and path appear twice in the route table"
    );
}

/// Resolves a local JSON pointer such as `#/components/schemas/Log`.
fn resolve<'a>(spec: &'a Value, reference: &str) -> Option<&'a Value> {
    spec.pointer(reference.strip_prefix('#')?)
}

fn refs(value: &Value, out: &mut Vec<String>) {
    match value {
        Value::Object(map) => {
            if let Some(Value::String(r)) = map.get("$ref") {
                out.push(r.clone());
            }
            map.values().for_each(|v| refs(v, out));
        }
        Value::Array(items) => items.iter().for_each(|v| refs(v, out)),
        _ => {}
    }
}

#[test]
fn every_reference_in_the_spec_resolves() {
    let spec = openapi::spec();
    let mut all = Vec::new();
    refs(spec, &mut all);
    assert!(!all.is_empty());
    for r in all {
        assert!(resolve(spec, &r).is_some(), "dangling $ref {r}");
    }
}

#[test]
fn every_operation_documents_its_errors_in_the_one_shape() {
    let spec = openapi::spec();
    for (method, path) in documented() {
        let op = &spec["paths"][&path][method.to_ascii_lowercase()];
        let responses = op["responses"]
            .as_object()
            .unwrap_or_else(|| panic!("{method} {path} has no responses"));
        for (status, response) in responses
            .iter()
            .filter(|(s, _)| s.starts_with('4') || s.starts_with('5'))
        {
            let response = match response.get("$ref").and_then(Value::as_str) {
                Some(r) => resolve(spec, r).expect("resolves"),
                None => response,
            };
            let schema = &response["content"]["application/json"]["schema"]["$ref"];
            assert_eq!(
                schema, "#/components/schemas/Error",
                "{method} {path} {status}"
            );
        }
    }
}

/// Each route, asked with its own method, reaches a handler: not the no-route fallback and not
/// a 405 (the table binds each handler to its method, and this checks the binding serves).
#[tokio::test]
async fn every_route_reaches_a_handler_with_its_method() {
    let dir = tempfile::tempdir().expect("temp dir");
    let pool = quadid::store::open(&dir.path().join("c.db"), 2)
        .await
        .expect("open");
    let router = app(AppState::new(pool, Config::default()));
    for route in routes() {
        let uri = route.path.replace("{id}", "424242");
        let req = Request::builder()
            .method(route.method.clone())
            .uri(&uri)
            .body(Body::empty())
            .expect("request");
        let response = router.clone().oneshot(req).await.expect("infallible");
        let status = response.status();
        let bytes = axum::body::to_bytes(response.into_body(), 1 << 20)
            .await
            .expect("body");
        let body: Value = serde_json::from_slice(&bytes).unwrap_or(Value::Null);
        assert_ne!(
            body["error"]["code"], "no_route",
            "{} {}",
            route.method, route.path
        );
        assert_ne!(status.as_u16(), 405, "{} {}", route.method, route.path);
    }
    // And a method the table does not list is refused in the error shape.
    let req = Request::builder()
        .method(Method::PUT)
        .uri("/api/logs")
        .body(Body::empty())
        .expect("request");
    let response = router.oneshot(req).await.expect("infallible");
    assert_eq!(response.status(), 405);
    let bytes = axum::body::to_bytes(response.into_body(), 1 << 20)
        .await
        .expect("body");
    let body: Value = serde_json::from_slice(&bytes).expect("json");
    assert_eq!(body["error"]["code"], "method_not_allowed");
}

/// The `{name}` segments of a path.
fn path_params(path: &str) -> BTreeSet<String> {
    path.split('/')
        .filter_map(|s| s.strip_prefix('{')?.strip_suffix('}').map(str::to_string))
        .collect()
}

#[test]
fn every_path_parameter_is_declared_in_the_spec() {
    let spec = openapi::spec();
    for (method, path) in documented() {
        let item = &spec["paths"][&path];
        let op = &item[method.to_ascii_lowercase()];
        let mut declared = BTreeSet::new();
        for p in item["parameters"]
            .as_array()
            .into_iter()
            .chain(op["parameters"].as_array())
            .flatten()
        {
            let p = match p.get("$ref").and_then(Value::as_str) {
                Some(r) => resolve(spec, r).expect("resolves"),
                None => p,
            };
            if p["in"] == "path" {
                declared.insert(p["name"].as_str().expect("name").to_string());
            }
        }
        assert_eq!(declared, path_params(&path), "{method} {path}");
    }
}

/// Ids are 64-bit and positive in the contract, as the server reads them, so a generated
/// request within the schema is never refused for its id's size.
#[test]
fn ids_have_int64_bounds_and_id_lists_a_size_limit() {
    let spec = openapi::spec();
    let id = &spec["components"]["schemas"]["Id"];
    assert_eq!(id["format"], "int64");
    assert_eq!(id["minimum"], 1);
    assert_eq!(id["maximum"], i64::MAX);
    let compare = &spec["paths"]["/api/compare"]["post"]["requestBody"]["content"]
        ["application/json"]["schema"]["properties"]["model_ids"];
    assert_eq!(compare["maxItems"], quadid::api::limits::MAX_IDS);
    let fit = &spec["components"]["schemas"]["HeightFitRequest"]["properties"]["log_ids"];
    assert_eq!(fit["maxItems"], quadid::api::limits::MAX_IDS);
}

/// What every route can answer before its handler runs is documented on every operation.
#[test]
fn every_operation_documents_the_refusals_of_the_layers() {
    let spec = openapi::spec();
    for (method, path) in documented() {
        let responses = &spec["paths"][&path][method.to_ascii_lowercase()]["responses"];
        assert!(responses.get("403").is_some(), "{method} {path}: no 403");
        if method == "POST" || method == "PATCH" {
            for status in ["408", "413", "415"] {
                assert!(
                    responses.get(status).is_some(),
                    "{method} {path}: no {status}"
                );
            }
        }
    }
}
