//! "Nice" axis ticks: linear steps of 1, 2 or 5 times a power of ten, and decades on log axes,
//! with labels that show exactly as many decimals as the step needs.

/// An axis range rounded out to whole ticks, its tick positions and their labels.
#[derive(Debug, Clone, PartialEq)]
pub struct Ticks {
    pub lo: f64,
    pub hi: f64,
    /// Labelled ticks, with grid lines.
    pub major: Vec<f64>,
    /// Unlabelled grid lines (the 2..9 of each decade on a log axis).
    pub minor: Vec<f64>,
    pub labels: Vec<String>,
}

/// The 1-2-5 step that cuts `span` into about `target` intervals.
pub fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span.abs() / target.max(1) as f64;
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let magnitude = 10f64.powf(raw.log10().floor());
    let fraction = raw / magnitude;
    let nice = if fraction <= 1.0 {
        1.0
    } else if fraction <= 2.0 {
        2.0
    } else if fraction <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * magnitude
}

/// Ticks for data in `[lo, hi]`: the range grows to the enclosing multiples of the step.
pub fn linear(lo: f64, hi: f64, target: usize) -> Ticks {
    let (lo, hi) = widen(lo, hi);
    let step = nice_step(hi - lo, target);
    let (first, last) = ((lo / step).floor() as i64, (hi / step).ceil() as i64);
    let major: Vec<f64> = (first..=last)
        .map(|k| clean(k as f64 * step, step))
        .collect();
    let labels = major.iter().map(|&v| format_tick(v, step)).collect();
    Ticks {
        lo: first as f64 * step,
        hi: last as f64 * step,
        major,
        minor: Vec::new(),
        labels,
    }
}

/// Ticks inside `[lo, hi]`, which stays the axis range (data padded by the caller, as
/// matplotlib does, so an axis starting at t = 0 s does not begin at −5 s).
pub fn linear_within(lo: f64, hi: f64, target: usize) -> Ticks {
    let (lo, hi) = widen(lo, hi);
    let mut target = target.max(2);
    let mut step = nice_step(hi - lo, target);
    // A short range can fall between two ticks of the first step: refine until two fit.
    while (hi / step).floor() - (lo / step).ceil() < 1.0 && target < 64 {
        target *= 2;
        step = nice_step(hi - lo, target);
    }
    let (first, last) = ((lo / step).ceil() as i64, (hi / step).floor() as i64);
    let major: Vec<f64> = (first..=last)
        .map(|k| clean(k as f64 * step, step))
        .collect();
    let labels = major.iter().map(|&v| format_tick(v, step)).collect();
    Ticks {
        lo,
        hi,
        major,
        minor: Vec::new(),
        labels,
    }
}

/// A degenerate or inverted range made into one that can be drawn.
fn widen(lo: f64, hi: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo.min(hi), lo.max(hi))
    } else {
        (0.0, 1.0)
    };
    if hi - lo > 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
        return (lo, hi);
    }
    let pad = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
    (lo - pad, hi + pad)
}

/// Snaps float noise (0.30000000000000004, -0.0) to the step's grid.
fn clean(v: f64, step: f64) -> f64 {
    if v.abs() < step * 1e-9 {
        0.0
    } else {
        v
    }
}

/// Decades enclosing `[lo, hi]` (both > 0); every decade is labelled unless there are more
/// than ten, then every other one.
pub fn log(lo: f64, hi: f64) -> Ticks {
    let (lo, hi) = if lo > 0.0 && hi > 0.0 && lo.is_finite() && hi.is_finite() {
        (lo.min(hi), lo.max(hi))
    } else {
        (0.1, 10.0)
    };
    let first = lo.log10().floor() as i32;
    let last = (hi.log10().ceil() as i32).max(first + 1);
    let every = if last - first > 10 { 2 } else { 1 };
    let major: Vec<f64> = (first..=last)
        .filter(|k| (k - first) % every == 0)
        .map(|k| 10f64.powi(k))
        .collect();
    let minor = (first..last)
        .flat_map(|k| (2..10).map(move |m| m as f64 * 10f64.powi(k)))
        .collect();
    let labels = major.iter().map(|&v| format_decade(v)).collect();
    Ticks {
        lo: 10f64.powi(first),
        hi: 10f64.powi(last),
        major,
        minor,
        labels,
    }
}

/// Log ticks inside `[lo, hi]`, which stays the axis range: the decades in it, and 2 and 5
/// times each decade as well when fewer than three decades fit.
pub fn log_within(lo: f64, hi: f64) -> Ticks {
    let (lo, hi) = if lo > 0.0 && hi > lo && hi.is_finite() {
        (lo, hi)
    } else {
        return log(lo, hi);
    };
    let (first, last) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let inside = |v: &f64| *v >= lo * (1.0 - 1e-12) && *v <= hi * (1.0 + 1e-12);
    let decade = |m: f64| (first..=last).map(move |k| m * 10f64.powi(k));
    let mut major: Vec<f64> = decade(1.0).filter(inside).collect();
    if major.len() < 3 {
        major = decade(1.0)
            .chain(decade(2.0))
            .chain(decade(5.0))
            .filter(inside)
            .collect();
        major.sort_by(f64::total_cmp);
    }
    let minor = (2..10)
        .flat_map(|m| decade(m as f64))
        .filter(|v| inside(v) && !major.contains(v))
        .collect();
    let labels = major.iter().map(|&v| format_log_tick(v)).collect();
    Ticks {
        lo,
        hi,
        major,
        minor,
        labels,
    }
}

/// 0.2, 5, 20, 1e5: a log tick with as many decimals as its decade needs.
fn format_log_tick(v: f64) -> String {
    let k = v.log10().floor() as i32;
    if (-3..=4).contains(&k) {
        format!("{:.*}", (-k).max(0) as usize, v)
    } else {
        format!("{}e{k}", (v / 10f64.powi(k)).round())
    }
}

/// A tick value with the decimals its step needs; very large or small values in e-notation.
pub fn format_tick(v: f64, step: f64) -> String {
    let decimals = (-step.log10()).ceil().max(0.0) as usize;
    if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-3) {
        return trim_exponent(format!("{v:e}"));
    }
    format!("{v:.decimals$}")
}

/// 10^k as 0.01, 0.1, 1, 10, ... within 1e-3..1e4, else 1e5.
fn format_decade(v: f64) -> String {
    let k = v.log10().round() as i32;
    if (-3..=4).contains(&k) {
        format!("{:.*}", (-k).max(0) as usize, v)
    } else {
        format!("1e{k}")
    }
}

/// `1.5e-7` stays; Rust's `1e5` is already short; this removes nothing else.
fn trim_exponent(s: String) -> String {
    s.replace("e+", "e")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_are_one_two_or_five_times_a_power_of_ten() {
        assert_eq!(nice_step(1.0, 5), 0.2);
        assert_eq!(nice_step(10.0, 5), 2.0);
        assert_eq!(nice_step(24.96, 6), 5.0);
        assert_eq!(nice_step(0.07, 7), 0.01);
        assert!((nice_step(3e-4, 3) - 1e-4).abs() < 1e-18);
    }

    #[test]
    fn linear_ticks_enclose_the_data_on_whole_steps() {
        let t = linear(0.013, 0.98, 5);
        assert_eq!(t.labels, ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        assert_eq!((t.lo, t.hi), (0.0, 1.0));
        let t = linear(-3.1, 0.4, 6);
        assert_eq!(t.labels, ["-4", "-3", "-2", "-1", "0", "1"]);
    }

    #[test]
    fn ticks_within_keep_the_range_and_stay_inside_it() {
        let t = linear_within(-0.78, 26.78, 6);
        assert_eq!(t.labels, ["0", "5", "10", "15", "20", "25"]);
        assert_eq!((t.lo, t.hi), (-0.78, 26.78));
        let t = linear_within(0.31, 0.39, 5);
        assert!(
            t.major.len() >= 2 && t.major.iter().all(|v| (0.31..=0.39).contains(v)),
            "{t:?}"
        );
    }

    #[test]
    fn float_noise_does_not_reach_the_labels() {
        let t = linear(0.0, 0.3, 3);
        assert!(t.labels.iter().all(|l| l.len() <= 4), "{:?}", t.labels);
        assert!(t.major.iter().all(|v| !(v.is_sign_negative() && *v == 0.0)));
    }

    #[test]
    fn a_flat_or_inverted_range_still_gives_ticks() {
        let t = linear(1.0, 1.0, 5);
        assert!(t.lo < 1.0 && t.hi > 1.0 && t.major.len() >= 2);
        let t = linear(0.0, 0.0, 5);
        assert!(t.lo < 0.0 && t.hi > 0.0);
        let t = linear(5.0, 1.0, 4);
        assert_eq!((t.lo, t.hi), (1.0, 5.0));
        let t = linear(f64::NAN, 2.0, 4);
        assert_eq!((t.lo, t.hi), (0.0, 1.0));
    }

    #[test]
    fn log_ticks_are_labelled_decades_with_minor_lines_between() {
        let t = log(0.013, 97.0);
        assert_eq!(t.labels, ["0.01", "0.1", "1", "10", "100"]);
        assert_eq!(t.minor.len(), 4 * 8);
        assert_eq!((t.lo, t.hi), (0.01, 100.0));
        assert_eq!(log(2.0, 3.0).labels, ["1", "10"]);
        assert_eq!(log(1e-7, 1e6).labels.len(), 7);
    }

    #[test]
    fn log_ticks_within_keep_the_range_and_add_twos_and_fives_when_short() {
        let t = log_within(0.58, 17.0);
        assert_eq!(t.labels, ["1", "2", "5", "10"]);
        assert_eq!((t.lo, t.hi), (0.58, 17.0));
        let t = log_within(0.012, 250.0);
        assert_eq!(t.labels, ["0.1", "1", "10", "100"]);
        assert!(t.minor.iter().all(|v| (0.012..=250.0).contains(v)));
    }

    #[test]
    fn extreme_values_use_e_notation() {
        assert_eq!(format_tick(200000.0, 100000.0), "2e5");
        assert_eq!(format_tick(0.0002, 0.0001), "2e-4");
        assert_eq!(format_tick(1500.0, 500.0), "1500");
        assert_eq!(format_decade(1e6), "1e6");
    }
}
