//! axum's extractors with their rejections turned into [`AppError`], so a malformed body,
//! query or path gets the same JSON error shape as everything else.

use super::error::AppError;
use super::AppState;
use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, StatusCode};
use serde::de::DeserializeOwned;

/// A JSON body (`Content-Type: application/json`).
pub struct Json<T>(pub T);

/// Query parameters.
pub struct Query<T>(pub T);

/// Path parameters.
pub struct Path<T>(pub T);

/// The request's content type, or "none".
pub fn content_type(headers: &HeaderMap) -> String {
    headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("none")
        .to_string()
}

/// Maps an axum rejection by its status: 413 and 415 keep theirs, the rest is a 400 with
/// axum's own description (which names the line and column of bad JSON, or the bad field).
fn rejection(
    status: StatusCode,
    text: String,
    code: &'static str,
    found: String,
    limit: usize,
) -> AppError {
    // The body deadline's error reaches here as a failure to buffer the body.
    if text.contains("data was not received within the designated timeout") {
        return AppError::RequestTimeout;
    }
    match status {
        StatusCode::PAYLOAD_TOO_LARGE => AppError::PayloadTooLarge { limit },
        StatusCode::UNSUPPORTED_MEDIA_TYPE => AppError::UnsupportedMediaType {
            found,
            expected: "application/json",
        },
        _ => AppError::invalid(code, text),
    }
}

/// `application/json` or a `+json` type, as axum's own extractor takes.
fn is_json(content_type: &str) -> bool {
    let mime = content_type.split(';').next().unwrap_or("").trim();
    let mime = mime.to_ascii_lowercase();
    mime == "application/json" || (mime.starts_with("application/") && mime.ends_with("+json"))
}

impl<T: DeserializeOwned> FromRequest<AppState> for Json<T> {
    type Rejection = AppError;

    /// Every JSON body of the API is an object: an array is refused here, since serde would
    /// otherwise read one into a struct field by field.
    async fn from_request(req: Request, state: &AppState) -> Result<Self, AppError> {
        let found = content_type(req.headers());
        let limit = state.config.body_limit;
        if !is_json(&found) {
            return Err(AppError::UnsupportedMediaType {
                found,
                expected: "application/json",
            });
        }
        let bytes = Bytes::from_request(req, state).await.map_err(|e| {
            rejection(
                e.status(),
                e.body_text(),
                "invalid_json",
                found.clone(),
                limit,
            )
        })?;
        let first = bytes.iter().find(|b| !b.is_ascii_whitespace());
        if first.is_some_and(|b| *b != b'{') {
            let message = "the body must be a JSON object";
            return Err(AppError::invalid("invalid_json", message));
        }
        match axum::Json::<T>::from_bytes(&bytes) {
            Ok(axum::Json(value)) => Ok(Self(value)),
            Err(e) => integral_floats_as_integers(&bytes)
                .map(Self)
                .ok_or_else(|| rejection(e.status(), e.body_text(), "invalid_json", found, limit)),
        }
    }
}

/// JSON Schema counts `3.0` as an integer, serde does not: a body that failed to read is read
/// again with every integral number written as an integer (floats take integers too, so
/// nothing else changes). `None` if that does not help, and the first error stands.
fn integral_floats_as_integers<T: DeserializeOwned>(bytes: &[u8]) -> Option<T> {
    fn fix(v: &mut serde_json::Value) -> bool {
        match v {
            serde_json::Value::Number(n) if !(n.is_i64() || n.is_u64()) => {
                let Some(x) = n.as_f64() else { return false };
                if x.fract() == 0.0 && x.abs() < 9.0e15 {
                    *v = serde_json::Value::from(x as i64);
                    return true;
                }
                false
            }
            serde_json::Value::Array(items) => items.iter_mut().fold(false, |a, i| fix(i) | a),
            serde_json::Value::Object(map) => map.values_mut().fold(false, |a, i| fix(i) | a),
            _ => false,
        }
    }
    let mut value: serde_json::Value = serde_json::from_slice(bytes).ok()?;
    fix(&mut value).then_some(())?;
    serde_json::from_value(value).ok()
}

impl<T: DeserializeOwned + Send> FromRequestParts<AppState> for Query<T> {
    type Rejection = AppError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, AppError> {
        match axum::extract::Query::<T>::from_request_parts(parts, state).await {
            Ok(axum::extract::Query(value)) => Ok(Self(value)),
            Err(e) => Err(AppError::invalid("invalid_query", e.body_text())),
        }
    }
}

impl<T: DeserializeOwned + Send> FromRequestParts<AppState> for Path<T> {
    type Rejection = AppError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, AppError> {
        match axum::extract::Path::<T>::from_request_parts(parts, state).await {
            Ok(axum::extract::Path(value)) => Ok(Self(value)),
            Err(e) => Err(AppError::invalid("invalid_path", e.body_text())),
        }
    }
}

/// Maps a body-reading failure (raw uploads, multipart) the same way as a JSON one.
pub fn body_rejection(status: StatusCode, text: String, found: String, limit: usize) -> AppError {
    rejection(status, text, "invalid_body", found, limit)
}
