//! Frequency points from sinusoid tests in flight logs, and the pitch-sine fit over them.
//!
//! Every sinusoid segment of every log (one file per frequency, or several segments in one
//! file) is one point: the sampled response's sine fit over the sampled reference's, at the
//! reference's own frequency, once the loop's transient has died out. How long that takes is a
//! property of the loop, not of the test: after the delay T, the transient decays as e^(−σt)
//! with σ the slowest pole's decay rate (ζωn for the report's complex pair). So:
//!
//! 1. a first pass skips 40 % of each sinusoid (at least 1 s) and fits the model;
//! 2. each later pass skips T + 5/σ from that model and fits again, until the settling time
//!    moves by less than a sample. e^(−5) leaves 0.7 % of the transient where the window
//!    opens, and it decays on through the window, so little of it projects onto the test's
//!    sinusoid: on noise-free tests of the report's loop the model comes back to 0.01 %.
//!
//! A segment that cannot give a point (no sinusoid, above Nyquist, less than one period left
//! once settled) is skipped with its reason; the fit fails only when too few points remain.
//! Points are weighted by 1/σ of their ratio (σ from the sine fit's residual), and compared
//! with the held input's exact discrete-time response (`HeldResponse`).

use super::*;
use crate::identify::experiment::InputSignal;

/// Time constants of the slowest pole skipped after the delay.
const SETTLE_TIME_CONSTANTS: f64 = 5.0;
/// Fits after the first, at most.
const MAX_REFINEMENTS: usize = 4;

/// How one point was read off its segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SineReading {
    pub file: String,
    /// 1-based, in the file's order.
    pub segment: usize,
    pub w: f64,
    /// Where the sinusoid starts and ends, s.
    pub span: [f64; 2],
    /// Seconds skipped from its start as the loop's transient.
    pub settle_s: f64,
    /// The samples read, s.
    pub window: [f64; 2],
    pub samples: usize,
    pub periods: f64,
    pub ref_amp: f64,
    pub meas_amp: f64,
    pub phase: f64,
    /// RMS of the response's sine-fit residual, rad.
    pub rms_residual: f64,
    /// Standard deviation of the ratio meas/ref implied by that residual.
    pub ratio_std: f64,
}

/// A file or segment that gave no point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    pub file: String,
    pub segment: Option<usize>,
    pub w: Option<f64>,
    pub reason: String,
}

/// A sinusoid segment of a log, before its point is read.
struct Segment<'a> {
    log: &'a FlightLog,
    index: usize,
    range: (usize, usize),
    w: f64,
    reference: &'a [f64],
    response: &'a [f64],
}

impl Segment<'_> {
    fn span(&self) -> [f64; 2] {
        let t = self.log.time();
        [t[self.range.0], t[self.range.1 - 1]]
    }
    fn skip(&self, reason: String) -> Skipped {
        Skipped {
            file: self.log.name().into(),
            segment: Some(self.index),
            w: Some(self.w),
            reason,
        }
    }
}

/// `quadid fit pitch-sine`: every sinusoid segment of every log gives one point; together they
/// make one frequency response and one model.
pub fn fit_pitch_sine(
    logs: &[FlightLog],
    opts: &PitchSineOptions,
) -> Result<PitchFit, IdentifyError> {
    let mut skipped = Vec::new();
    let mut segments = Vec::new();
    for log in logs {
        segments.extend(find_segments(log, opts, &mut skipped)?);
    }
    let name = logs.iter().map(|l| l.name()).collect::<Vec<_>>().join(", ");
    if let Some(s) = opts.settle {
        let mut fit = fit_pass(&name, &segments, &skipped, |_| s, opts)?;
        fit.settle = Some(format!(
            "{s} s skipped at the start of each sinusoid, as asked"
        ));
        return Ok(fit);
    }
    let first = |seg: &Segment| (0.4 * (seg.span()[1] - seg.span()[0])).max(1.0);
    let mut fit = fit_pass(&name, &segments, &skipped, first, opts)?;
    let mut rule = "40 % of each sinusoid, at least 1 s (the first pass: no loop known yet)".into();
    let mut last = f64::NAN;
    let dt = logs
        .iter()
        .map(|l| l.sample_time())
        .fold(f64::INFINITY, f64::min);
    for pass in 2..=MAX_REFINEMENTS + 1 {
        let Some((settle, why)) = loop_settling(&fit) else {
            rule = format!("{rule}; the fitted loop has no decaying transient, so it was kept");
            break;
        };
        if (settle - last).abs() < dt {
            break;
        }
        match fit_pass(&name, &segments, &skipped, |_| settle, opts) {
            Ok(next) => fit = next,
            Err(e) if pass == 2 => return Err(e),
            Err(_) => break,
        }
        rule = format!("{why}, from the fit before it (pass {pass})");
        last = settle;
    }
    fit.settle = Some(rule);
    Ok(fit)
}

/// T + 5/σ of a fitted model, and how it came about; None for a loop that does not decay.
fn loop_settling(fit: &PitchFit) -> Option<(f64, String)> {
    let sigma = fit
        .poles
        .iter()
        .map(|p| -p[0])
        .fold(f64::INFINITY, f64::min);
    if !(sigma.is_finite() && sigma > 0.0) {
        return None;
    }
    let settle = fit.delay_s + SETTLE_TIME_CONSTANTS / sigma;
    let why = format!(
        "the loop's transient: delay {:.3} s + {SETTLE_TIME_CONSTANTS} time constants of its slowest pole (1/{sigma:.3} s) = {settle:.3} s",
        fit.delay_s
    );
    Some((settle, why))
}

/// Reads every segment with the settling time `settle` gives it and fits the points.
fn fit_pass(
    name: &str,
    segments: &[Segment],
    skipped: &[Skipped],
    settle: impl Fn(&Segment) -> f64,
    opts: &PitchSineOptions,
) -> Result<PitchFit, IdentifyError> {
    let mut skipped = skipped.to_vec();
    let mut read = Vec::new();
    for seg in segments {
        match read_point(seg, settle(seg), opts) {
            Ok(r) => read.push(r),
            Err(reason) => skipped.push(seg.skip(reason)),
        }
    }
    read.sort_by(|a, b| a.0.w.total_cmp(&b.0.w));
    let (mut points, mut readings, mut data) = (Vec::new(), Vec::new(), Vec::new());
    for (p, r, d) in read {
        points.push(p);
        readings.push(r);
        data.push(d);
    }
    unwrap_phases(&mut points);
    let table = FrequencyTable {
        name: name.into(),
        points,
    };
    enough_points(&table, opts, &skipped)?;
    let weights = weights(&readings);
    let mut fit = fit_points(
        &table,
        weights,
        opts.fit,
        opts.delay,
        opts.max_iterations,
        data,
    )?;
    for (r, p) in readings.iter_mut().zip(&table.points) {
        r.phase = p.phase.unwrap_or(r.phase);
    }
    fit.readings = readings;
    fit.skipped = skipped;
    Ok(fit)
}

/// 1/σ of each ratio, scaled to a mean of 1.
fn weights(readings: &[SineReading]) -> Vec<f64> {
    let raw: Vec<f64> = readings
        .iter()
        .map(|r| 1.0 / r.ratio_std.max(1e-12 * r.meas_amp / r.ref_amp).max(1e-300))
        .collect();
    let mean = raw.iter().sum::<f64>() / raw.len().max(1) as f64;
    raw.iter().map(|w| w / mean).collect()
}

/// The error when too few points remain, naming what was skipped and why.
fn enough_points(
    table: &FrequencyTable,
    opts: &PitchSineOptions,
    skipped: &[Skipped],
) -> Result<(), IdentifyError> {
    let complex = complex_fit(table, opts.fit).unwrap_or(false) && !table.points.is_empty();
    let delay = opts.delay.unwrap_or(if complex {
        DelayOption::Estimate
    } else {
        DelayOption::None
    });
    let needed = points_needed(complex, delay);
    if table.points.len() >= needed {
        return Ok(());
    }
    let reasons: Vec<String> = skipped
        .iter()
        .map(|s| {
            let seg = s.segment.map_or(String::new(), |i| format!(" segment {i}"));
            let w = s.w.map_or(String::new(), |w| format!(" ({w:.3} rad/s)"));
            format!("{}{seg}{w}: {}", s.file, s.reason)
        })
        .collect();
    Err(IdentifyError::NoExperiment {
        file: table.name.clone(),
        message: format!(
            "{} usable sinusoid point(s); the {} fit needs at least {needed}{}{}",
            table.points.len(),
            if complex { "complex" } else { "magnitude" },
            if reasons.is_empty() {
                ""
            } else {
                ". Skipped: "
            },
            reasons.join("; ")
        ),
    })
}

/// Phases continuous along ω, starting in (−π, π] at the lowest frequency.
pub(super) fn unwrap_phases(points: &mut [FreqPoint]) {
    let wrapped: Vec<f64> = points.iter().map(|p| p.phase.unwrap_or(0.0)).collect();
    let un = crate::model::tf::unwrap(&wrapped);
    for (p, u) in points.iter_mut().zip(un) {
        p.phase = Some(u);
    }
}

/// The sinusoid segments of a log; the ones that are not usable sinusoids go to `skipped`.
fn find_segments<'a>(
    log: &'a FlightLog,
    opts: &PitchSineOptions,
    skipped: &mut Vec<Skipped>,
) -> Result<Vec<Segment<'a>>, IdentifyError> {
    let (t, r, y) = (
        log.time(),
        log.column(&opts.input)?,
        log.column(&opts.output)?,
    );
    let nyquist = std::f64::consts::PI / log.sample_time();
    let ranges = moving_segments(t, r, 1.0);
    if ranges.is_empty() {
        skipped.push(Skipped {
            file: log.name().into(),
            segment: None,
            w: None,
            reason: format!("the reference {} never moves", opts.input),
        });
    }
    let mut out = Vec::new();
    for (i, &range) in ranges.iter().enumerate() {
        match sinusoid((t, r), range, nyquist) {
            Ok((range, w)) => out.push(Segment {
                log,
                index: i + 1,
                range,
                w,
                reference: r,
                response: y,
            }),
            Err((w, reason)) => skipped.push(Skipped {
                file: log.name().into(),
                segment: Some(i + 1),
                w,
                reason,
            }),
        }
    }
    Ok(out)
}

/// A moving segment of the reference as a sinusoid: its sample range and ω, or the ω (when
/// read) and the reason it is none.
fn sinusoid(
    (t, r): (&[f64], &[f64]),
    (s, e): (usize, usize),
    nyquist: f64,
) -> Result<((usize, usize), f64), (Option<f64>, String)> {
    // A segment that stops before the log does closes on the first sample of the rest
    // after it (the last change): that sample is not on the sinusoid either.
    let e = if e < r.len() && e - s > 2 && r[e - 1] == r[e] {
        e - 1
    } else {
        e
    };
    // The segment opens on the last sample at rest (where the transient starts), which
    // is not on the sinusoid unless it falls on a zero of it: ω is read after it.
    let m = (s + 1).min(e - 1);
    let Some(w) = estimate_frequency(&t[m..e], &r[m..e]) else {
        let reason = format!(
            "the reference crosses its mean fewer than 3 times in {:.2} s: not a sinusoid, or less than a period",
            t[e - 1] - t[s]
        );
        return Err((None, reason));
    };
    if w >= nyquist {
        let reason = format!("above the Nyquist limit {nyquist:.3} rad/s of the sample time");
        return Err((Some(w), reason));
    }
    match fit_sine(&t[m..e], &r[m..e], w) {
        Some(f) if f.rms_residual <= 0.05 * f.amplitude => Ok(((s, e), w)),
        f => {
            let pct = f.map_or(f64::NAN, |f| 100.0 * f.rms_residual / f.amplitude);
            let reason = format!(
                "the reference is not a sinusoid (a sine fit leaves {pct:.1} % of its amplitude)"
            );
            Err((Some(w), reason))
        }
    }
}

/// The first sample `settle` seconds into the segment, when at least one period and 8 samples
/// are left after it; Err is the reason they are not.
fn settled(seg: &Segment, settle: f64, period: f64) -> Result<usize, String> {
    let t = seg.log.time();
    let (s, e) = seg.range;
    let [t0, t1] = seg.span();
    let k0 = s + t[s..e].partition_point(|&x| x < t0 + settle);
    let left = if k0 < e { t1 - t[k0] } else { 0.0 };
    if left < period || e - k0.min(e) < 8 {
        return Err(format!(
            "settling {settle:.2} s leaves {left:.2} s of the {:.2} s sinusoid, less than one period ({period:.2} s)",
            t1 - t0
        ));
    }
    Ok(k0)
}

/// The point of one segment, `settle` seconds after its start; Err is the reason it has none.
fn read_point(
    seg: &Segment,
    settle: f64,
    opts: &PitchSineOptions,
) -> Result<(FreqPoint, SineReading, DataRef), String> {
    let t = seg.log.time();
    let e = seg.range.1;
    let [t0, t1] = seg.span();
    let period = 2.0 * std::f64::consts::PI / seg.w;
    let k0 = settled(seg, settle, period)?;
    let left = t1 - t[k0];
    let (ts, rs, ys) = (&t[k0..e], &seg.reference[k0..e], &seg.response[k0..e]);
    let (Some(fr), Some(fy)) = (fit_sine(ts, rs, seg.w), fit_sine(ts, ys, seg.w)) else {
        return Err("the sine fit failed".into());
    };
    if !(fr.amplitude > 0.0 && fy.amplitude > 0.0) {
        return Err("a sine fit gave a zero amplitude".into());
    }
    // Both fits are of samples: their ratio is the held input's discrete-time response at
    // e^(jω·dt), which the fit compares it with (no sinc or half-sample corrections).
    let lag = fy.phase - fr.phase;
    let pi = std::f64::consts::PI;
    let phase = (lag + pi).rem_euclid(2.0 * pi) - pi;
    let n = e - k0;
    let ratio_std = fy.rms_residual * (2.0 / n as f64).sqrt() / fr.amplitude;
    let point = FreqPoint {
        w: seg.w,
        ref_amp: fr.amplitude,
        meas_amp: fy.amplitude,
        phase: Some(phase),
        sample_time: Some(seg.log.sample_time()),
    };
    let reading = SineReading {
        file: seg.log.name().into(),
        segment: seg.index,
        w: seg.w,
        span: [t0, t1],
        settle_s: settle,
        window: [t[k0], t1],
        samples: n,
        periods: left / period,
        ref_amp: fr.amplitude,
        meas_amp: fy.amplitude,
        phase,
        rms_residual: fy.rms_residual,
        ratio_std,
    };
    let data = DataRef {
        name: seg.log.name().into(),
        input: InputSignal::Column(opts.input.clone()),
        output: opts.output.clone(),
        window: [t[k0], t1],
        samples: n,
        held_samples: 0,
    };
    Ok((point, reading, data))
}
