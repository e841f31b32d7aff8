//! Finding the height steps of a whole flight: every change of the reference is a candidate,
//! kept or rejected with its reason, and the fit uses the longest clean one (or all of them).
//!
//! A whole flight holds more than the closed-loop step the lab wants: the drone on the ground,
//! the take-off (a step from the ground, the drone's own manoeuvre), the landing (a step to 0,
//! the speed reference saturated and the motors cut near the ground). A candidate is rejected
//! when it is
//! - a step from or to the ground (either reference level, or the measured height before the
//!   step, near 0: motors off or not yet in the air);
//! - too close to the start of the log or to the step before it (no rest before it);
//! - cut short: under 3 s (or 40 samples) of closed-loop data after it, or the response has not
//!   reached 80 % of the step by the end of its window (the next step, the end of the log, or a
//!   landing the reference does not show);
//! - too small against the noise: |Δh| under 10 σ of the altimeter (σ from the scatter of the
//!   measured height in the rest before the step);
//! - saturated (kp·|Δh| over the speed limit, or the logged speed reference reaching it) while
//!   an unsaturated step exists. When only saturated steps remain they are kept, and the fit
//!   carries a warning.

use serde::{Deserialize, Serialize};

/// Which of the clean steps to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SegmentChoice {
    /// The longest clean step.
    #[default]
    Longest,
    /// All clean steps jointly (one m, kd and delay; a rest level each).
    All,
}

impl std::str::FromStr for SegmentChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "longest" => Ok(Self::Longest),
            "all" => Ok(Self::All),
            _ => Err(format!("expected longest or all, got {s:?}")),
        }
    }
}

/// One candidate step of a log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// The log it belongs to.
    pub log: String,
    pub step_time_s: f64,
    /// Reference levels before and after the step, m.
    pub from_m: f64,
    pub to_m: f64,
    /// The window a fit of this step uses, s.
    pub window: [f64; 2],
    pub saturated: bool,
    /// Usable for a fit.
    pub kept: bool,
    /// Fitted (the longest kept one, or every kept one).
    pub used: bool,
    pub reason: String,
}

/// What the finder needs of a log.
pub struct StepData<'a> {
    pub log: &'a str,
    pub time: &'a [f64],
    pub reference: &'a [f64],
    pub height: &'a [f64],
    /// 1 where the height is a fresh measurement, 0 where the log repeats it.
    pub fresh: &'a [bool],
    pub kp: f64,
    pub vz_max: f64,
    /// A logged speed reference, when there is one.
    pub vz_ref: Option<&'a [f64]>,
}

/// Reference levels this close to 0 (m) are the ground.
const GROUND_M: f64 = 0.05;
/// Rest wanted before a step, s.
pub const REST_S: f64 = 1.0;
/// The window starts this long before the step (the lab's habit), s.
const LEAD_S: f64 = 0.2;
const MIN_AFTER_S: f64 = 3.0;
const MIN_AFTER_SAMPLES: usize = 40;
const MIN_SNR: f64 = 10.0;

/// Every change of the reference as a candidate, with kept/rejected and why, and the chosen
/// ones marked `used`.
pub fn find_segments(d: &StepData, choice: SegmentChoice) -> Vec<Segment> {
    let changes: Vec<usize> = (1..d.time.len())
        .filter(|&k| d.reference[k] != d.reference[k - 1])
        .collect();
    let mut out: Vec<Segment> = (0..changes.len())
        .map(|i| judge(&look_at(d, &changes, i)))
        .collect();
    prefer_unsaturated(d, &mut out);
    mark_used(&mut out, choice);
    out
}

/// What the log shows around one reference step: the step, where its data ends, and the
/// measured height before and after it.
struct StepFacts {
    segment: Segment,
    /// The step's number in the log (0 for the first) and whether another follows.
    index: usize,
    has_next: bool,
    rest_start: f64,
    cut_by_landing: bool,
    /// Median and noise of the fresh height samples in the rest before the step.
    rest_h: Option<f64>,
    sigma: Option<f64>,
    /// Samples from the step to the end of its data.
    after: usize,
    /// Whether the last second reaches 80 % of the step.
    reached: bool,
    /// Every height sample (held ones too) of the rest before and of the last second.
    rest_all: Vec<f64>,
    last_all: Vec<f64>,
}

/// Where step `k0`'s data ends: before the next step, or 0.5 s before a landing the reference
/// does not show (the height falls well below the new level after reaching half the step).
fn step_end(d: &StepData, k0: usize, next: f64) -> (f64, bool) {
    let (t, r, h) = (d.time, d.reference, d.height);
    let (from, to) = (r[k0 - 1], r[k0]);
    let size = to - from;
    let half_way = (k0..t.len()).find(|&k| (h[k] - from) * size.signum() >= 0.5 * size.abs());
    if let Some(kr) = half_way {
        let fall = 0.6 * size.abs() + 0.05;
        if let Some(kl) = (kr..t.len()).find(|&k| h[k] < to - fall && t[k] < next) {
            return (t[kl] - 0.5, true);
        }
    }
    (next, false)
}

/// The facts of step `i` of `changes` (the sample indices where the reference changes).
fn look_at(d: &StepData, changes: &[usize], i: usize) -> StepFacts {
    let (t, r, h) = (d.time, d.reference, d.height);
    let n = t.len();
    let k0 = changes[i];
    let ts = t[k0];
    let (from, to) = (r[k0 - 1], r[k0]);
    let rest_start = if i == 0 { t[0] } else { t[changes[i - 1]] };
    let next = changes.get(i + 1).map_or(t[n - 1], |&k| t[k] - 1e-9);
    let (end, cut_by_landing) = step_end(d, k0, next);
    let in_rest = |k: usize| t[k] >= (ts - 3.0).max(rest_start);
    let in_last = |k: usize| t[k] <= end && t[k] >= end - 1.0;
    let rest: Vec<f64> = (0..k0)
        .filter(|&k| in_rest(k) && d.fresh[k])
        .map(|k| h[k])
        .collect();
    let last: Vec<f64> = (k0..n)
        .filter(|&k| in_last(k) && d.fresh[k])
        .map(|k| h[k])
        .collect();
    StepFacts {
        segment: Segment {
            log: d.log.into(),
            step_time_s: ts,
            from_m: from,
            to_m: to,
            window: [ts - LEAD_S, end],
            saturated: saturates(d, k0, end, to - from),
            kept: false,
            used: false,
            reason: String::new(),
        },
        index: i,
        has_next: i + 1 < changes.len(),
        rest_start,
        cut_by_landing,
        rest_h: median(rest.clone()),
        sigma: noise_sigma(&rest),
        after: (k0..n).filter(|&k| t[k] <= end).count(),
        reached: last.is_empty() || ((mean(&last) - from) / (to - from)) >= 0.8,
        // Every sample counts for the ground test: a flat 0 repeats, so the log marks it held.
        rest_all: (0..k0).filter(|&k| in_rest(k)).map(|k| h[k]).collect(),
        last_all: (k0..n).filter(|&k| in_last(k)).map(|k| h[k]).collect(),
    }
}

/// Keeps the step or rejects it, with the reason, by the rules of the module docs.
fn judge(f: &StepFacts) -> Segment {
    let mut seg = f.segment.clone();
    let (ts, end) = (seg.step_time_s, seg.window[1]);
    let (from, to) = (seg.from_m, seg.to_m);
    let size = to - from;
    // On the ground the altimeter reads a flat 0 (below its range): a level near 0 is the
    // ground only where the measured height there is flat at 0 too, so a log of deviations
    // (a step from 0 while flying) is not mistaken for a take-off.
    let grounded = |v: &[f64]| {
        !v.is_empty()
            && median(v.to_vec()).is_some_and(|m| m.abs() < 2.0 * GROUND_M)
            && spread(v) < 1e-3
    };
    let cut = cut_what(f.cut_by_landing, f.has_next);
    seg.reason = if from.abs() < GROUND_M && grounded(&f.rest_all) {
        "a step from the ground (take-off): not a closed-loop response".into()
    } else if to.abs() < GROUND_M && grounded(&f.last_all) {
        "a step to the ground (landing): speed saturated, motors cut near the ground".into()
    } else if grounded(&f.rest_all) {
        format!(
            "the measured height before the step is a flat {:.3} m: the drone is on the ground (motors off)",
            f.rest_h.unwrap_or(0.0)
        )
    } else if ts - f.rest_start < REST_S {
        let before = match f.index {
            0 => "start of the log",
            _ => "previous step",
        };
        format!(
            "{:.2} s after the {before}: no rest before the step",
            ts - f.rest_start
        )
    } else if end - ts < MIN_AFTER_S || f.after < MIN_AFTER_SAMPLES {
        format!(
            "cut short by {cut}: {:.2} s ({} samples) after the step, {MIN_AFTER_S} s and {MIN_AFTER_SAMPLES} samples needed",
            end - ts,
            f.after
        )
    } else if !f.reached {
        format!("cut short by {cut}: the response has not reached 80 % of the step by {end:.2} s")
    } else if f.sigma.is_some_and(|s| size.abs() < MIN_SNR * s) {
        format!(
            "a step of {:.4} m is under {MIN_SNR} times the altimeter noise (sigma {:.4} m)",
            size.abs(),
            f.sigma.unwrap_or(0.0)
        )
    } else {
        seg.kept = true;
        let landing = match f.cut_by_landing {
            true => " (ends 0.5 s before the landing)",
            false => "",
        };
        format!(
            "clean step of {size:+.3} m with {:.1} s of closed-loop data{landing}",
            end - ts
        )
    };
    seg
}

/// Saturated steps give way to unsaturated ones.
fn prefer_unsaturated(d: &StepData, out: &mut [Segment]) {
    if !out.iter().any(|s| s.kept && !s.saturated) {
        return;
    }
    for s in out.iter_mut().filter(|s| s.kept && s.saturated) {
        s.kept = false;
        s.reason = format!(
            "the speed reference saturates (kp*|dh| = {:.2} m/s against {} m/s) and an unsaturated step exists",
            d.kp * (s.to_m - s.from_m).abs(),
            d.vz_max
        );
    }
}

/// Marks the kept steps the fit uses: all of them, or the longest.
fn mark_used(out: &mut [Segment], choice: SegmentChoice) {
    match choice {
        SegmentChoice::All => out
            .iter_mut()
            .filter(|s| s.kept)
            .for_each(|s| s.used = true),
        SegmentChoice::Longest => {
            let best = (0..out.len())
                .filter(|&i| out[i].kept)
                .max_by(|&a, &b| duration(&out[a]).total_cmp(&duration(&out[b])));
            if let Some(b) = best {
                out[b].used = true;
            }
        }
    }
    for s in out.iter_mut().filter(|s| s.kept) {
        if s.used {
            s.reason.push_str("; used");
        } else {
            s.reason.push_str("; not used: a longer clean step exists");
        }
    }
}

fn duration(s: &Segment) -> f64 {
    s.window[1] - s.window[0]
}

fn cut_what(landing: bool, has_next: bool) -> &'static str {
    match (landing, has_next) {
        (true, _) => "a landing",
        (false, true) => "the next step",
        (false, false) => "the end of the log",
    }
}

/// Whether the speed reference passes its limit in the window: the logged one where there is
/// one, else kp·(h_ref − h) on the measured height.
fn saturates(d: &StepData, k0: usize, end: f64, size: f64) -> bool {
    if d.kp * size.abs() > d.vz_max {
        return true;
    }
    let ks = (k0..d.time.len()).take_while(|&k| d.time[k] <= end);
    match d.vz_ref {
        Some(v) => ks
            .into_iter()
            .any(|k| v[k].abs() >= d.vz_max * (1.0 - 1e-9)),
        None => false,
    }
}

/// Largest deviation from the median.
fn spread(v: &[f64]) -> f64 {
    let m = median(v.to_vec()).unwrap_or(0.0);
    v.iter().fold(0.0, |a, x| a.max((x - m).abs()))
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    // The element a sort would put in the middle, found without sorting.
    let mid = v.len() / 2;
    Some(*v.select_nth_unstable_by(mid, f64::total_cmp).1)
}

/// The altimeter noise from the scatter of successive fresh samples at rest: a robust σ
/// (1.4826·MAD of the differences, over √2).
pub fn noise_sigma(h: &[f64]) -> Option<f64> {
    if h.len() < 6 {
        return None;
    }
    let d: Vec<f64> = h.windows(2).map(|w| w[1] - w[0]).collect();
    let m = median(d.clone())?;
    let mad = median(d.iter().map(|x| (x - m).abs()).collect())?;
    Some(1.4826 * mad / std::f64::consts::SQRT_2)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data<'a>(t: &'a [f64], r: &'a [f64], h: &'a [f64], fresh: &'a [bool]) -> StepData<'a> {
        StepData {
            log: "x",
            time: t,
            reference: r,
            height: h,
            fresh,
            kp: 1.0,
            vz_max: 1.0,
            vz_ref: None,
        }
    }

    #[test]
    fn take_off_and_landing_are_rejected_and_the_mid_flight_step_is_used() {
        // An ideal first-order follower of the reference stands in for the loop.
        let t: Vec<f64> = (0..800).map(|k| k as f64 * 0.05).collect();
        let r: Vec<f64> = t
            .iter()
            .map(|&t| match t {
                t if t < 2.0 => 0.0,
                t if t < 15.0 => 1.0,
                t if t < 32.0 => 1.5,
                _ => 0.0,
            })
            .collect();
        let mut h = vec![0.0; t.len()];
        for k in 1..t.len() {
            h[k] = h[k - 1] + 0.1 * (r[k - 1] - h[k - 1]);
        }
        let fresh = vec![true; t.len()];
        let segs = find_segments(&data(&t, &r, &h, &fresh), SegmentChoice::Longest);
        assert_eq!(segs.len(), 3);
        assert!(!segs[0].kept && segs[0].reason.contains("from the ground"));
        assert!(segs[1].kept && segs[1].used, "{:?}", segs[1]);
        assert!(!segs[2].kept && segs[2].reason.contains("to the ground"));
        assert!((segs[1].window[0] - 14.8).abs() < 1e-9);
        assert!(segs[1].window[1] < 32.0);
    }

    #[test]
    fn the_noise_estimate_is_robust_to_a_slow_drift() {
        let mut rng = crate::synth::Rng::new(3);
        let h: Vec<f64> = (0..400)
            .map(|k| 1.0 + 1e-4 * k as f64 + 0.005 * rng.normal())
            .collect();
        let s = noise_sigma(&h).expect("enough samples");
        // 400 samples: the MAD estimate's relative spread is about 1.7/sqrt(400) ≈ 8 %.
        assert!((s - 0.005).abs() < 0.0015, "{s}");
    }
}
