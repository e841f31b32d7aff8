//! Reads flight logs (CSV or MAT v5) into one validated [`FlightLog`] type.
//!
//! A `FlightLog` holds a name, a time vector in seconds and named `f64` signal columns in the
//! order of the source. Whatever built it, it has at least 2 samples, a finite, strictly
//! increasing time and only finite samples, so code that takes one never re-checks.
//!
//! # Sources
//! - **CSV** ([`FlightLog::from_csv`]): a header row, then one row per sample. The delimiter is
//!   `,`; if the header line holds no comma but a `;` (or else a tab), that is the delimiter.
//!   Fields are trimmed; a UTF-8 byte-order mark and blank lines are skipped; quoting follows
//!   RFC 4180. The time column is the one the caller names, anywhere in the header.
//! - **MAT v5** ([`FlightLog::from_mat`], see [`mat`]): a Simulink "Structure With Time"
//!   `VAR` gives the time (`VAR.time`) and the columns `VAR:1..VAR:k` (`VAR.signals.values`,
//!   1-based as in MATLAB); plain numeric `N x k` matrices give `name:1..name:k`, or `name` when
//!   `k == 1`. A `name:1` query also finds a single column `name`. The time column of a
//!   Structure With Time is called `t`.
//!
//! # Quirks of real logs, handled rather than rejected (by the readers, not by [`FlightLog::new`])
//! - **Leading all-zero rows.** The AR Drone Simulink Development Kit logs rows in which every
//!   signal is exactly 0 until its first navigation packet arrives (10 rows, 0 to 0.585 s, in
//!   each of the four lab logs; their time already advances there). Leading rows whose signals
//!   are all exactly zero are dropped whatever their time stamps are (zero, repeated or
//!   advancing) in MAT files; [`FlightLog::dropped_leading_rows`] says how many. In CSV files
//!   only leading all-zero rows whose time repeats the first are dropped (keeping the last of
//!   them), since a CSV that starts at rest with every signal exactly 0 is real data.
//! - **Repeated time stamps.** A row that repeats the previous one exactly (time and every
//!   signal) is dropped and counted ([`FlightLog::dropped_duplicate_rows`]); a repeated time
//!   with any different value is [`LogError::TimeNotIncreasing`], since which sample is right
//!   cannot be known.
//! - **Jittery time stamps** are kept as they are (the lab logs' steps are 0.065 s within
//!   5e-15 s of float rounding); [`FlightLog::is_uniform`] tells and
//!   [`FlightLog::resample_uniform`] interpolates onto a uniform grid for code that needs one.
//! - **Held samples.** A sensor hold or a lost packet repeats the previous value exactly: 15 to
//!   28 % of the airborne height samples of the lab logs (the height has a 1 mm resolution, so
//!   a few are genuine repeats), among them a 3.4 s freeze of every signal in the kp = 1.0 log
//!   (19.96 to 23.34 s). They are kept; [`FlightLog::held_mask`] marks them so that a fit can
//!   weight them out, and [`FlightLog::held_fraction`] counts them.

mod csv;
mod error;
pub mod mat;
mod mat_element;
mod mat_layout;
mod meta;
mod ops;
pub mod schedule;
mod validate;

#[cfg(test)]
mod mat_test_writer;
#[cfg(test)]
mod real_logs_tests;

pub use error::LogError;
pub use meta::LogMeta;
pub use schedule::{ReferenceSchedule, ScheduleError, Step};

use std::path::Path;
use validate::{Quirks, RawTable};

/// A validated flight log: time in seconds and named signal columns of the same length.
#[derive(Debug, Clone)]
pub struct FlightLog {
    name: String,
    time_name: String,
    time: Vec<f64>,
    columns: Vec<(String, Vec<f64>)>,
    dropped_leading_rows: usize,
    dropped_duplicate_rows: usize,
}

/// The most columns a log may have, its time column included: far more than any flight logs,
/// and a bound on the work and memory a table's width can ask for.
pub const MAX_COLUMNS: usize = 1024;

/// The 116-byte text header of a MAT v5 (and v7) file starts with this.
const MAT_MAGIC: &[u8] = b"MATLAB 5.0 MAT-file";

impl FlightLog {
    /// Builds a log from vectors, checking every invariant. No quirk rule is applied here:
    /// leading zero rows are kept and a repeated time is an error. The time column is `t`.
    pub fn new(
        name: &str,
        time: Vec<f64>,
        columns: Vec<(String, Vec<f64>)>,
    ) -> Result<FlightLog, LogError> {
        validate::build(RawTable::numbered(name, "t", time, columns), Quirks::Strict)
    }

    /// Parses CSV bytes (see the module docs for the accepted dialect).
    pub fn from_csv(name: &str, bytes: &[u8], time_column: &str) -> Result<FlightLog, LogError> {
        validate::build(csv::parse(name, bytes, time_column)?, Quirks::Csv)
    }

    /// Parses MAT v5 bytes (see [`mat`]).
    pub fn from_mat(name: &str, bytes: &[u8]) -> Result<FlightLog, LogError> {
        let variables = mat::parse(name, bytes)?;
        validate::build(mat_layout::table(name, &variables)?, Quirks::Kit)
    }

    /// MAT if the bytes start with the MAT v5 text header, CSV otherwise. (A MAT v7.3 file,
    /// which is HDF5, goes to the MAT reader too, which says it is not supported.)
    pub fn from_bytes(name: &str, bytes: &[u8], time_column: &str) -> Result<FlightLog, LogError> {
        if bytes.starts_with(MAT_MAGIC) || bytes.starts_with(b"MATLAB 7.3 MAT-file") {
            FlightLog::from_mat(name, bytes)
        } else {
            FlightLog::from_csv(name, bytes, time_column)
        }
    }

    /// Reads a file; the log is named by the file name.
    pub fn from_path(path: &Path, time_column: &str) -> Result<FlightLog, LogError> {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| path.display().to_string());
        let bytes = std::fs::read(path).map_err(|source| LogError::Io {
            file: path.display().to_string(),
            source,
        })?;
        FlightLog::from_bytes(&name, &bytes, time_column)
    }

    /// For the builders in this module, which have validated everything.
    pub(crate) fn from_parts(
        name: String,
        time_name: String,
        time: Vec<f64>,
        columns: Vec<(String, Vec<f64>)>,
        dropped_leading_rows: usize,
        dropped_duplicate_rows: usize,
    ) -> FlightLog {
        FlightLog {
            name,
            time_name,
            time,
            columns,
            dropped_leading_rows,
            dropped_duplicate_rows,
        }
    }

    /// The log's name (the file name for files).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The time column's name (`t` for logs built by [`FlightLog::new`] or from a Structure With Time).
    pub fn time_name(&self) -> &str {
        &self.time_name
    }

    /// Time stamps in seconds: finite and strictly increasing.
    pub fn time(&self) -> &[f64] {
        &self.time
    }

    /// Signal column names in source order (the time column is not among them).
    pub fn column_names(&self) -> Vec<&str> {
        self.columns.iter().map(|(n, _)| n.as_str()).collect()
    }

    /// A signal column by name; `name:1` also finds a single column `name`.
    pub fn column(&self, name: &str) -> Result<&[f64], LogError> {
        let exact = self.columns.iter().find(|(n, _)| n == name);
        let alias = || {
            let base = name.strip_suffix(":1")?;
            self.columns.iter().find(|(n, _)| n == base)
        };
        match exact.or_else(alias) {
            Some((_, values)) => Ok(values),
            None => Err(LogError::UnknownColumn {
                file: self.name.clone(),
                column: name.to_string(),
                available: self.columns.iter().map(|(n, _)| n.clone()).collect(),
            }),
        }
    }

    /// Number of samples (at least 2).
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Always false: a log has at least 2 samples.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Leading all-zero rows the reader dropped.
    pub fn dropped_leading_rows(&self) -> usize {
        self.dropped_leading_rows
    }

    /// Exact duplicate rows (same time, same values) the reader dropped.
    pub fn dropped_duplicate_rows(&self) -> usize {
        self.dropped_duplicate_rows
    }

    /// Median of the time differences, in seconds (robust to a few gaps).
    pub fn sample_time(&self) -> f64 {
        let mut dt: Vec<f64> = self.time.windows(2).map(|w| w[1] - w[0]).collect();
        dt.sort_by(f64::total_cmp);
        let mid = dt.len() / 2;
        match (dt.get(mid.wrapping_sub(1)), dt.get(mid)) {
            (Some(a), Some(b)) if dt.len() % 2 == 0 => 0.5 * (a + b),
            (_, Some(b)) => *b,
            _ => f64::NAN,
        }
    }

    /// Last time minus first time, in seconds.
    pub fn duration(&self) -> f64 {
        match (self.time.first(), self.time.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// The log with a signal column added (at the end) or replaced (in place).
    pub fn with_column(mut self, name: &str, values: Vec<f64>) -> Result<FlightLog, LogError> {
        let mut columns = std::mem::take(&mut self.columns);
        match columns.iter_mut().find(|(n, _)| n == name) {
            Some(slot) => slot.1 = values,
            None => columns.push((name.to_string(), values)),
        }
        let table = RawTable::numbered(&self.name, &self.time_name, self.time, columns);
        let mut log = validate::build(table, Quirks::Strict)?;
        log.dropped_leading_rows = self.dropped_leading_rows;
        log.dropped_duplicate_rows = self.dropped_duplicate_rows;
        Ok(log)
    }

    /// The log as CSV: time column first (under its own name), then the signals, `\n` line
    /// ends, numbers in Rust's shortest round-trip form so that reading it back is exact.
    pub fn to_csv(&self) -> String {
        let mut out = String::new();
        let header = std::iter::once(&self.time_name).chain(self.columns.iter().map(|(n, _)| n));
        let header: Vec<String> = header.map(|n| quote(n)).collect();
        out.push_str(&header.join(","));
        out.push('\n');
        for (i, t) in self.time.iter().enumerate() {
            out.push_str(&number(*t));
            for (_, values) in &self.columns {
                out.push(',');
                out.push_str(&number(values.get(i).copied().unwrap_or(f64::NAN)));
            }
            out.push('\n');
        }
        out
    }
}

/// Shortest round-trip text: `{:?}` uses an exponent for tiny and huge values (where `{}`
/// would print hundreds of digits); a trailing `.0` is dropped.
pub(crate) fn number(x: f64) -> String {
    let s = format!("{x:?}");
    match s.strip_suffix(".0") {
        Some(short) => short.to_string(),
        None => s,
    }
}

/// Quotes a CSV header field when it needs it (RFC 4180).
fn quote(field: &str) -> String {
    let needs = field.contains([',', '"', '\n', '\r', ';', '\t']) || field.trim() != field;
    if needs {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> FlightLog {
        let cols = vec![
            ("h".to_string(), vec![0.0, 1.0, 1.0, 2.0]),
            ("u".to_string(), vec![0.5, 0.25, 0.0, -1.0]),
        ];
        FlightLog::new("s", vec![0.0, 0.1, 0.2, 0.35], cols).expect("valid")
    }

    #[test]
    fn accessors_report_the_built_log() {
        let log = sample();
        assert_eq!(log.name(), "s");
        assert_eq!(log.len(), 4);
        assert_eq!(log.column_names(), vec!["h", "u"]);
        assert_eq!(log.column("u").expect("u"), &[0.5, 0.25, 0.0, -1.0]);
        assert_eq!(
            log.column("h:1").expect("alias"),
            log.column("h").expect("h")
        );
        assert!((log.sample_time() - 0.1).abs() < 1e-12);
        assert!((log.duration() - 0.35).abs() < 1e-12);
    }

    #[test]
    fn an_unknown_column_lists_the_available_ones() {
        match sample().column("z") {
            Err(LogError::UnknownColumn {
                column, available, ..
            }) => {
                assert_eq!(column, "z");
                assert_eq!(available, vec!["h", "u"]);
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn with_column_replaces_in_place_and_appends_new_ones() {
        let log = sample().with_column("h", vec![9.0; 4]).expect("replace");
        assert_eq!(log.column_names(), vec!["h", "u"]);
        assert_eq!(log.column("h").expect("h"), &[9.0; 4]);
        let log = log.with_column("w", vec![1.0; 4]).expect("append");
        assert_eq!(log.column_names(), vec!["h", "u", "w"]);
    }

    #[test]
    fn with_column_rejects_a_wrong_length_and_non_finite_values() {
        let short = sample().with_column("w", vec![1.0; 3]);
        assert!(matches!(
            short,
            Err(LogError::LengthMismatch {
                found: 3,
                expected: 4,
                ..
            })
        ));
        let nan = sample().with_column("w", vec![1.0, 1.0, f64::NAN, 1.0]);
        assert!(
            matches!(nan, Err(LogError::NonFinite { row: 3, ref column, .. }) if column == "w")
        );
    }

    #[test]
    fn new_rejects_every_broken_invariant() {
        let col = |v: Vec<f64>| vec![("h".to_string(), v)];
        let one = FlightLog::new("n", vec![0.0], col(vec![1.0]));
        assert!(matches!(one, Err(LogError::TooFewSamples { found: 1, .. })));
        let inf = FlightLog::new("n", vec![0.0, f64::INFINITY], col(vec![1.0, 2.0]));
        assert!(
            matches!(inf, Err(LogError::NonFinite { row: 2, ref column, .. }) if column == "t")
        );
        let back = FlightLog::new("n", vec![0.0, 1.0, 0.5], col(vec![1.0, 2.0, 3.0]));
        assert!(matches!(
            back,
            Err(LogError::TimeNotIncreasing { row: 3, .. })
        ));
        let none = FlightLog::new("n", vec![0.0, 1.0], vec![]);
        assert!(matches!(none, Err(LogError::NoSignals { .. })));
    }

    #[test]
    fn to_csv_writes_time_first_and_quotes_odd_names() {
        let log = sample().with_column("a,b", vec![1.0; 4]).expect("ok");
        let text = log.to_csv();
        let first = text.lines().next().unwrap_or_default();
        assert_eq!(first, "t,h,u,\"a,b\"");
        assert_eq!(text.lines().nth(4), Some("0.35,2,-1,1"));
    }

    #[test]
    fn from_bytes_tells_mat_from_csv() {
        let csv = FlightLog::from_bytes("a.csv", b"t,h\n0,1\n1,2\n", "t").expect("csv");
        assert_eq!(csv.len(), 2);
        let mat = FlightLog::from_bytes("a.mat", b"MATLAB 5.0 MAT-file, truncated", "t");
        assert!(matches!(mat, Err(LogError::Mat { .. })));
    }

    #[test]
    fn from_path_names_the_log_by_its_file_name_and_reports_io_errors() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("flight.csv");
        std::fs::write(&path, "time;h\n0;1\n0.5;2\n").expect("write");
        let log = FlightLog::from_path(&path, "time").expect("read");
        assert_eq!(log.name(), "flight.csv");
        assert_eq!(log.time_name(), "time");
        let missing = FlightLog::from_path(&dir.path().join("nope.csv"), "t");
        assert!(matches!(missing, Err(LogError::Io { .. })));
    }
}
