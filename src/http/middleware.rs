//! Cross-cutting pieces: the bearer-token check on writes, the JSON shape for errors that axum
//! or tower produce before a handler runs, and turning a handler panic into a 500.

use super::error::{error_response, AppError};
use axum::body::Body;
use axum::http::{header, HeaderMap, Method, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};
use std::any::Any;

/// Writes (POST, PUT, PATCH, DELETE) need `Authorization: Bearer TOKEN` when a token is
/// configured (`expected`); reads stay open so results can be browsed and plotted without one.
/// The refusal for a write whose headers lack it, if they do.
pub fn bearer_check(expected: Option<&str>, headers: &HeaderMap) -> Option<Response> {
    let expected = expected?;
    match bearer(headers) {
        None => Some(
            AppError::Unauthorized("this write needs `Authorization: Bearer TOKEN`")
                .into_response(),
        ),
        Some(given) if !same_secret(given, expected) => {
            Some(AppError::Unauthorized("the bearer token is not the server's").into_response())
        }
        Some(_) => None,
    }
}

fn bearer(headers: &HeaderMap) -> Option<&str> {
    let value = headers.get(header::AUTHORIZATION)?.to_str().ok()?;
    let (scheme, token) = value.split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| token.trim())
}

/// Compares two secrets in time independent of where they differ, and of their lengths:
/// both are hashed to 32 bytes first, then every byte is compared.
pub fn same_secret(given: &str, expected: &str) -> bool {
    let (a, b) = (
        Sha256::digest(given.as_bytes()),
        Sha256::digest(expected.as_bytes()),
    );
    let diff = a
        .iter()
        .zip(b.iter())
        .fold(0u8, |acc, (x, y)| acc | (x ^ y));
    std::hint::black_box(diff) == 0
}

/// Rewrites an error response that is not already JSON (axum's 405, a rejected body, a layer's
/// plain-text error) to the request `method uri` into the service's error shape, so clients
/// parse one format.
pub async fn json_error_shape(method: &Method, uri: &Uri, response: Response) -> Response {
    let status = response.status();
    if !(status.is_client_error() || status.is_server_error()) || is_json(response.headers()) {
        return response;
    }
    if status == StatusCode::METHOD_NOT_ALLOWED {
        let allowed = response
            .headers()
            .get(header::ALLOW)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
            .to_string();
        let mut out = AppError::MethodNotAllowed {
            method: method.to_string(),
            path: uri.path().to_string(),
            allowed: allowed.clone(),
        }
        .into_response();
        if let Ok(v) = allowed.parse() {
            out.headers_mut().insert(header::ALLOW, v);
        }
        return out;
    }
    let text = axum::body::to_bytes(response.into_body(), 4096)
        .await
        .unwrap_or_default();
    let text = String::from_utf8_lossy(&text);
    let message = if text.trim().is_empty() {
        status.canonical_reason().unwrap_or("error")
    } else {
        text.trim()
    };
    error_response(status, &code_of(status), message)
}

fn is_json(headers: &HeaderMap) -> bool {
    headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"))
}

/// `payload_too_large` from 413 Payload Too Large, and so on.
fn code_of(status: StatusCode) -> String {
    status
        .canonical_reason()
        .unwrap_or("error")
        .to_ascii_lowercase()
        .replace([' ', '-'], "_")
}

/// The answer to a panic in a handler: logged, and a plain 500 to the client.
pub fn panic_response(panic: Box<dyn Any + Send + 'static>) -> Response<Body> {
    let what = panic
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| panic.downcast_ref::<&str>().copied())
        .unwrap_or("unknown panic");
    AppError::Internal(format!("handler panicked: {what}")).into_response()
}

/// The fallback for paths that match no route.
pub async fn no_route(method: Method, uri: axum::http::Uri) -> AppError {
    AppError::NoRoute {
        method: method.to_string(),
        path: uri.path().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::extract::Request;
    use axum::routing::get;
    use axum::Router;
    use tower::ServiceExt;
    use tower_http::catch_panic::CatchPanicLayer;

    async fn boom() -> &'static str {
        panic!("index out of bounds")
    }

    #[tokio::test]
    async fn a_panicking_handler_answers_500_in_the_error_shape() {
        let router: Router = Router::new()
            .route("/boom", get(boom))
            .layer(CatchPanicLayer::custom(panic_response));
        let req = Request::builder()
            .uri("/boom")
            .body(Body::empty())
            .expect("request");
        let response = router.oneshot(req).await.expect("infallible");
        assert_eq!(response.status(), StatusCode::INTERNAL_SERVER_ERROR);
        let bytes = axum::body::to_bytes(response.into_body(), 4096)
            .await
            .expect("body");
        let body: serde_json::Value = serde_json::from_slice(&bytes).expect("json");
        assert_eq!(body["error"]["code"], "internal");
        // The panic's text is logged, not shown.
        assert!(!body.to_string().contains("index out of bounds"));
    }

    #[test]
    fn secrets_compare_equal_only_when_equal() {
        assert!(same_secret("s3cret", "s3cret"));
        assert!(!same_secret("s3cret", "s3creT"));
        assert!(!same_secret("", "s3cret"));
    }

    #[test]
    fn status_codes_read_as_snake_case() {
        assert_eq!(code_of(StatusCode::PAYLOAD_TOO_LARGE), "payload_too_large");
        assert_eq!(code_of(StatusCode::REQUEST_TIMEOUT), "request_timeout");
    }
}
