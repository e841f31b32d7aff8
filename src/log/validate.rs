//! Turns a parsed table into a `FlightLog`: applies the real-log quirk rules, then enforces the invariants.

use super::{FlightLog, LogError, MAX_COLUMNS};
use std::collections::HashSet;

/// A table as a reader parsed it, before any check. `rows[i]` is how errors name sample `i`
/// (a CSV line number, or a 1-based MAT row).
pub(crate) struct RawTable {
    pub file: String,
    pub time_name: String,
    pub time: Vec<f64>,
    pub columns: Vec<(String, Vec<f64>)>,
    pub rows: Vec<u64>,
}

impl RawTable {
    /// A table whose samples are named 1, 2, ... (MAT rows, logs built in code).
    pub fn numbered(
        file: &str,
        time_name: &str,
        time: Vec<f64>,
        columns: Vec<(String, Vec<f64>)>,
    ) -> RawTable {
        let rows = (1..=time.len() as u64).collect();
        RawTable {
            file: file.to_string(),
            time_name: time_name.to_string(),
            time,
            columns,
            rows,
        }
    }
}

/// Which quirk rules of real logs to apply: all of them for the kit's MAT files, the ones that
/// cannot remove real data for CSV files, none for logs built in code.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Quirks {
    /// MAT files of the Simulink kit: leading all-zero rows go whatever their time stamps.
    Kit,
    /// CSV: leading all-zero rows go only while their time does not advance (a CSV that starts
    /// at rest with every signal exactly 0 is real data, e.g. a simulation's).
    Csv,
    Strict,
}

/// Checks names, lengths and finiteness, applies the quirks, then checks the time order.
pub(crate) fn build(mut t: RawTable, quirks: Quirks) -> Result<FlightLog, LogError> {
    check_names(&t)?;
    check_lengths(&t)?;
    check_finite(&t)?;
    let mut dropped_leading = 0;
    let mut dropped_duplicates = 0;
    if quirks != Quirks::Strict {
        dropped_leading = leading_zero_rows(&t, quirks == Quirks::Kit);
        if dropped_leading > 0 {
            remove_rows(&mut t, |i| i < dropped_leading);
        }
        let dup = duplicate_rows(&t)?;
        dropped_duplicates = dup.iter().filter(|d| **d).count();
        if dropped_duplicates > 0 {
            remove_rows(&mut t, |i| dup.get(i).copied().unwrap_or(false));
        }
    }
    if t.time.len() < 2 {
        return Err(LogError::TooFewSamples {
            file: t.file,
            found: t.time.len(),
            dropped_leading,
        });
    }
    check_increasing(&t)?;
    Ok(FlightLog::from_parts(
        t.file,
        t.time_name,
        t.time,
        t.columns,
        dropped_leading,
        dropped_duplicates,
    ))
}

fn check_names(t: &RawTable) -> Result<(), LogError> {
    if t.columns.is_empty() {
        return Err(LogError::NoSignals {
            file: t.file.clone(),
        });
    }
    if t.columns.len() >= MAX_COLUMNS {
        return Err(LogError::TooManyColumns {
            file: t.file.clone(),
            found: t.columns.len() + 1,
            limit: MAX_COLUMNS,
        });
    }
    // A set, so that checking a wide table is linear in its width.
    let mut seen: HashSet<&str> = HashSet::with_capacity(t.columns.len() + 1);
    seen.insert(t.time_name.as_str());
    for (i, (name, _)) in t.columns.iter().enumerate() {
        if name.trim().is_empty() {
            return Err(LogError::BlankColumnName {
                file: t.file.clone(),
                column: i + 1,
            });
        }
        if !seen.insert(name.as_str()) {
            return Err(LogError::DuplicateColumn {
                file: t.file.clone(),
                column: name.clone(),
            });
        }
    }
    Ok(())
}

fn check_lengths(t: &RawTable) -> Result<(), LogError> {
    for (name, values) in &t.columns {
        if values.len() != t.time.len() {
            return Err(LogError::LengthMismatch {
                file: t.file.clone(),
                column: name.clone(),
                expected: t.time.len(),
                found: values.len(),
            });
        }
    }
    Ok(())
}

/// Reports the first non-finite value in file order (row by row, time first).
fn check_finite(t: &RawTable) -> Result<(), LogError> {
    // Column by column (a scan the compiler vectorises), then the first bad row's first bad
    // column: the error a row-by-row scan would give.
    let columns =
        || std::iter::once((&t.time_name, &t.time)).chain(t.columns.iter().map(|(n, v)| (n, v)));
    let first_bad = columns()
        .filter_map(|(_, v)| v.iter().position(|x| !x.is_finite()))
        .min();
    let Some(i) = first_bad else {
        return Ok(());
    };
    let bad = columns().find_map(|(n, v)| v.get(i).filter(|x| !x.is_finite()).map(|&x| (n, x)));
    let (column, value) = bad.map_or((t.time_name.clone(), f64::NAN), |(n, x)| (n.clone(), x));
    Err(LogError::NonFinite {
        file: t.file.clone(),
        row: row_of(t, i),
        column,
        value: value.to_string(),
    })
}

/// Leading rows in which every signal is exactly zero: the kit logs them before the first
/// navigation packet arrives, with advancing time stamps (`any_time`); elsewhere only those
/// whose time repeats the first one are such filler.
fn leading_zero_rows(t: &RawTable, any_time: bool) -> usize {
    let first = t.time.first().copied();
    let n = (0..t.time.len())
        .take_while(|&i| t.columns.iter().all(|(_, v)| v.get(i) == Some(&0.0)))
        .take_while(|&i| any_time || t.time.get(i).copied() == first)
        .count();
    // Without advancing time the last filler row is the first real sample (time 0, at rest).
    if any_time || n == 0 {
        n
    } else {
        n - 1
    }
}

/// Marks rows that repeat the previous kept row exactly (time and every signal). A repeated
/// time with any differing value is an error: which of the two samples is right is unknowable.
fn duplicate_rows(t: &RawTable) -> Result<Vec<bool>, LogError> {
    let mut dup = vec![false; t.time.len()];
    for i in 1..t.time.len() {
        if t.time.get(i) != t.time.get(i - 1) {
            continue;
        }
        let same = t.columns.iter().all(|(_, v)| v.get(i) == v.get(i - 1));
        if !same {
            return Err(not_increasing(t, i));
        }
        if let Some(d) = dup.get_mut(i) {
            *d = true;
        }
    }
    Ok(dup)
}

fn check_increasing(t: &RawTable) -> Result<(), LogError> {
    match t.time.windows(2).position(|w| w[1] <= w[0]) {
        Some(i) => Err(not_increasing(t, i + 1)),
        None => Ok(()),
    }
}

fn not_increasing(t: &RawTable, i: usize) -> LogError {
    LogError::TimeNotIncreasing {
        file: t.file.clone(),
        row: row_of(t, i),
        previous: t.time.get(i.wrapping_sub(1)).copied().unwrap_or(f64::NAN),
        value: t.time.get(i).copied().unwrap_or(f64::NAN),
    }
}

fn row_of(t: &RawTable, i: usize) -> u64 {
    t.rows.get(i).copied().unwrap_or(i as u64 + 1)
}

/// Removes, from time, every column and the row labels, the rows `drop` selects.
fn remove_rows(t: &mut RawTable, drop: impl Fn(usize) -> bool) {
    fn keep<T: Copy>(v: &mut Vec<T>, drop: &impl Fn(usize) -> bool) {
        let mut i = 0;
        v.retain(|_| {
            i += 1;
            !drop(i - 1)
        });
    }
    keep(&mut t.time, &drop);
    keep(&mut t.rows, &drop);
    for (_, v) in &mut t.columns {
        keep(v, &drop);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(time: Vec<f64>, h: Vec<f64>) -> RawTable {
        RawTable::numbered("x", "t", time, vec![("h".into(), h)])
    }

    #[test]
    fn leading_zero_rows_of_the_kit_are_dropped_whatever_their_time() {
        let t = table(vec![0.0, 0.0, 0.1, 0.2, 0.3], vec![0.0, 0.0, 0.0, 1.0, 0.0]);
        let log = build(t, Quirks::Kit).expect("valid");
        assert_eq!(log.dropped_leading_rows(), 3);
        assert_eq!(log.time(), &[0.2, 0.3]);
    }

    #[test]
    fn leading_zero_rows_of_a_csv_go_only_while_their_time_repeats() {
        let t = table(vec![0.0, 0.0, 0.1, 0.2, 0.3], vec![0.0, 0.0, 0.0, 1.0, 0.0]);
        let log = build(t, Quirks::Csv).expect("valid");
        assert_eq!(log.dropped_leading_rows(), 1);
        assert_eq!(log.time(), &[0.0, 0.1, 0.2, 0.3]);
    }

    #[test]
    fn strict_building_keeps_zero_rows_and_rejects_repeated_time() {
        let t = table(vec![0.0, 0.0, 0.1], vec![0.0, 0.0, 1.0]);
        match build(t, Quirks::Strict) {
            Err(LogError::TimeNotIncreasing { row: 2, .. }) => {}
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn exact_duplicate_rows_are_dropped_and_counted() {
        let t = table(vec![0.0, 0.1, 0.1, 0.2], vec![1.0, 2.0, 2.0, 3.0]);
        let log = build(t, Quirks::Kit).expect("valid");
        assert_eq!(log.time(), &[0.0, 0.1, 0.2]);
        assert_eq!(log.dropped_duplicate_rows(), 1);
    }

    #[test]
    fn a_repeated_time_with_other_values_is_not_increasing_at_its_row() {
        let t = table(vec![0.0, 0.1, 0.1, 0.2], vec![1.0, 2.0, 2.5, 3.0]);
        match build(t, Quirks::Kit) {
            Err(LogError::TimeNotIncreasing {
                row: 3,
                previous,
                value,
                ..
            }) => assert_eq!((previous, value), (0.1, 0.1)),
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn an_all_zero_log_is_too_short_after_dropping() {
        let t = table(vec![0.0, 0.1, 0.2], vec![0.0, 0.0, 0.0]);
        match build(t, Quirks::Kit) {
            Err(LogError::TooFewSamples {
                found: 0,
                dropped_leading: 3,
                ..
            }) => {}
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn a_signal_named_like_the_time_column_is_a_duplicate() {
        let t = RawTable::numbered("x", "t", vec![0.0, 1.0], vec![("t".into(), vec![1.0, 2.0])]);
        assert!(matches!(
            build(t, Quirks::Strict),
            Err(LogError::DuplicateColumn { column, .. }) if column == "t"
        ));
    }
}
