//! Derived views of a `FlightLog`: time windows, uniform resampling and held-sample masks.

use super::validate::{self, Quirks, RawTable};
use super::{FlightLog, LogError};

/// More grid points than this in `resample_uniform` is taken for a mistaken step.
const MAX_RESAMPLED: f64 = 1e8;

impl FlightLog {
    /// The samples with `t0 <= t <= t1`; [`LogError::TooFewSamples`] if fewer than 2.
    pub fn window(&self, t0: f64, t1: f64) -> Result<FlightLog, LogError> {
        let keep: Vec<bool> = self.time.iter().map(|&t| t0 <= t && t <= t1).collect();
        let pick = |v: &[f64]| -> Vec<f64> {
            v.iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(x, _)| *x)
                .collect()
        };
        let columns = self
            .columns
            .iter()
            .map(|(n, v)| (n.clone(), pick(v)))
            .collect();
        self.rebuilt(pick(&self.time), columns)
    }

    /// Whether every time step is within `rel_tol` (relative) of the median step.
    pub fn is_uniform(&self, rel_tol: f64) -> bool {
        let dt = self.sample_time();
        self.time
            .windows(2)
            .all(|w| ((w[1] - w[0]) - dt).abs() <= rel_tol * dt)
    }

    /// The log linearly interpolated onto `t0, t0 + dt, ...` up to the last time stamp (the
    /// grid is `t0 + k dt`, not a running sum, so it does not drift). Errors if `dt` is not
    /// positive and finite, would make more than 1e8 samples, or leaves fewer than 2.
    pub fn resample_uniform(&self, dt: f64) -> Result<FlightLog, LogError> {
        let (t0, span) = (self.time.first().copied().unwrap_or(0.0), self.duration());
        if !(dt.is_finite() && dt > 0.0) || span / dt > MAX_RESAMPLED {
            return Err(LogError::InvalidArgument {
                file: self.name.clone(),
                message: format!("resampling step {dt} s is not usable for a {span} s log"),
            });
        }
        // The small slack keeps the last stamp when span is a whole number of steps.
        let n = (span / dt * (1.0 + 1e-9)).floor() as usize + 1;
        let grid: Vec<f64> = (0..n).map(|k| t0 + k as f64 * dt).collect();
        let columns = self
            .columns
            .iter()
            .map(|(name, v)| (name.clone(), interpolate(&self.time, v, &grid)))
            .collect();
        self.rebuilt(grid, columns)
    }

    /// `true` where a sample equals the previous one exactly (a held or repeated sample);
    /// the first sample is never held.
    pub fn held_mask(&self, column: &str) -> Result<Vec<bool>, LogError> {
        let v = self.column(column)?;
        let mut mask = vec![false; v.len()];
        for (m, w) in mask.iter_mut().skip(1).zip(v.windows(2)) {
            *m = w[1] == w[0];
        }
        Ok(mask)
    }

    /// Held samples over the samples that could be held (all but the first).
    pub fn held_fraction(&self, column: &str) -> Result<f64, LogError> {
        let mask = self.held_mask(column)?;
        let held = mask.iter().filter(|h| **h).count();
        Ok(held as f64 / (mask.len().saturating_sub(1).max(1)) as f64)
    }

    /// A log with the same name, time name and quirk counts over new vectors.
    fn rebuilt(
        &self,
        time: Vec<f64>,
        columns: Vec<(String, Vec<f64>)>,
    ) -> Result<FlightLog, LogError> {
        let table = RawTable::numbered(&self.name, &self.time_name, time, columns);
        let mut log = validate::build(table, Quirks::Strict)?;
        log.dropped_leading_rows = self.dropped_leading_rows;
        log.dropped_duplicate_rows = self.dropped_duplicate_rows;
        Ok(log)
    }
}

/// Linear interpolation of `(t, v)` at `grid` (inside `t`'s range, both increasing).
fn interpolate(t: &[f64], v: &[f64], grid: &[f64]) -> Vec<f64> {
    let mut j = 0;
    grid.iter()
        .map(|&g| {
            while j + 2 < t.len() && t.get(j + 1).is_some_and(|&tj| tj < g) {
                j += 1;
            }
            match (t.get(j), t.get(j + 1), v.get(j), v.get(j + 1)) {
                (Some(&ta), Some(&tb), Some(&va), Some(&vb)) => {
                    let s = ((g - ta) / (tb - ta)).clamp(0.0, 1.0);
                    va + s * (vb - va)
                }
                _ => v.first().copied().unwrap_or(0.0),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log(time: Vec<f64>, h: Vec<f64>) -> FlightLog {
        FlightLog::new("w", time, vec![("h".to_string(), h)]).expect("valid")
    }

    #[test]
    fn window_keeps_both_ends_inclusive() {
        let l = log(vec![0.0, 1.0, 2.0, 3.0], vec![5.0, 6.0, 7.0, 8.0]);
        let w = l.window(1.0, 2.0).expect("two samples");
        assert_eq!(w.time(), &[1.0, 2.0]);
        assert_eq!(w.column("h").expect("h"), &[6.0, 7.0]);
    }

    #[test]
    fn a_window_with_one_sample_is_too_few() {
        let l = log(vec![0.0, 1.0, 2.0], vec![5.0, 6.0, 7.0]);
        assert!(matches!(
            l.window(0.5, 1.5),
            Err(LogError::TooFewSamples { found: 1, .. })
        ));
        assert!(l.window(f64::NAN, 3.0).is_err());
    }

    #[test]
    fn jittery_time_is_not_uniform_and_resamples_linearly() {
        let l = log(vec![0.0, 0.1, 0.23, 0.3], vec![0.0, 1.0, 2.3, 3.0]);
        assert!(!l.is_uniform(0.05));
        assert!(l.is_uniform(0.5));
        let r = l.resample_uniform(0.1).expect("resampled");
        assert_eq!(r.len(), 4);
        for (t, h) in r.time().iter().zip(r.column("h").expect("h")) {
            assert!((t * 10.0 - h).abs() < 1e-9, "h({t}) = {h}");
        }
    }

    #[test]
    fn resampling_with_a_bad_step_is_an_error() {
        let l = log(vec![0.0, 1.0], vec![0.0, 1.0]);
        for dt in [0.0, -1.0, f64::NAN, 1e-12] {
            assert!(matches!(
                l.resample_uniform(dt),
                Err(LogError::InvalidArgument { .. })
            ));
        }
        assert!(matches!(
            l.resample_uniform(5.0),
            Err(LogError::TooFewSamples { .. })
        ));
    }

    #[test]
    fn held_mask_marks_exact_repeats_of_the_previous_sample() {
        let l = log(vec![0.0, 1.0, 2.0, 3.0, 4.0], vec![1.0, 1.0, 2.0, 2.0, 2.0]);
        let mask = l.held_mask("h").expect("h");
        assert_eq!(mask, vec![false, true, false, true, true]);
        assert!((l.held_fraction("h").expect("h") - 0.75).abs() < 1e-12);
        assert!(l.held_mask("nope").is_err());
    }
}
