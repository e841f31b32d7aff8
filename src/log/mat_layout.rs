//! Maps the variables of a MAT file onto a time vector and named columns.
//!
//! - A *Structure With Time* (a 1x1 struct with fields `time` and `signals`, as a Simulink
//!   To Workspace block writes it) gives columns `VAR:1..VAR:k` from `VAR.signals.values`
//!   (`N x k`; if `signals` is a struct array, the columns of its elements follow each other
//!   in one numbering). Its `time` is the log's time, under the name `t`.
//! - Otherwise the time is a plain variable `t`, `time` or `tout` (that order), a vector.
//! - Every other real numeric variable with `N` rows (or a `1 x N` row vector) gives columns
//!   `name:1..name:k`, or `name` if `k == 1`.
//! - Skipped: empty and `1x1` numeric variables (parameters), chars, cells, other structs,
//!   unsupported arrays, nameless or `__`-prefixed variables (MATLAB's subsystem data), and the
//!   other time-like variables. A numeric variable of any other size is an error.

use super::mat::{Value, Variable};
use super::validate::RawTable;
use super::LogError;

/// A column-major numeric block: its dimensions and data.
type Block<'a> = (&'a [usize], &'a [f64]);

const TIME_NAMES: [&str; 3] = ["t", "time", "tout"];

pub(crate) fn table(file: &str, vars: &[Variable]) -> Result<RawTable, LogError> {
    let bad = |message: String| LogError::MatContent {
        file: file.into(),
        message,
    };
    let (time_name, time_var, time) = find_time(vars).ok_or_else(|| bad(no_time(vars)))?;
    let n = time.len();
    let mut columns = Vec::new();
    for var in vars {
        if var.name.is_empty() || var.name.starts_with("__") {
            continue;
        }
        if let Some(sig) = signals_of(&var.value) {
            if let Some(own) = var.value.field("time").and_then(vector) {
                if !own.is_empty() && own != time {
                    return Err(bad(format!(
                        "{}.time differs from the time of {time_var}",
                        var.name
                    )));
                }
            }
            let blocks =
                signal_blocks(sig).map_err(|m| bad(format!("{}.signals: {m}", var.name)))?;
            add_columns(&mut columns, &var.name, blocks, n).map_err(bad)?;
        } else if TIME_NAMES.contains(&var.name.as_str()) {
            continue;
        } else if let Value::Numeric { dims, data } = &var.value {
            if data.len() <= 1 {
                continue;
            }
            add_columns(
                &mut columns,
                &var.name,
                vec![(dims.as_slice(), data.as_slice())],
                n,
            )
            .map_err(bad)?;
        }
    }
    Ok(RawTable::numbered(file, time_name, time, columns))
}

/// (time column name, variable it came from, time values).
fn find_time(vars: &[Variable]) -> Option<(&'static str, &str, Vec<f64>)> {
    let from_struct = vars.iter().find_map(|v| {
        signals_of(&v.value)?;
        let time = vector(v.value.field("time")?).filter(|t| !t.is_empty())?;
        Some(("t", v.name.as_str(), time))
    });
    from_struct.or_else(|| {
        TIME_NAMES.iter().find_map(|&name| {
            let v = vars.iter().find(|v| v.name == name)?;
            let time = vector(&v.value).filter(|t| !t.is_empty())?;
            Some((name, v.name.as_str(), time))
        })
    })
}

fn no_time(vars: &[Variable]) -> String {
    let seen: Vec<String> = vars
        .iter()
        .map(|v| format!("{} ({})", v.name, describe(&v.value)))
        .collect();
    format!(
        "no time vector found: expected a Structure With Time (VAR.time, VAR.signals.values) or a vector t, time or tout; the file holds: {}",
        if seen.is_empty() { "no variable".to_string() } else { seen.join(", ") }
    )
}

fn describe(v: &Value) -> String {
    let dims = |d: &[usize]| {
        d.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join("x")
    };
    match v {
        Value::Numeric { dims: d, .. } => format!("{} numeric", dims(d)),
        Value::Struct {
            dims: d, fields, ..
        } => format!("{} struct of {}", dims(d), fields.join("/")),
        Value::Cell { dims: d, .. } => format!("{} cell", dims(d)),
        Value::Char { dims: d } => format!("{} char", dims(d)),
        Value::Unsupported { what } => what.clone(),
    }
}

/// The `signals` field of a Structure With Time.
fn signals_of(v: &Value) -> Option<&Value> {
    match v {
        Value::Struct { dims, .. } if dims.iter().product::<usize>() == 1 => {
            v.field("time")?;
            v.field("signals")
        }
        _ => None,
    }
}

/// The `values` of each element of a (possibly 1 x m) `signals` struct.
fn signal_blocks(sig: &Value) -> Result<Vec<Block<'_>>, String> {
    let Value::Struct {
        fields, elements, ..
    } = sig
    else {
        return Err("not a struct".into());
    };
    let j = fields
        .iter()
        .position(|f| f == "values")
        .ok_or("no field 'values'")?;
    if elements.is_empty() {
        return Err("no element".into());
    }
    elements
        .iter()
        .map(|e| match e.get(j) {
            Some(Value::Numeric { dims, data }) => Ok((dims.as_slice(), data.as_slice())),
            Some(other) => Err(format!(
                "values is {}, expected a real numeric matrix",
                describe(other)
            )),
            None => Err("an element lacks its values".into()),
        })
        .collect()
}

/// Appends the columns of `blocks` (column-major matrices of `n` rows, or `1 x n` vectors)
/// as `name:1..name:k`, or `name` if there is one column in all.
fn add_columns(
    out: &mut Vec<(String, Vec<f64>)>,
    name: &str,
    blocks: Vec<Block<'_>>,
    n: usize,
) -> Result<(), String> {
    let mut cols: Vec<Vec<f64>> = Vec::new();
    for (dims, data) in blocks {
        let is_row_vector = dims.len() == 2 && dims.first() == Some(&1) && dims.get(1) == Some(&n);
        if is_row_vector {
            cols.push(data.to_vec());
            continue;
        }
        if dims.len() != 2 || dims.first() != Some(&n) {
            let shape: Vec<String> = dims.iter().map(|d| d.to_string()).collect();
            return Err(format!(
                "dimension mismatch: {name} is {}, the time vector has {n} samples",
                shape.join("x")
            ));
        }
        // n >= 1 here: a time vector is never empty.
        cols.extend(data.chunks(n.max(1)).map(<[f64]>::to_vec));
    }
    if cols.len() == 1 {
        out.extend(cols.into_iter().map(|c| (name.to_string(), c)));
    } else {
        out.extend(
            cols.into_iter()
                .enumerate()
                .map(|(i, c)| (format!("{name}:{}", i + 1), c)),
        );
    }
    Ok(())
}

/// A numeric vector (`N x 1` or `1 x N`) as values.
fn vector(v: &Value) -> Option<Vec<f64>> {
    match v {
        Value::Numeric { dims, data }
            if dims.len() == 2 && (dims.contains(&1) || data.is_empty()) =>
        {
            Some(data.clone())
        }
        _ => None,
    }
}
