//! Frequency points from sinusoid tests in flight logs, and the pitch-sine fit over them.

use super::*;

/// `quadid fit pitch-sine`: every sinusoid segment of every log gives one point; together they
/// make one frequency response and one model.
pub fn fit_pitch_sine(
    logs: &[FlightLog],
    opts: &PitchSineOptions,
) -> Result<PitchFit, IdentifyError> {
    let mut points = Vec::new();
    let mut data = Vec::new();
    for log in logs {
        let (p, d) = sine_points(log, opts)?;
        points.extend(p);
        data.extend(d);
    }
    points.sort_by(|a, b| a.w.total_cmp(&b.w));
    unwrap_phases(&mut points);
    let table = FrequencyTable {
        name: logs.iter().map(|l| l.name()).collect::<Vec<_>>().join(", "),
        points,
    };
    fit_points(&table, opts.fit, opts.delay, opts.max_iterations, data)
}

/// Phases continuous along ω, starting in (−π, π] at the lowest frequency.
pub(super) fn unwrap_phases(points: &mut [FreqPoint]) {
    let wrapped: Vec<f64> = points.iter().map(|p| p.phase.unwrap_or(0.0)).collect();
    let un = crate::model::tf::unwrap(&wrapped);
    for (p, u) in points.iter_mut().zip(un) {
        p.phase = Some(u);
    }
}

pub(super) fn sine_points(
    log: &FlightLog,
    opts: &PitchSineOptions,
) -> Result<(Vec<FreqPoint>, Vec<DataRef>), IdentifyError> {
    let (t, r, y) = (
        log.time(),
        log.column(&opts.input)?,
        log.column(&opts.output)?,
    );
    let dt = log.sample_time();
    let nyquist = std::f64::consts::PI / dt;
    let mut points = Vec::new();
    let mut data = Vec::new();
    for (s, e) in moving_segments(t, r, 1.0) {
        let (ts, rs) = (&t[s..e], &r[s..e]);
        let Some(w) = estimate_frequency(ts, rs) else {
            continue;
        };
        if w >= nyquist {
            return Err(IdentifyError::AboveNyquist {
                file: log.name().into(),
                omega: w,
                nyquist,
            });
        }
        let period = 2.0 * std::f64::consts::PI / w;
        // The transient of the loop (time constant ~1/(ζωn), unknown before the fit) must die
        // out before the steady-state sine is read: skip 40 % of the segment, at least two
        // periods and 1 s.
        let settle = opts.settle.unwrap_or(
            (2.0 * period)
                .max(1.0)
                .max(0.4 * (ts[ts.len() - 1] - ts[0])),
        );
        let k0 = s + ts.partition_point(|&x| x < ts[0] + settle);
        if t[e - 1] - t[k0.min(e - 1)] < 1.5 * period {
            continue;
        }
        let (Some(fr), Some(fy)) = (
            fit_sine(&t[k0..e], &r[k0..e], w),
            fit_sine(&t[k0..e], &y[k0..e], w),
        ) else {
            continue;
        };
        // The reference acts held between samples (the link and the drone hold it, as the
        // time-domain simulations do); the fundamental of a held sinusoid lags its samples by
        // ω·dt/2 and is scaled by sinc(ω·dt/2), so the point is taken against that signal.
        let half = 0.5 * w * dt;
        let held_amp = fr.amplitude * half.sin() / half;
        let lag = fy.phase - (fr.phase - half);
        let phase = (lag + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        points.push(FreqPoint {
            w,
            ref_amp: held_amp,
            meas_amp: fy.amplitude,
            phase: Some(phase),
        });
        data.push(DataRef {
            name: log.name().into(),
            input: opts.input.clone(),
            output: opts.output.clone(),
            window: [t[k0], t[e - 1]],
            samples: e - k0,
            held_samples: 0,
        });
    }
    if points.is_empty() {
        return Err(IdentifyError::NoExperiment {
            file: log.name().into(),
            message: format!("no sinusoid segment found in {}", opts.input),
        });
    }
    Ok((points, data))
}
