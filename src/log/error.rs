//! The one error type of log reading: each variant says where in which file the problem is.

/// Why a flight log could not be read, built or queried.
///
/// `file` is the log's name (usually its file name). `row` is the 1-based line number of the
/// file as a text editor shows it (header = line 1) for CSV, and the 1-based sample (matrix
/// row, as in MATLAB) for MAT files and for logs built in code. `column` is the column's name.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file holds no bytes other than white space.
    #[error("{file}: the file is empty")]
    Empty { file: String },

    /// A column the caller asked for (typically the time column) is not in the file.
    #[error("{file}: no column named '{column}' (available: {})", list(available))]
    MissingColumn {
        file: String,
        column: String,
        available: Vec<String>,
    },

    /// A signal column asked of an already-built log does not exist.
    #[error("{file}: unknown column '{column}' (available: {})", list(available))]
    UnknownColumn {
        file: String,
        column: String,
        available: Vec<String>,
    },

    /// A data row has a different number of fields than the header.
    #[error("{file}: line {row}: expected {expected} fields as in the header, found {found}")]
    RaggedRow {
        file: String,
        row: u64,
        expected: usize,
        found: usize,
    },

    /// A field is not a number.
    #[error("{file}: line {row}, column '{column}': '{value}' is not a number")]
    NonNumeric {
        file: String,
        row: u64,
        column: String,
        value: String,
    },

    /// A field is NaN or infinite.
    #[error("{file}: row {row}, column '{column}': {value} is not a finite number")]
    NonFinite {
        file: String,
        row: u64,
        column: String,
        value: String,
    },

    /// A time stamp is not larger than the one before it.
    #[error("{file}: row {row}: time {value} does not increase (previous time {previous})")]
    TimeNotIncreasing {
        file: String,
        row: u64,
        previous: f64,
        value: f64,
    },

    /// Fewer than two samples remain (after dropping the leading all-zero rows, if any).
    #[error("{file}: {found} samples, at least 2 needed{}", dropped_note(*dropped_leading))]
    TooFewSamples {
        file: String,
        found: usize,
        dropped_leading: usize,
    },

    /// Two columns share a name (or a signal is named like the time column).
    #[error("{file}: column '{column}' appears more than once")]
    DuplicateColumn { file: String, column: String },

    /// More columns (the time column included) than a log may have.
    #[error("{file}: {found} columns, more than the limit of {limit}")]
    TooManyColumns {
        file: String,
        found: usize,
        limit: usize,
    },

    /// A header field is blank; `column` is its 1-based position.
    #[error("{file}: column {column} of the header has no name")]
    BlankColumnName { file: String, column: usize },

    /// A column handed to the constructor is not as long as the time vector.
    #[error("{file}: column '{column}' has {found} values, the time vector {expected}")]
    LengthMismatch {
        file: String,
        column: String,
        expected: usize,
        found: usize,
    },

    /// The log has a time column but no signal.
    #[error("{file}: no signal column besides time")]
    NoSignals { file: String },

    /// Malformed MAT-file bytes; `offset` is the byte offset in the file (for data inside a
    /// compressed element: the offset of that element, the message says where inside it).
    #[error("{file}: MAT-file error at byte offset {offset}: {message}")]
    Mat {
        file: String,
        offset: u64,
        message: String,
    },

    /// A well-formed MAT file whose variables do not make a flight log.
    #[error("{file}: {message}")]
    MatContent { file: String, message: String },

    /// A CSV syntax error the reader could not get past.
    #[error("{file}: line {row}: {message}")]
    Csv {
        file: String,
        row: u64,
        message: String,
    },

    /// A caller's argument makes no sense (a non-positive step, ...).
    #[error("{file}: {message}")]
    InvalidArgument { file: String, message: String },

    /// The file could not be read.
    #[error("{file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
}

impl LogError {
    /// A stable snake_case name of the variant, for machine-readable error bodies.
    pub fn code(&self) -> &'static str {
        match self {
            LogError::Empty { .. } => "empty",
            LogError::MissingColumn { .. } => "missing_column",
            LogError::UnknownColumn { .. } => "unknown_column",
            LogError::RaggedRow { .. } => "ragged_row",
            LogError::NonNumeric { .. } => "non_numeric",
            LogError::NonFinite { .. } => "non_finite",
            LogError::TimeNotIncreasing { .. } => "time_not_increasing",
            LogError::TooFewSamples { .. } => "too_few_samples",
            LogError::DuplicateColumn { .. } => "duplicate_column",
            LogError::BlankColumnName { .. } => "blank_column_name",
            LogError::TooManyColumns { .. } => "too_many_columns",
            LogError::LengthMismatch { .. } => "length_mismatch",
            LogError::NoSignals { .. } => "no_signals",
            LogError::Mat { .. } => "mat_format",
            LogError::MatContent { .. } => "mat_content",
            LogError::Csv { .. } => "csv_syntax",
            LogError::InvalidArgument { .. } => "invalid_argument",
            LogError::Io { .. } => "io",
        }
    }
}

fn list(names: &[String]) -> String {
    if names.is_empty() {
        "none".to_string()
    } else {
        names.join(", ")
    }
}

fn dropped_note(dropped: usize) -> String {
    if dropped == 0 {
        String::new()
    } else {
        format!(" (after dropping {dropped} leading all-zero rows)")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_names_file_row_and_column() {
        let e = LogError::NonNumeric {
            file: "a.csv".into(),
            row: 3,
            column: "h".into(),
            value: "abc".into(),
        };
        assert_eq!(
            e.to_string(),
            "a.csv: line 3, column 'h': 'abc' is not a number"
        );
        assert_eq!(e.code(), "non_numeric");
    }

    #[test]
    fn too_few_samples_mentions_dropped_rows_only_when_some_were_dropped() {
        let mut e = LogError::TooFewSamples {
            file: "f".into(),
            found: 1,
            dropped_leading: 0,
        };
        assert_eq!(e.to_string(), "f: 1 samples, at least 2 needed");
        e = LogError::TooFewSamples {
            file: "f".into(),
            found: 0,
            dropped_leading: 4,
        };
        assert!(e
            .to_string()
            .contains("after dropping 4 leading all-zero rows"));
    }

    #[test]
    fn missing_column_lists_what_is_available() {
        let e = LogError::MissingColumn {
            file: "f.csv".into(),
            column: "t".into(),
            available: vec!["time".into(), "h".into()],
        };
        assert_eq!(
            e.to_string(),
            "f.csv: no column named 't' (available: time, h)"
        );
    }
}
