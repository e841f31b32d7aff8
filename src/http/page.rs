//! Pagination of the list routes: `?limit=` (default 100, at most 1000) and `?cursor=`, the
//! opaque `next` of the previous answer. Lists run in id order and a cursor is the last id
//! given, so a page is an index range scan however long the table, and rows added meanwhile
//! never shift a page.

use super::{AppError, AppResult};
use crate::store::Page;

/// Rows in a page when `limit` is not given.
pub const DEFAULT_LIMIT: i64 = 100;
/// The largest `limit` accepted.
pub const MAX_LIMIT: i64 = 1000;

/// The page a request asks for, validated.
#[derive(Debug, Clone, Copy)]
pub struct PageRequest {
    after: i64,
    limit: i64,
}

impl PageRequest {
    pub fn parse(limit: Option<&str>, cursor: Option<&str>) -> AppResult<Self> {
        // A blank limit (`?limit=`) is refused like any other text that is not a number, as
        // every numeric parameter of the API is; only the dashboard's forms read blank as absent.
        let limit = match limit.map(str::trim) {
            None => DEFAULT_LIMIT,
            Some(text) => text
                .parse::<i64>()
                .ok()
                .filter(|n| (1..=MAX_LIMIT).contains(n))
                .ok_or_else(|| {
                    AppError::invalid(
                        "invalid_limit",
                        format!("limit must be an integer from 1 to {MAX_LIMIT}, got {text:?}"),
                    )
                })?,
        };
        let after = match cursor.map(str::trim).filter(|c| !c.is_empty()) {
            None => 0,
            Some(text) => text
                .parse::<i64>()
                .ok()
                .filter(|n| *n >= 0)
                .ok_or_else(|| {
                    AppError::invalid(
                        "invalid_cursor",
                        format!("cursor {text:?} is not one this service gave as `next`"),
                    )
                })?,
        };
        Ok(Self { after, limit })
    }

    /// The rows to fetch: one more than asked, to know whether another page follows.
    pub fn fetch(&self) -> Page {
        Page {
            after: self.after,
            limit: self.limit + 1,
        }
    }

    /// Cuts the fetched rows to the page and gives the cursor of the next one, if any.
    pub fn finish<T>(&self, mut rows: Vec<T>, id: impl Fn(&T) -> i64) -> (Vec<T>, Option<String>) {
        let more = rows.len() as i64 > self.limit;
        rows.truncate(self.limit as usize);
        let next = more
            .then(|| rows.last().map(|r| id(r).to_string()))
            .flatten();
        (rows, next)
    }
}

/// The answer of a list route: `{"<name>": [...], "next": cursor or null}`.
pub fn listing<T: serde::Serialize>(
    name: &str,
    rows: &[T],
    next: Option<String>,
) -> axum::Json<serde_json::Value> {
    let mut body = serde_json::Map::new();
    body.insert(name.into(), serde_json::to_value(rows).unwrap_or_default());
    body.insert("next".into(), next.into());
    axum::Json(body.into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_page_defaults_to_100_rows_and_refuses_limits_out_of_range() {
        let page = PageRequest::parse(None, None).unwrap();
        assert_eq!(
            page.fetch(),
            Page {
                after: 0,
                limit: 101
            }
        );
        assert!(PageRequest::parse(Some("1000"), Some("42")).is_ok());
        for bad in ["0", "1001", "-3", "ten", "", " "] {
            assert!(PageRequest::parse(Some(bad), None).is_err(), "{bad}");
        }
        assert!(PageRequest::parse(None, Some("x")).is_err());
    }

    #[test]
    fn the_next_cursor_is_given_only_when_more_rows_follow() {
        let page = PageRequest::parse(Some("2"), None).unwrap();
        let (rows, next) = page.finish(vec![5, 7, 9], |r| *r);
        assert_eq!((rows, next), (vec![5, 7], Some("7".to_string())));
        let (rows, next) = page.finish(vec![5, 7], |r| *r);
        assert_eq!((rows, next), (vec![5, 7], None));
    }
}
