//! Reading a log upload: `multipart/form-data` with a `file` field, or the raw file as the body
//! (`text/csv`, `application/octet-stream`, `application/x-matlab-data`) with the metadata in
//! the query string. Anything else is 415.

use super::error::AppError;
use super::extract::{body_rejection, content_type, Query};
use super::{AppResult, AppState};
use crate::api::UploadFields;
use axum::body::Bytes;
use axum::extract::multipart::MultipartError;
use axum::extract::{FromRequest, FromRequestParts, Multipart, Request};
use axum::RequestExt;
use http_body_util::BodyExt;
use sha2::{Digest, Sha256};

/// The media types a raw upload may have.
const RAW_TYPES: [&str; 3] = [
    "text/csv",
    "application/octet-stream",
    "application/x-matlab-data",
];
const ACCEPTED: &str =
    "multipart/form-data, text/csv, application/octet-stream or application/x-matlab-data";

/// The file and what came with it.
pub struct Upload {
    pub file_name: Option<String>,
    pub bytes: Bytes,
    /// The file's SHA-256, in hex, computed as its bytes arrived.
    pub sha256: String,
    pub fields: UploadFields,
}

/// A file's bytes as they arrive, hashed on the way, so that the hash of a large upload is
/// done when its last byte is in rather than after.
struct Hashed {
    bytes: Vec<u8>,
    hasher: Sha256,
}

impl Hashed {
    /// Room for `expected` bytes (the declared length, at most the limit) from the start.
    fn with_capacity(expected: usize) -> Self {
        Self {
            bytes: Vec::with_capacity(expected),
            hasher: Sha256::new(),
        }
    }

    fn push(&mut self, chunk: &[u8]) {
        self.hasher.update(chunk);
        self.bytes.extend_from_slice(chunk);
    }

    fn finish(self) -> (Bytes, String) {
        (Bytes::from(self.bytes), hex(&self.hasher.finalize()))
    }
}

/// Lower-case hex of `bytes`.
fn hex(bytes: &[u8]) -> String {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut out = String::with_capacity(2 * bytes.len());
    for b in bytes {
        out.push(DIGITS[usize::from(b >> 4)] as char);
        out.push(DIGITS[usize::from(b & 15)] as char);
    }
    out
}

/// Reads the body in whichever form it came.
pub async fn read_upload(state: &AppState, req: Request) -> AppResult<Upload> {
    let found = content_type(req.headers());
    let mime = found
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    let (mut parts, body) = req.into_parts();
    let Query(fields) = Query::<UploadFields>::from_request_parts(&mut parts, state).await?;
    let req = Request::from_parts(parts, body);
    let limit = state.config.body_limit;
    if mime == "multipart/form-data" {
        let multipart = Multipart::from_request(req, state)
            .await
            .map_err(|e| body_rejection(e.status(), e.body_text(), found.clone(), limit))?;
        read_multipart(multipart, fields, found, limit).await
    } else if RAW_TYPES.contains(&mime.as_str()) {
        // The declared length is a hint for the buffer only: the limit is enforced on the
        // bytes that arrive.
        let declared = super::guard::declared_length(req.headers()).unwrap_or(0);
        let mut file = Hashed::with_capacity(declared.min(limit as u64) as usize);
        // Within the limit set by `DefaultBodyLimit`, as `Bytes::from_request` reads it.
        let mut body = req.with_limited_body().into_body();
        while let Some(frame) = body.frame().await {
            let frame = frame.map_err(|e| unreadable_body(e, found.clone(), limit))?;
            if let Ok(data) = frame.into_data() {
                file.push(&data);
            }
        }
        let (bytes, sha256) = file.finish();
        Ok(Upload {
            file_name: None,
            bytes,
            sha256,
            fields,
        })
    } else {
        Err(AppError::UnsupportedMediaType {
            found,
            expected: ACCEPTED,
        })
    }
}

async fn read_multipart(
    mut mp: Multipart,
    mut fields: UploadFields,
    found: String,
    limit: usize,
) -> AppResult<Upload> {
    let mut file: Option<(Option<String>, Bytes, String)> = None;
    let fail = |e: MultipartError| body_rejection(e.status(), e.body_text(), found.clone(), limit);
    while let Some(mut field) = mp.next_field().await.map_err(fail)? {
        let name = field.name().unwrap_or("").to_string();
        if name != "file" {
            let value = field.text().await.map_err(fail)?;
            *fields.slot(&name)? = Some(value);
        } else if file.is_some() {
            let message = "the form has more than one `file` field";
            return Err(AppError::invalid("duplicate_field", message));
        } else {
            let file_name = field.file_name().map(str::to_string);
            let mut hashed = Hashed::with_capacity(0);
            while let Some(chunk) = field.chunk().await.map_err(fail)? {
                hashed.push(&chunk);
            }
            let (bytes, sha256) = hashed.finish();
            file = Some((file_name, bytes, sha256));
        }
    }
    let Some((file_name, bytes, sha256)) = file else {
        let message = "the form has no `file` field (curl -F file=@flight.csv)";
        return Err(AppError::invalid("missing_file", message));
    };
    Ok(Upload {
        file_name,
        bytes,
        sha256,
        fields,
    })
}

/// A raw body that could not be read, answered as `Bytes::from_request`'s rejection is: over
/// the limit, past the body deadline, or broken off.
fn unreadable_body(e: axum::Error, found: String, limit: usize) -> AppError {
    let mut source: Option<&(dyn std::error::Error + 'static)> = Some(&e);
    while let Some(err) = source {
        if err.is::<http_body_util::LengthLimitError>() {
            return AppError::PayloadTooLarge { limit };
        }
        source = err.source();
    }
    let text = format!("Failed to buffer the request body: {e}");
    body_rejection(axum::http::StatusCode::BAD_REQUEST, text, found, limit)
}
