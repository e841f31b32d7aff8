//! Reading a log upload: `multipart/form-data` with a `file` field, or the raw file as the body
//! (`text/csv`, `application/octet-stream`, `application/x-matlab-data`) with the metadata in
//! the query string. Anything else is 415.

use super::error::AppError;
use super::extract::{body_rejection, content_type, Query};
use super::{AppResult, AppState};
use crate::log::ReferenceSchedule;
use crate::store::LogMeta;
use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Multipart, Request};
use serde::Deserialize;
use std::collections::BTreeMap;

/// The media types a raw upload may have.
const RAW_TYPES: [&str; 3] = ["text/csv", "application/octet-stream", "application/x-matlab-data"];
const ACCEPTED: &str = "multipart/form-data, text/csv, application/octet-stream or application/x-matlab-data";

/// The metadata fields of an upload, as text (query parameters or multipart text fields).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UploadFields {
    pub name: Option<String>,
    pub drone: Option<String>,
    pub kp: Option<String>,
    pub notes: Option<String>,
    /// The CSV time column (MAT files name their own).
    pub time: Option<String>,
    /// Column mapping, `role=column,...` or a JSON object.
    pub columns: Option<String>,
    /// Reference schedule, `value@time,...`.
    pub reference: Option<String>,
}

/// The file and what came with it.
pub struct Upload {
    pub file_name: Option<String>,
    pub bytes: Bytes,
    pub fields: UploadFields,
}

/// Reads the body in whichever form it came.
pub async fn read_upload(state: &AppState, req: Request) -> AppResult<Upload> {
    let found = content_type(req.headers());
    let mime = found.split(';').next().unwrap_or("").trim().to_ascii_lowercase();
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
        let bytes = Bytes::from_request(req, state).await.map_err(|e| body_rejection(e.status(), e.body_text(), found, limit))?;
        Ok(Upload { file_name: None, bytes, fields })
    } else {
        Err(AppError::UnsupportedMediaType { found, expected: ACCEPTED })
    }
}

async fn read_multipart(mut mp: Multipart, mut fields: UploadFields, found: String, limit: usize) -> AppResult<Upload> {
    let mut file: Option<(Option<String>, Bytes)> = None;
    let fail = |e: axum::extract::multipart::MultipartError| body_rejection(e.status(), e.body_text(), found.clone(), limit);
    while let Some(field) = mp.next_field().await.map_err(fail)? {
        let name = field.name().unwrap_or("").to_string();
        if name == "file" {
            if file.is_some() {
                return Err(AppError::invalid("duplicate_field", "the form has more than one `file` field"));
            }
            let file_name = field.file_name().map(str::to_string);
            file = Some((file_name, field.bytes().await.map_err(fail)?));
            continue;
        }
        let value = field.text().await.map_err(fail)?;
        let slot = match name.as_str() {
            "name" => &mut fields.name,
            "drone" => &mut fields.drone,
            "kp" => &mut fields.kp,
            "notes" => &mut fields.notes,
            "time" => &mut fields.time,
            "columns" => &mut fields.columns,
            "reference" => &mut fields.reference,
            other => return Err(AppError::invalid("unknown_field", format!("unknown form field `{other}`"))),
        };
        *slot = Some(value);
    }
    let (file_name, bytes) =
        file.ok_or_else(|| AppError::invalid("missing_file", "the form has no `file` field (curl -F file=@flight.csv)"))?;
    Ok(Upload { file_name, bytes, fields })
}

/// Checks the metadata: kp a finite number, the schedule parseable, the mapping well formed.
pub fn parse_meta(fields: &UploadFields) -> AppResult<LogMeta> {
    let kp = match fields.kp.as_deref().map(str::trim).filter(|s| !s.is_empty()) {
        None => None,
        Some(text) => match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Some(v),
            _ => return Err(AppError::invalid("invalid_kp", format!("kp must be a finite number, got {text:?}"))),
        },
    };
    let reference = fields.reference.as_deref().map(str::trim).filter(|s| !s.is_empty());
    if let Some(text) = reference {
        ReferenceSchedule::parse(text).map_err(|e| AppError::invalid(e.code(), format!("reference: {e}")))?;
    }
    let mapping = match fields.columns.as_deref().map(str::trim).filter(|s| !s.is_empty()) {
        None => BTreeMap::new(),
        Some(text) => parse_mapping(text)?,
    };
    let text = |s: &Option<String>| s.as_deref().map(str::trim).filter(|s| !s.is_empty()).map(str::to_string);
    Ok(LogMeta { drone: text(&fields.drone), kp, notes: text(&fields.notes), mapping, reference: reference.map(str::to_string) })
}

/// `input=href,output=h` or `{"input": "href", "output": "h"}`. Column names may hold `:`
/// (MAT columns are `VARIABLE:INDEX`), so `=` separates a role from its column.
pub fn parse_mapping(text: &str) -> AppResult<BTreeMap<String, String>> {
    if text.starts_with('{') {
        return serde_json::from_str(text).map_err(|e| {
            AppError::invalid("invalid_columns", format!("columns: not a JSON object of role to column name: {e}"))
        });
    }
    let mut mapping = BTreeMap::new();
    for (k, item) in text.split(',').enumerate() {
        let Some((role, column)) = item.split_once('=') else {
            return Err(AppError::invalid(
                "invalid_columns",
                format!("columns: item {} ({item:?}) is not role=column", k + 1),
            ));
        };
        mapping.insert(role.trim().to_string(), column.trim().to_string());
    }
    Ok(mapping)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mappings_read_in_both_spellings() {
        let a = parse_mapping("input=states:9, output=states:12").expect("pairs");
        let b = parse_mapping(r#"{"input":"states:9","output":"states:12"}"#).expect("json");
        assert_eq!(a, b);
        assert_eq!(a["input"], "states:9");
        assert!(parse_mapping("input").is_err());
    }

    #[test]
    fn kp_must_be_a_finite_number() {
        let fields = UploadFields { kp: Some("NaN".into()), ..Default::default() };
        assert!(parse_meta(&fields).is_err());
        let fields = UploadFields { kp: Some(" 1.5 ".into()), ..Default::default() };
        assert_eq!(parse_meta(&fields).expect("valid").kp, Some(1.5));
    }
}
