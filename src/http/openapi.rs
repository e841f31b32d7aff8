//! `GET /api/openapi.json`: the hand-written contract api/openapi.yaml, served as JSON.

use axum::Json;
use serde_json::Value;
use std::sync::OnceLock;

/// The YAML text, embedded at compile time.
pub const OPENAPI_YAML: &str = include_str!("../../api/openapi.yaml");

/// The contract as a JSON value, parsed once.
pub fn spec() -> &'static Value {
    static SPEC: OnceLock<Value> = OnceLock::new();
    // A test parses the same text, so a malformed spec fails the build's tests, not a request.
    SPEC.get_or_init(|| {
        serde_yaml_ng::from_str(OPENAPI_YAML).expect("api/openapi.yaml is valid YAML")
    })
}

pub async fn get_openapi() -> Json<&'static Value> {
    Json(spec())
}
