//! The per-request bounds of the service, checked before anything is allocated or computed, so
//! no single request can take more than its share of memory or CPU.

use super::RequestError;
use std::collections::HashSet;

type Checked = Result<(), RequestError>;

/// The most samples (points) one response holds per signal: a simulation, a Bode grid, a step
/// response, a log's data or a comparison. Minutes at 1 kHz; ask for a window for more.
pub const MAX_POINTS: usize = 100_000;

/// The most ids one request names: logs of one fit, models of one comparison.
pub const MAX_IDS: usize = 32;

/// The most iterations a fit may be asked to run (its default is far below).
pub const MAX_ITERATIONS: usize = 1000;

/// The highest model order (poles, zeros) a fit may be asked for.
pub const MAX_ORDER: usize = 8;

/// A 400 naming the parameter and its limit.
pub fn over_limit(param: &str, found: impl std::fmt::Display, limit: usize) -> RequestError {
    RequestError::new(
        "over_limit",
        format!("{param}: {found} is over the limit of {limit}"),
    )
}

/// `points` samples are within [`MAX_POINTS`], or a 400 naming `param`.
pub fn check_points(param: &str, points: usize) -> Checked {
    if points > MAX_POINTS {
        return Err(over_limit(param, format!("{points} points"), MAX_POINTS));
    }
    Ok(())
}

/// The shortest time grid the service draws, s: the contract's `minimum` of `t_end`. Below a
/// microsecond the default step (`t_end`/1000) runs into subnormal numbers.
pub const MIN_T_END: f64 = 1e-6;

/// A time grid from 0 to `t_end` by `dt`: both finite, `t_end` at least [`MIN_T_END`], `dt`
/// above 0, and at most [`MAX_POINTS`] points.
pub fn check_grid(t_end: f64, dt: f64) -> Checked {
    if !(t_end.is_finite() && t_end >= MIN_T_END && dt.is_finite() && dt > 0.0) {
        return Err(RequestError::new(
            "invalid_grid",
            format!(
                "t_end must be finite and at least {MIN_T_END:?} s and dt finite and > 0 s, \
                 got {t_end:?} and {dt:?}"
            ),
        ));
    }
    if grid_points(t_end, dt) > MAX_POINTS as f64 {
        let found = format!("{} points", grid_points(t_end, dt));
        return Err(over_limit("t_end/dt", found, MAX_POINTS));
    }
    Ok(())
}

/// The number of points `time_grid(t_end, dt)` makes (both checked finite and > 0 by the
/// caller), computed in floating point so that a huge ratio cannot overflow.
pub fn grid_points(t_end: f64, dt: f64) -> f64 {
    (t_end / dt).round() + 1.0
}

/// The most samples a confidence band is computed over (each band is about 400 responses).
pub const MAX_BAND_POINTS: usize = 20_000;

/// A band of `points` samples at `level` is asked for: its size within bounds.
pub fn check_band(level: Option<f64>, points: usize) -> Checked {
    if level.is_some() && points > MAX_BAND_POINTS {
        return Err(over_limit(
            "points with ci",
            format!("{points} points"),
            MAX_BAND_POINTS,
        ));
    }
    Ok(())
}

/// The most lags a validation's correlation tests take.
pub const MAX_LAGS: usize = 200;

/// The most tags a model takes, and the longest tag.
pub const MAX_TAGS: usize = 16;
pub const MAX_TAG_CHARS: usize = 40;

/// At most [`MAX_IDS`] ids, none repeated.
pub fn check_ids(param: &str, ids: &[i64]) -> Checked {
    if ids.len() > MAX_IDS {
        return Err(over_limit(param, format!("{} ids", ids.len()), MAX_IDS));
    }
    let mut seen = HashSet::with_capacity(ids.len());
    if let Some(id) = ids.iter().find(|id| !seen.insert(**id)) {
        return Err(RequestError::new(
            "duplicate_id",
            format!("{param}: id {id} appears more than once"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_bounded_and_unique() {
        assert!(check_ids("log_ids", &[1, 2, 3]).is_ok());
        assert!(check_ids("log_ids", &[1, 2, 1]).is_err());
        let many: Vec<i64> = (1..=MAX_IDS as i64 + 1).collect();
        let e = check_ids("log_ids", &many).expect_err("too many");
        assert!(e.to_string().contains("log_ids") && e.to_string().contains("32"));
    }

    #[test]
    fn grid_points_do_not_overflow() {
        assert_eq!(grid_points(10.0, 0.01), 1001.0);
        assert!(grid_points(1e300, 1e-300) > MAX_POINTS as f64);
    }
}
