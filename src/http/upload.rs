//! Reading a log upload: `multipart/form-data` with a `file` field, or the raw file as the body
//! (`text/csv`, `application/octet-stream`, `application/x-matlab-data`) with the metadata in
//! the query string. Anything else is 415.

use super::error::AppError;
use super::extract::{body_rejection, content_type, Query};
use super::{AppResult, AppState};
use crate::log::ReferenceSchedule;
use crate::store::LogMeta;
use axum::body::Bytes;
use axum::extract::multipart::MultipartError;
use axum::extract::{FromRequest, FromRequestParts, Multipart, Request};
use serde::Deserialize;
use std::collections::BTreeMap;

/// The media types a raw upload may have.
const RAW_TYPES: [&str; 3] = [
    "text/csv",
    "application/octet-stream",
    "application/x-matlab-data",
];
const ACCEPTED: &str =
    "multipart/form-data, text/csv, application/octet-stream or application/x-matlab-data";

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

impl UploadFields {
    /// The field a multipart text part fills.
    fn slot(&mut self, name: &str) -> AppResult<&mut Option<String>> {
        Ok(match name {
            "name" => &mut self.name,
            "drone" => &mut self.drone,
            "kp" => &mut self.kp,
            "notes" => &mut self.notes,
            "time" => &mut self.time,
            "columns" => &mut self.columns,
            "reference" => &mut self.reference,
            other => {
                let message = format!("unknown form field `{other}`");
                return Err(AppError::invalid("unknown_field", message));
            }
        })
    }
}

/// A trimmed, non-blank text field.
fn given(field: &Option<String>) -> Option<&str> {
    field.as_deref().map(str::trim).filter(|s| !s.is_empty())
}

fn parse_kp(text: &str) -> AppResult<f64> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => {
            let message = format!("kp must be a finite number, got {text:?}");
            Err(AppError::invalid("invalid_kp", message))
        }
    }
}

/// Checks the metadata: kp a finite number, the schedule parseable, the mapping well formed.
pub fn parse_meta(fields: &UploadFields) -> AppResult<LogMeta> {
    let kp = given(&fields.kp).map(parse_kp).transpose()?;
    let reference = given(&fields.reference)
        .map(|text| {
            ReferenceSchedule::parse(text)
                .map_err(|e| AppError::invalid(e.code(), format!("reference: {e}")))
        })
        .transpose()?;
    let mapping = match given(&fields.columns) {
        None => BTreeMap::new(),
        Some(text) => parse_mapping(text)?,
    };
    Ok(LogMeta {
        drone: given(&fields.drone).map(str::to_string),
        kp,
        notes: given(&fields.notes).map(str::to_string),
        mapping,
        reference,
    })
}

/// `input=href,output=h` or `{"input": "href", "output": "h"}`. Column names may hold `:`
/// (MAT columns are `VARIABLE:INDEX`), so `=` separates a role from its column.
pub fn parse_mapping(text: &str) -> AppResult<BTreeMap<String, String>> {
    if text.starts_with('{') {
        return serde_json::from_str(text).map_err(|e| {
            AppError::invalid(
                "invalid_columns",
                format!("columns: not a JSON object of role to column name: {e}"),
            )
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
        let fields = UploadFields {
            kp: Some("NaN".into()),
            ..Default::default()
        };
        assert!(parse_meta(&fields).is_err());
        let fields = UploadFields {
            kp: Some(" 1.5 ".into()),
            ..Default::default()
        };
        assert_eq!(parse_meta(&fields).expect("valid").kp, Some(1.5));
    }
}
