//! Content negotiation: JSON by default, CSV for `Accept: text/csv`, for every answer that is a
//! table of numbers (log data, simulations, Bode data, comparisons).

use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

/// Equal-length numeric columns with their names.
#[derive(Debug, Clone, Default)]
pub struct Table {
    pub names: Vec<String>,
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    pub fn push(&mut self, name: impl Into<String>, column: Vec<f64>) {
        self.names.push(name.into());
        self.columns.push(column);
    }

    /// CSV with a header line. Rust's float formatting is the shortest text that reads back
    /// to the same f64, so nothing is lost on the way to a lab script.
    pub fn to_csv(&self) -> String {
        let rows = self.columns.iter().map(Vec::len).max().unwrap_or(0);
        let mut out = self
            .names
            .iter()
            .map(|n| csv_field(n))
            .collect::<Vec<_>>()
            .join(",");
        out.push('\n');
        for k in 0..rows {
            let cells: Vec<String> = self
                .columns
                .iter()
                .map(|c| c.get(k).map(|v| v.to_string()).unwrap_or_default())
                .collect();
            out.push_str(&cells.join(","));
            out.push('\n');
        }
        out
    }
}

/// Quotes a header field that would otherwise break the CSV.
fn csv_field(name: &str) -> String {
    if name.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", name.replace('"', "\"\""))
    } else {
        name.to_string()
    }
}

/// Whether the client asked for CSV.
pub fn wants_csv(headers: &HeaderMap) -> bool {
    headers
        .get_all(header::ACCEPT)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .any(|v| v.split(',').any(|t| t.trim().starts_with("text/csv")))
}

/// `json` as JSON, or the table `csv` builds as CSV when the client asked for it.
pub fn negotiate<T: Serialize>(
    headers: &HeaderMap,
    status: StatusCode,
    json: &T,
    csv: impl FnOnce() -> Table,
) -> Response {
    if wants_csv(headers) {
        let mut response = (status, csv().to_csv()).into_response();
        response.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/csv; charset=utf-8"),
        );
        response
    } else {
        // These answers are tables of numbers, tens of KB as JSON: a buffer that starts that
        // large is not copied over and over as it grows from axum's 128 bytes.
        let mut body = Vec::with_capacity(TABLE_JSON_CAPACITY);
        match serde_json::to_writer(&mut body, json) {
            Ok(()) => (
                status,
                [(
                    header::CONTENT_TYPE,
                    HeaderValue::from_static("application/json"),
                )],
                body,
            )
                .into_response(),
            // What axum::Json does with a value that cannot be written as JSON.
            Err(_) => (status, axum::Json(json)).into_response(),
        }
    }
}

/// The first capacity of a table's JSON: a 1 001-point simulation's three columns.
const TABLE_JSON_CAPACITY: usize = 64 << 10;

/// 201 Created with a `Location` header and the new resource as JSON.
pub fn created<T: Serialize>(location: &str, body: &T) -> Response {
    let mut response = (StatusCode::CREATED, axum::Json(body)).into_response();
    if let Ok(v) = HeaderValue::from_str(location) {
        response.headers_mut().insert(header::LOCATION, v);
    }
    response
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_has_a_header_and_one_line_per_sample() {
        let mut t = Table::default();
        t.push("time", vec![0.0, 0.065]);
        t.push("h,m", vec![1.5, -2.0]);
        assert_eq!(t.to_csv(), "time,\"h,m\"\n0,1.5\n0.065,-2\n");
    }

    #[test]
    fn accept_lists_are_searched_for_csv() {
        let mut h = HeaderMap::new();
        h.insert(
            header::ACCEPT,
            HeaderValue::from_static("application/json;q=0.5, text/csv"),
        );
        assert!(wants_csv(&h));
        h.insert(header::ACCEPT, HeaderValue::from_static("*/*"));
        assert!(!wants_csv(&h));
    }
}
