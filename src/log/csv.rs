//! Parses delimited text (a header row, then one numeric row per sample) into a raw table.
//!
//! The delimiter is `,`, unless the header line holds no comma: then `;` if it holds one,
//! else a tab if it holds one. Fields are trimmed, a UTF-8 byte-order mark is skipped, blank
//! (or white-space only) lines are skipped, and quoting follows RFC 4180. Rows are named by
//! their line number in the file (header = line 1, as an editor shows it), so a quoted field
//! spanning lines or blank lines do not shift the numbers.

use super::validate::RawTable;
use super::LogError;
use super::MAX_COLUMNS;
use ::csv::{ByteRecord, ReaderBuilder};
use std::collections::HashSet;

/// Parses `bytes` into a table whose time column is `time_column`; checks the shape and
/// that every field is a finite number, leaving time order and quirks to the validator.
pub(crate) fn parse(file: &str, bytes: &[u8], time_column: &str) -> Result<RawTable, LogError> {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(LogError::Empty { file: file.into() });
    }
    let mut reader = ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .delimiter(delimiter(bytes))
        .from_reader(bytes);
    // One record, refilled row after row: no allocation per row.
    let mut record = ByteRecord::new();
    let mut lines = LineCounter::default();
    let mut next = |r: &mut ByteRecord| -> Result<Option<u64>, LogError> {
        loop {
            match reader.read_byte_record(r) {
                Ok(false) => return Ok(None),
                Err(e) => return Err(csv_error(file, &e)),
                Ok(true) if is_blank(r) => continue,
                Ok(true) => {
                    // The crate's position is where it began reading: before skipped blank lines.
                    let mut byte = r.position().map_or(0, |p| p.byte() as usize);
                    while matches!(bytes.get(byte), Some(b'\n' | b'\r')) {
                        byte += 1;
                    }
                    return Ok(Some(lines.line_at(bytes, byte)));
                }
            }
        }
    };
    if next(&mut record)?.is_none() {
        return Err(LogError::Empty { file: file.into() });
    }
    let header = record.clone();
    if header.len() > MAX_COLUMNS {
        return Err(LogError::TooManyColumns {
            file: file.into(),
            found: header.len(),
            limit: MAX_COLUMNS,
        });
    }
    let names: Vec<String> = header
        .iter()
        .map(|f| String::from_utf8_lossy(trim(f)).into_owned())
        .collect();
    let time_index = find_time(file, &names, time_column)?;
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    let mut rows = Vec::new();
    while let Some(line) = next(&mut record)? {
        if record.len() != names.len() {
            return Err(LogError::RaggedRow {
                file: file.into(),
                row: line,
                expected: names.len(),
                found: record.len(),
            });
        }
        for ((field, name), col) in record.iter().zip(&names).zip(cols.iter_mut()) {
            col.push(number(file, line, name, field)?);
        }
        rows.push(line);
    }
    Ok(split_time(file, names, cols, time_index, rows))
}

/// `,` unless the first non-blank line (the header) has none; then `;`, then tab.
fn delimiter(bytes: &[u8]) -> u8 {
    let mut lines = bytes.split(|&b| b == b'\n');
    let first = lines
        .find(|l| !l.iter().all(u8::is_ascii_whitespace))
        .unwrap_or_default();
    if first.contains(&b',') {
        b','
    } else if first.contains(&b';') {
        b';'
    } else if first.contains(&b'\t') {
        b'\t'
    } else {
        b','
    }
}

/// A white-space-only line reads as one blank field (the csv crate already skips empty lines).
fn is_blank(record: &ByteRecord) -> bool {
    record.iter().all(|f| trim(f).is_empty())
}

/// A field without the ASCII white space around it.
fn trim(field: &[u8]) -> &[u8] {
    field.trim_ascii()
}

/// Line numbers from byte offsets (the csv crate's own line count skips blank lines).
/// Records come in order, so each call only scans the bytes since the previous one.
#[derive(Default)]
struct LineCounter {
    byte: usize,
    line: u64,
}

impl LineCounter {
    /// The 1-based line of byte `at`; `\n`, `\r\n` and a lone `\r` each end a line.
    fn line_at(&mut self, bytes: &[u8], at: usize) -> u64 {
        let from = self.byte.min(bytes.len());
        let span = bytes
            .get(from..at.max(from).min(bytes.len()))
            .unwrap_or_default();
        // Counting newlines is a loop the compiler vectorises; the lone carriage returns
        // (old Mac files) are looked for only where the span has a `\r` at all.
        self.line += span.iter().filter(|&&b| b == b'\n').count() as u64;
        if span.contains(&b'\r') {
            for (i, &b) in span.iter().enumerate() {
                if b == b'\r' && bytes.get(from + i + 1) != Some(&b'\n') {
                    self.line += 1;
                }
            }
        }
        self.byte = from + span.len();
        self.line + 1
    }
}

/// The csv crate's line here may undercount blank lines: with flexible records and byte
/// records hardly any error is left for it to report.
fn csv_error(file: &str, e: &::csv::Error) -> LogError {
    LogError::Csv {
        file: file.into(),
        row: e.position().map_or(0, |p| p.line()),
        message: e.to_string(),
    }
}

/// Blank and repeated header names are rejected here, before the time column is looked up;
/// one pass with a set, so a wide header costs time in proportion to its width.
fn find_time(file: &str, names: &[String], time_column: &str) -> Result<usize, LogError> {
    let mut seen = HashSet::with_capacity(names.len());
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() {
            return Err(LogError::BlankColumnName {
                file: file.into(),
                column: i + 1,
            });
        }
        if !seen.insert(name.as_str()) {
            return Err(LogError::DuplicateColumn {
                file: file.into(),
                column: name.clone(),
            });
        }
    }
    names
        .iter()
        .position(|n| n == time_column)
        .ok_or_else(|| LogError::MissingColumn {
            file: file.into(),
            column: time_column.into(),
            available: names.to_vec(),
        })
}

/// A field as a finite `f64`; the error keeps the field's text as written.
fn number(file: &str, row: u64, column: &str, field: &[u8]) -> Result<f64, LogError> {
    let field = trim(field);
    // The common case parses the bytes as they are; only a bad field is turned into text
    // for its message.
    if let Some(x) = std::str::from_utf8(field)
        .ok()
        .and_then(|t| t.parse::<f64>().ok())
    {
        if x.is_finite() {
            return Ok(x);
        }
    }
    let text = String::from_utf8_lossy(field);
    let bad = |non_finite: bool| {
        let (file, column, value) = (file.into(), column.into(), text.to_string());
        if non_finite {
            LogError::NonFinite {
                file,
                row,
                column,
                value,
            }
        } else {
            LogError::NonNumeric {
                file,
                row,
                column,
                value,
            }
        }
    };
    match text.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(_) => Err(bad(true)),
        Err(_) => Err(bad(false)),
    }
}

fn split_time(
    file: &str,
    names: Vec<String>,
    mut cols: Vec<Vec<f64>>,
    time_index: usize,
    rows: Vec<u64>,
) -> RawTable {
    let time = if time_index < cols.len() {
        cols.remove(time_index)
    } else {
        Vec::new()
    };
    let time_name = names.get(time_index).cloned().unwrap_or_default();
    let columns = names
        .into_iter()
        .enumerate()
        .filter(|(i, _)| *i != time_index)
        .map(|(_, n)| n)
        .zip(cols)
        .collect();
    RawTable {
        file: file.into(),
        time_name,
        time,
        columns,
        rows,
    }
}

#[cfg(test)]
mod tests {
    use crate::log::{FlightLog, LogError};

    fn read(text: &str) -> Result<FlightLog, LogError> {
        FlightLog::from_csv("f.csv", text.as_bytes(), "t")
    }

    #[test]
    fn a_plain_csv_reads_in_source_order_with_time_anywhere() {
        let log = read("h,t,u\n1,0,3\n2,0.5,4\n").expect("valid");
        assert_eq!(log.time(), &[0.0, 0.5]);
        assert_eq!(log.column_names(), vec!["h", "u"]);
        assert_eq!(log.column("u").expect("u"), &[3.0, 4.0]);
    }

    #[test]
    fn semicolons_tabs_crlf_bom_and_padding_are_accepted() {
        for text in [
            "t;h\r\n0;1\r\n1;2\r\n",
            "t\th\n0\t1\n1\t2\n",
            "\u{feff} t , h \n 0 , 1 \n 1 , 2 \n\n",
            "\n\nt;h\n0;1\n;\n1;2\n",
        ] {
            let log = read(text).unwrap_or_else(|e| panic!("{text:?}: {e}"));
            assert_eq!(log.column("h").expect("h"), &[1.0, 2.0], "{text:?}");
        }
    }

    #[test]
    fn ragged_row_is_reported_with_its_line_number() {
        match read("t,h\n0,1\n1,2\n2\n") {
            Err(LogError::RaggedRow {
                file,
                row,
                expected,
                found,
            }) => assert_eq!((file.as_str(), row, expected, found), ("f.csv", 4, 2, 1)),
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn a_non_numeric_field_is_reported_with_line_column_and_text() {
        let err = read("t,h,u\n0,1,2\n\n1,x1,3\n").expect_err("bad");
        assert_eq!(
            err.to_string(),
            "f.csv: line 4, column 'h': 'x1' is not a number"
        );
        assert!(matches!(err, LogError::NonNumeric { row: 4, .. }));
    }

    #[test]
    fn an_empty_field_is_non_numeric() {
        let err = read("t,h\n0,1\n1,\n").expect_err("bad");
        assert!(matches!(err, LogError::NonNumeric { row: 3, ref value, .. } if value.is_empty()));
    }

    #[test]
    fn nan_and_infinity_are_non_finite_at_their_line_and_column() {
        let err = read("t,h\n0,1\n1,NaN\n").expect_err("nan");
        assert!(
            matches!(&err, LogError::NonFinite { row: 3, column, value, .. } if column == "h" && value == "NaN")
        );
        let err = read("t,h\n0,1\ninf,2\n").expect_err("inf");
        assert!(matches!(&err, LogError::NonFinite { row: 3, column, .. } if column == "t"));
    }

    #[test]
    fn time_going_back_is_reported_at_its_line() {
        match read("t,h\n0,1\n0.2,2\n0.1,3\n") {
            Err(LogError::TimeNotIncreasing {
                row,
                previous,
                value,
                ..
            }) => assert_eq!((row, previous, value), (4, 0.2, 0.1)),
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn line_numbers_count_quoted_line_breaks_and_dropped_rows() {
        let err = read("\"t\",\"h\nheight\"\n0,0\n0,0\n1,1\n1,2\n").expect_err("repeat");
        assert!(
            matches!(err, LogError::TimeNotIncreasing { row: 6, .. }),
            "{err}"
        );
    }

    #[test]
    fn a_missing_time_column_lists_the_header() {
        match read("time,h\n0,1\n1,2\n") {
            Err(LogError::MissingColumn {
                column, available, ..
            }) => {
                assert_eq!(column, "t");
                assert_eq!(available, vec!["time", "h"]);
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn empty_header_only_blank_and_duplicate_names_are_rejected() {
        assert!(matches!(read(""), Err(LogError::Empty { .. })));
        assert!(matches!(read(" \n\n"), Err(LogError::Empty { .. })));
        assert!(matches!(
            read("t,h\n"),
            Err(LogError::TooFewSamples { found: 0, .. })
        ));
        assert!(matches!(
            read("t,h,\n0,1,\n"),
            Err(LogError::BlankColumnName { column: 3, .. })
        ));
        assert!(matches!(
            read("t,h,h\n0,1,2\n1,2,3\n"),
            Err(LogError::DuplicateColumn { column, .. }) if column == "h"
        ));
        assert!(matches!(read("t\n0\n1\n"), Err(LogError::NoSignals { .. })));
    }

    #[test]
    fn a_header_wider_than_the_limit_is_refused_naming_the_limit() {
        let wide: Vec<String> = (0..=crate::log::MAX_COLUMNS)
            .map(|i| format!("c{i}"))
            .collect();
        let text = format!("t,{}\n", wide.join(","));
        match read(&text) {
            Err(e @ LogError::TooManyColumns { .. }) => {
                assert!(e.to_string().contains("1024"), "{e}");
                assert_eq!(e.code(), "too_many_columns");
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn a_duplicate_at_the_end_of_a_wide_header_is_found() {
        let mut names: Vec<String> = (0..1000).map(|i| format!("c{i}")).collect();
        names.push("c3".into());
        let text = format!("t,{}\n", names.join(","));
        assert!(
            matches!(read(&text), Err(LogError::DuplicateColumn { column, .. }) if column == "c3")
        );
    }

    #[test]
    fn leading_zero_rows_at_a_repeated_time_are_dropped_and_counted() {
        let log = read("t,h,u\n0,0,0\n0,0,0\n0,0,0\n0.1,0,0\n0.2,1,0\n0.3,1,1\n").expect("valid");
        assert_eq!(log.dropped_leading_rows(), 2);
        assert_eq!(log.time(), &[0.0, 0.1, 0.2, 0.3]);
    }

    #[test]
    fn a_csv_that_starts_at_rest_keeps_its_zero_rows() {
        let log = read("t,h,u\n0,0,0\n0.1,0,0\n0.2,0,1\n0.3,0.5,1\n").expect("valid");
        assert_eq!(log.dropped_leading_rows(), 0);
        assert_eq!(log.len(), 4);
    }

    #[test]
    fn a_csv_round_trips_through_to_csv() {
        let text = "time,h,\"x,y\"\n0,0.1,1e-300\n0.065,1.0000000000000002,-3\n0.13,2,7.5\n";
        let log = FlightLog::from_csv("r.csv", text.as_bytes(), "time").expect("valid");
        let again = FlightLog::from_csv("r.csv", log.to_csv().as_bytes(), "time").expect("again");
        assert_eq!(again.time(), log.time());
        assert_eq!(again.column_names(), log.column_names());
        for name in log.column_names() {
            assert_eq!(again.column(name).expect("c"), log.column(name).expect("c"));
        }
        assert_eq!(again.to_csv(), log.to_csv());
        assert!(log.to_csv().starts_with("time,h,\"x,y\"\n0,0.1,1e-300\n"));
    }
}
