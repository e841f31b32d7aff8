//! The query strings of the pages, read leniently: an HTML form sends every field, empty or
//! not, and repeats a key for each ticked box (`models=1&models=2`), which the pages accept
//! beside the comma form (`models=1,2`).

use crate::http::AppError;

/// The decoded `key=value` pairs of a query string, in order.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct PageQuery(Vec<(String, String)>);

impl PageQuery {
    pub fn parse(raw: Option<&str>) -> Self {
        let pairs = raw
            .unwrap_or("")
            .split('&')
            .filter(|p| !p.is_empty())
            .map(|p| {
                let (k, v) = p.split_once('=').unwrap_or((p, ""));
                (decode(k), decode(v))
            })
            .collect();
        Self(pairs)
    }

    /// The first non-blank value of `key`, trimmed.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.0
            .iter()
            .filter(|(k, _)| k == key)
            .map(|(_, v)| v.trim())
            .find(|v| !v.is_empty())
    }

    /// An optional integer; text that is not one is a 400 naming the field.
    pub fn int(&self, key: &str) -> Result<Option<i64>, AppError> {
        self.get(key)
            .map(|v| {
                v.parse::<i64>().map_err(|_| {
                    AppError::invalid(
                        "invalid_query",
                        format!("{key} must be an integer, got {v:?}"),
                    )
                })
            })
            .transpose()
    }

    /// Every integer given for `key`, repeated or comma-separated, in order, without repeats.
    pub fn ints(&self, key: &str) -> Result<Vec<i64>, AppError> {
        let mut out = Vec::new();
        for value in self
            .0
            .iter()
            .filter(|(k, _)| k == key)
            .flat_map(|(_, v)| v.split(','))
        {
            let value = value.trim();
            if value.is_empty() {
                continue;
            }
            let id = value.parse::<i64>().map_err(|_| {
                AppError::invalid(
                    "invalid_query",
                    format!("{key} must list integers, got {value:?}"),
                )
            })?;
            if !out.contains(&id) {
                out.push(id);
            }
        }
        Ok(out)
    }
}

/// Percent-decoding with `+` as a space; bytes that do not form UTF-8 become U+FFFD.
fn decode(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'+' => out.push(b' '),
            b'%' if i + 2 < bytes.len()
                && hex(bytes[i + 1]).is_some()
                && hex(bytes[i + 2]).is_some() =>
            {
                out.push(hex(bytes[i + 1]).unwrap_or(0) * 16 + hex(bytes[i + 2]).unwrap_or(0));
                i += 2;
            }
            b => out.push(b),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn hex(b: u8) -> Option<u8> {
    (b as char).to_digit(16).map(|d| d as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeated_and_comma_separated_ids_are_one_list() {
        let q = PageQuery::parse(Some("log=3&models=1&models=2,5&models=&models=1"));
        assert_eq!(q.ints("models").expect("ids"), [1, 2, 5]);
        assert_eq!(q.int("log").expect("id"), Some(3));
    }

    #[test]
    fn blank_fields_count_as_absent() {
        let q = PageQuery::parse(Some("kind=&log=&drone=+"));
        assert_eq!(q.get("kind"), None);
        assert_eq!(q.int("log").expect("blank"), None);
        assert_eq!(q.get("drone"), None);
    }

    #[test]
    fn values_are_percent_decoded() {
        let q = PageQuery::parse(Some("drone=ar%20drone+2&x=%3Cscript%3E&bad=%zz%4"));
        assert_eq!(q.get("drone"), Some("ar drone 2"));
        assert_eq!(q.get("x"), Some("<script>"));
        assert_eq!(q.get("bad"), Some("%zz%4"));
    }

    #[test]
    fn text_where_a_number_belongs_is_refused() {
        let q = PageQuery::parse(Some("log=abc&models=1,x"));
        assert!(q.int("log").is_err());
        assert!(q.ints("models").is_err());
    }
}
