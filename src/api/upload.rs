//! An upload's metadata fields (query parameters or multipart text fields) read into the log's
//! metadata: kp a finite number, the reference schedule parsed, the column mapping well formed.

use super::RequestError;
use crate::log::{LogMeta, ReferenceSchedule};
use serde::Deserialize;
use std::collections::BTreeMap;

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

impl UploadFields {
    /// The field a multipart text part fills.
    pub fn slot(&mut self, name: &str) -> Result<&mut Option<String>, RequestError> {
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
                return Err(RequestError::new("unknown_field", message));
            }
        })
    }
}

/// A trimmed, non-blank text field.
fn given(field: &Option<String>) -> Option<&str> {
    field.as_deref().map(str::trim).filter(|s| !s.is_empty())
}

fn parse_kp(text: &str) -> Result<f64, RequestError> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => {
            let message = format!("kp must be a finite number, got {text:?}");
            Err(RequestError::new("invalid_kp", message))
        }
    }
}

/// Checks the metadata: kp a finite number, the schedule parseable, the mapping well formed.
pub fn parse_meta(fields: &UploadFields) -> Result<LogMeta, RequestError> {
    let kp = given(&fields.kp).map(parse_kp).transpose()?;
    let reference = given(&fields.reference)
        .map(|text| {
            ReferenceSchedule::parse(text)
                .map_err(|e| RequestError::new(e.code(), format!("reference: {e}")))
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
pub fn parse_mapping(text: &str) -> Result<BTreeMap<String, String>, RequestError> {
    if text.starts_with('{') {
        return serde_json::from_str(text).map_err(|e| {
            RequestError::new(
                "invalid_columns",
                format!("columns: not a JSON object of role to column name: {e}"),
            )
        });
    }
    let mut mapping = BTreeMap::new();
    for (k, item) in text.split(',').enumerate() {
        let Some((role, column)) = item.split_once('=') else {
            return Err(RequestError::new(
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
