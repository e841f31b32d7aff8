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

    /// The body is buffered within the limits, then read by [`crate::api::decode`].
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
        Ok(Self(crate::api::decode(&bytes)?))
    }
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
