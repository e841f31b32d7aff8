//! The one error type of the service and its one JSON shape,
//! `{"error": {"code": "...", "message": "..."}}`.
//!
//! Client mistakes say what is wrong and where; server faults are logged in full and reach the
//! client only as a generic 500, so no SQL or file path leaks.

use crate::model::ModelError;
use crate::simulate::SimError;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde_json::json;

/// Why a request failed.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// The request itself is wrong: bad data, bad parameters, unknown columns.
    #[error("{message}")]
    Invalid { code: &'static str, message: String },
    /// The request is well formed but the data cannot give what was asked (a fit that cannot
    /// start, too few samples).
    #[error("{message}")]
    Unprocessable { code: &'static str, message: String },
    #[error("{resource} {id} does not exist")]
    NotFound { resource: &'static str, id: i64 },
    #[error("no route for {method} {path}")]
    NoRoute { method: String, path: String },
    #[error("{method} is not allowed on {path} (allowed: {allowed})")]
    MethodNotAllowed {
        method: String,
        path: String,
        allowed: String,
    },
    #[error("{0}")]
    Unauthorized(&'static str),
    #[error("unsupported content type {found:?}: expected {expected}")]
    UnsupportedMediaType {
        found: String,
        expected: &'static str,
    },
    #[error("the request body is over the limit of {limit} bytes")]
    PayloadTooLarge { limit: usize },
    #[error("{message}")]
    Conflict { code: &'static str, message: String },
    /// Refused whoever asks: a write from another origin, a Host the server does not serve.
    #[error("{message}")]
    Forbidden { code: &'static str, message: String },
    /// The body did not arrive within the body timeout.
    #[error(
        "the request body did not arrive within the server's body timeout (QUADID_BODY_TIMEOUT)"
    )]
    RequestTimeout,
    /// The server is at a limit (compute deadline, queue, connections); try again later.
    /// Its message is shown: it names the limit, not the server's internals.
    #[error("{message}")]
    Unavailable { code: &'static str, message: String },
    #[error("database error: {0}")]
    Database(#[from] sqlx::Error),
    #[error("internal error: {0}")]
    Internal(String),
}

impl AppError {
    pub fn invalid(code: &'static str, message: impl Into<String>) -> Self {
        Self::Invalid {
            code,
            message: message.into(),
        }
    }

    pub fn status(&self) -> StatusCode {
        match self {
            Self::Invalid { .. } => StatusCode::BAD_REQUEST,
            Self::Unprocessable { .. } => StatusCode::UNPROCESSABLE_ENTITY,
            Self::NotFound { .. } | Self::NoRoute { .. } => StatusCode::NOT_FOUND,
            Self::MethodNotAllowed { .. } => StatusCode::METHOD_NOT_ALLOWED,
            Self::Unauthorized(_) => StatusCode::UNAUTHORIZED,
            Self::UnsupportedMediaType { .. } => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            Self::PayloadTooLarge { .. } => StatusCode::PAYLOAD_TOO_LARGE,
            Self::Conflict { .. } => StatusCode::CONFLICT,
            Self::Forbidden { .. } => StatusCode::FORBIDDEN,
            Self::RequestTimeout => StatusCode::REQUEST_TIMEOUT,
            Self::Unavailable { .. } => StatusCode::SERVICE_UNAVAILABLE,
            Self::Database(_) | Self::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// The stable, machine-readable part of the error.
    pub fn code(&self) -> &'static str {
        match self {
            Self::Invalid { code, .. }
            | Self::Unprocessable { code, .. }
            | Self::Conflict { code, .. }
            | Self::Forbidden { code, .. }
            | Self::Unavailable { code, .. } => code,
            Self::RequestTimeout => "request_timeout",
            Self::NotFound { .. } => "not_found",
            Self::NoRoute { .. } => "no_route",
            Self::MethodNotAllowed { .. } => "method_not_allowed",
            Self::Unauthorized(_) => "unauthorized",
            Self::UnsupportedMediaType { .. } => "unsupported_media_type",
            Self::PayloadTooLarge { .. } => "payload_too_large",
            Self::Database(_) | Self::Internal(_) => "internal",
        }
    }
}

/// The JSON error body for any status, code and message.
pub fn error_response(status: StatusCode, code: &str, message: &str) -> Response {
    let body = json!({ "error": { "code": code, "message": message } });
    (status, axum::Json(body)).into_response()
}

impl IntoResponse for AppError {
    fn into_response(self) -> Response {
        let status = self.status();
        if let Self::Unavailable { .. } = self {
            tracing::warn!(error = %self, "request refused");
            let mut response = error_response(status, self.code(), &self.to_string());
            response
                .headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from_static("5"));
            return response;
        }
        if status.is_server_error() {
            tracing::error!(error = %self, "request failed");
            return error_response(
                status,
                self.code(),
                "internal server error; the server log has the details",
            );
        }
        let mut response = error_response(status, self.code(), &self.to_string());
        if let Self::Unauthorized(_) = self {
            response
                .headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        response
    }
}

impl From<crate::api::RequestError> for AppError {
    fn from(e: crate::api::RequestError) -> Self {
        Self::invalid(e.code, e.message)
    }
}

impl From<ModelError> for AppError {
    fn from(e: ModelError) -> Self {
        Self::invalid("invalid_model", e.to_string())
    }
}

impl From<SimError> for AppError {
    fn from(e: SimError) -> Self {
        Self::invalid("invalid_simulation", e.to_string())
    }
}

/// A result whose error is the service's error.
pub type AppResult<T> = Result<T, AppError>;
