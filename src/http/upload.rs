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
    pub fields: UploadFields,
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
        let bytes = Bytes::from_request(req, state)
            .await
            .map_err(|e| body_rejection(e.status(), e.body_text(), found, limit))?;
        Ok(Upload {
            file_name: None,
            bytes,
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
    let mut file: Option<(Option<String>, Bytes)> = None;
    let fail = |e: MultipartError| body_rejection(e.status(), e.body_text(), found.clone(), limit);
    while let Some(field) = mp.next_field().await.map_err(fail)? {
        let name = field.name().unwrap_or("").to_string();
        if name != "file" {
            let value = field.text().await.map_err(fail)?;
            *fields.slot(&name)? = Some(value);
        } else if file.is_some() {
            let message = "the form has more than one `file` field";
            return Err(AppError::invalid("duplicate_field", message));
        } else {
            let file_name = field.file_name().map(str::to_string);
            file = Some((file_name, field.bytes().await.map_err(fail)?));
        }
    }
    let Some((file_name, bytes)) = file else {
        let message = "the form has no `file` field (curl -F file=@flight.csv)";
        return Err(AppError::invalid("missing_file", message));
    };
    Ok(Upload {
        file_name,
        bytes,
        fields,
    })
}
