//! The checks every request passes before any handler reads it, in one layer: a Host the
//! server does not answer to (DNS rebinding), a declared body over the limit, a browser's write
//! from another origin, a write without the token, and a body that does not arrive in time.
//! Errors that come back from inside without the service's JSON shape are given it on the way
//! out.

use super::error::AppError;
use super::middleware::{bearer_check, json_error_shape};
use super::AppState;
use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use tower_http::timeout::DeadlineBody;

/// Every request's checks, in order, each refusing with its own JSON error: the Host, the
/// declared body size, then for writes the origin and the token; the body then gets its
/// deadline. One layer rather than one per check: each `from_fn` layer costs a boxed service
/// clone and a boxed future per request, and six of them halved the plain request rate.
pub async fn checks(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let config = &state.config;
    if let Some(refusal) = check_host(config.allowed_hosts.as_deref(), req.headers()) {
        return refusal;
    }
    if let Some(refusal) = limit_declared_body(config.body_limit, req.headers()) {
        return refusal;
    }
    let write = !matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
    if write {
        let allowed = [&config.allowed_origins[..], &config.cors_origins[..]];
        if let Some(why) = cross_origin(req.headers(), &allowed) {
            return AppError::Forbidden {
                code: "cross_origin",
                message: format!("{why}: writes are only taken from this server's own pages"),
            }
            .into_response();
        }
        if let Some(refusal) = bearer_check(config.token.as_deref(), req.headers()) {
            return refusal;
        }
    }
    // The whole body must arrive within the body timeout of its request's start, so a client
    // sending a byte a second cannot hold a connection and a handler.
    let (parts, body) = req.into_parts();
    let body = Body::new(DeadlineBody::new(config.body_timeout, body));
    let (method, uri) = (parts.method.clone(), parts.uri.clone());
    let response = next.run(Request::from_parts(parts, body)).await;
    json_error_shape(&method, &uri, response).await
}

/// The body's length as its `Content-Length` declares it, when it declares one.
pub(super) fn declared_length(headers: &HeaderMap) -> Option<u64> {
    headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok())
}

/// A body whose `Content-Length` is over the limit is refused at once, not after it arrived.
fn limit_declared_body(limit: usize, headers: &HeaderMap) -> Option<Response> {
    declared_length(headers)
        .is_some_and(|n| n > limit as u64)
        .then(|| AppError::PayloadTooLarge { limit }.into_response())
}

/// The Host a request names, without its port, lower-cased (`[::1]` keeps its brackets).
fn host_name(headers: &HeaderMap) -> Option<String> {
    let host = headers.get(header::HOST)?.to_str().ok()?.trim();
    let name = match host.strip_prefix('[') {
        Some(rest) => format!("[{}]", rest.split(']').next()?),
        None => host.rsplit_once(':').map_or(host, |(h, _)| h).to_string(),
    };
    Some(name.to_ascii_lowercase())
}

/// When the server has a list of host names (on loopback it always has), a request naming
/// another Host is refused: a page that rebinds its own name to 127.0.0.1 gets nothing.
fn check_host(allowed: Option<&[String]>, headers: &HeaderMap) -> Option<Response> {
    let allowed = allowed?;
    match host_name(headers) {
        Some(name) if allowed.iter().any(|a| a.eq_ignore_ascii_case(&name)) => None,
        found => Some(
            AppError::Forbidden {
                code: "host_not_allowed",
                message: format!(
                    "Host {:?} is not one this server answers to (allowed: {}; set QUADID_ALLOWED_HOSTS)",
                    found.unwrap_or_default(),
                    allowed.join(", ")
                ),
            }
            .into_response(),
        ),
    }
}

/// Writes from a browser page of another origin are refused, token or not. Clients that send
/// neither `Origin` nor `Sec-Fetch-Site` (curl, scripts) are not browsers and pass; so do the
/// dashboard's own same-origin requests and origins listed in `QUADID_ALLOWED_ORIGINS` or
/// `QUADID_CORS_ORIGINS`.
/// Why a write's headers show it comes from another origin, if they do; origins in any of the
/// `allowed` lists may write.
fn cross_origin(headers: &HeaderMap, allowed: &[&[String]]) -> Option<String> {
    let text = |name| headers.get(name).map(|v| v.to_str().unwrap_or("?").trim());
    let origin = text(header::ORIGIN);
    if let Some(origin) = origin {
        if allowed
            .iter()
            .copied()
            .flatten()
            .any(|a| a.eq_ignore_ascii_case(origin))
        {
            return None;
        }
        let host = text(header::HOST).unwrap_or("");
        let own = origin
            .strip_prefix("http://")
            .or_else(|| origin.strip_prefix("https://"))
            .is_some_and(|rest| !host.is_empty() && rest.eq_ignore_ascii_case(host));
        if !own {
            return Some(format!("Origin {origin:?} is not this server ({host})"));
        }
    }
    match headers
        .get("sec-fetch-site")
        .map(|v| v.to_str().unwrap_or("?"))
    {
        None | Some("same-origin") | Some("none") => None,
        // An allowed Origin was checked above; the fetch metadata then only repeats it.
        Some(_) if origin.is_some() => None,
        Some(site) => Some(format!("Sec-Fetch-Site {site:?}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    fn headers(pairs: &[(&'static str, &'static str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.insert(*k, HeaderValue::from_static(v));
        }
        h
    }

    #[test]
    fn hosts_are_read_without_their_ports() {
        let name = |v| host_name(&headers(&[("host", v)]));
        assert_eq!(name("127.0.0.1:8080").as_deref(), Some("127.0.0.1"));
        assert_eq!(name("LocalHost").as_deref(), Some("localhost"));
        assert_eq!(name("[::1]:8080").as_deref(), Some("[::1]"));
    }

    #[test]
    fn same_origin_and_non_browser_writes_pass_and_others_do_not() {
        let none: &[&[String]] = &[];
        let own = headers(&[
            ("host", "127.0.0.1:8080"),
            ("origin", "http://127.0.0.1:8080"),
        ]);
        assert_eq!(cross_origin(&own, none), None);
        assert_eq!(
            cross_origin(&headers(&[("host", "127.0.0.1:8080")]), none),
            None
        );
        let other = headers(&[
            ("host", "127.0.0.1:8080"),
            ("origin", "http://evil.example"),
        ]);
        assert!(cross_origin(&other, none).is_some());
        let null = headers(&[("host", "127.0.0.1:8080"), ("origin", "null")]);
        assert!(cross_origin(&null, none).is_some());
        let site = headers(&[("host", "127.0.0.1:8080"), ("sec-fetch-site", "cross-site")]);
        assert!(cross_origin(&site, none).is_some());
        let listed = ["http://evil.example".to_string()];
        assert_eq!(cross_origin(&other, &[&listed[..]]), None);
    }
}

/// The CORS layer for `origins` (`QUADID_CORS_ORIGINS`), or none when the list is empty (CORS
/// off: no `Access-Control-Allow-Origin` is ever sent). The named origins may send the token
/// and JSON or CSV bodies with every method the API has; an origin that does not parse as a
/// header value was refused at start.
pub fn cors(origins: &[String]) -> Option<tower_http::cors::CorsLayer> {
    use tower_http::cors::{AllowOrigin, CorsLayer};
    if origins.is_empty() {
        return None;
    }
    let values = origins
        .iter()
        .filter_map(|o| axum::http::HeaderValue::from_str(o).ok());
    Some(
        CorsLayer::new()
            .allow_origin(AllowOrigin::list(values))
            .allow_methods([
                Method::GET,
                Method::HEAD,
                Method::POST,
                Method::PATCH,
                Method::DELETE,
            ])
            .allow_headers([header::AUTHORIZATION, header::CONTENT_TYPE])
            .expose_headers([header::LOCATION, header::RETRY_AFTER])
            .max_age(std::time::Duration::from_secs(600)),
    )
}
