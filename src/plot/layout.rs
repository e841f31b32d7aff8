//! Laying out a [`Plot`]: axis ranges and ticks, margins that fit the tick labels, legend
//! rows under the title, and the map from data to pixels.

use super::ticks::{self, Ticks};
use super::{Axis, Plot, Scale, Style, PALETTE};

pub const TITLE_SIZE: f64 = 15.0;
pub const LABEL_SIZE: f64 = 12.5;
pub const TICK_SIZE: f64 = 11.0;
pub const LEGEND_SIZE: f64 = 12.0;
pub const LEGEND_ROW: f64 = 18.0;
pub const SWATCH: f64 = 22.0;
/// Average advance of a sans-serif glyph as a fraction of its size, to size margins.
pub const CHAR_WIDTH: f64 = 0.58;
pub const DASH: &str = "6 4";
pub const BAND_FILL: &str = "#FFF3C4";

pub fn text_width(text: &str, size: f64) -> f64 {
    text.chars().count() as f64 * size * CHAR_WIDTH
}

/// Data coordinates to pixels along one axis.
pub struct Map {
    pub scale: Scale,
    pub lo: f64,
    pub hi: f64,
    pub a: f64,
    pub b: f64,
}

impl Map {
    pub fn at(&self, v: f64) -> Option<f64> {
        let (t, lo, hi) = match self.scale {
            Scale::Linear => (v, self.lo, self.hi),
            Scale::Log if v > 0.0 => (v.log10(), self.lo.log10(), self.hi.log10()),
            Scale::Log => return None,
        };
        let p = self.a + (t - lo) / (hi - lo) * (self.b - self.a);
        // Far-off points are clipped anyway; bounding them keeps the SVG numbers sane.
        p.is_finite().then(|| p.clamp(-1e5, 1e5))
    }
}

/// The range of the values drawn along one axis, when there are any.
pub fn data_range(plot: &Plot, along_x: bool) -> Option<(f64, f64)> {
    let axis = if along_x { &plot.x } else { &plot.y };
    let usable = |v: &f64| v.is_finite() && (axis.scale == Scale::Linear || *v > 0.0);
    let mut values: Vec<f64> = plot
        .series
        .iter()
        .flat_map(|s| if along_x { &s.x } else { &s.y })
        .copied()
        .filter(usable)
        .collect();
    for a in &plot.areas {
        let v: Box<dyn Iterator<Item = &f64>> = if along_x {
            Box::new(a.x.iter())
        } else {
            Box::new(a.lower.iter().chain(&a.upper))
        };
        values.extend(v.copied().filter(usable));
    }
    if along_x {
        values.extend(plot.bands.iter().flat_map(|b| b.x).filter(usable));
    }
    if axis.include_zero && axis.scale == Scale::Linear {
        values.push(0.0);
    }
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lo <= hi).then_some((lo, hi))
}

/// Ticks of an axis: its fixed limits, or the data padded by 3 % and rounded out.
pub fn axis_ticks(axis: &Axis, range: Option<(f64, f64)>, target: usize) -> Ticks {
    if let Some([lo, hi]) = axis.limits {
        let mut t = if axis.scale == Scale::Log {
            ticks::log(lo, hi)
        } else {
            ticks::linear(lo, hi, target)
        };
        let inside = |v: &f64| *v >= lo.min(hi) * (1.0 - 1e-9) && *v <= lo.max(hi) * (1.0 + 1e-9);
        let keep: Vec<bool> = t.major.iter().map(inside).collect();
        t.labels = t
            .labels
            .into_iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(l, _)| l)
            .collect();
        t.major.retain(inside);
        t.minor.retain(inside);
        (t.lo, t.hi) = (lo.min(hi), lo.max(hi));
        return t;
    }
    match (axis.scale, range) {
        (Scale::Log, Some((lo, hi))) => ticks::log_within(lo / 1.1, hi * 1.1),
        (Scale::Log, None) => ticks::log(0.1, 10.0),
        (Scale::Linear, Some((lo, hi))) => {
            let pad = 0.04 * (hi - lo);
            ticks::linear_within(lo - pad, hi + pad, target)
        }
        (Scale::Linear, None) => ticks::linear(0.0, 1.0, target),
    }
}

/// What the legend lists: a name and how its swatch looks.
pub struct Entry {
    pub name: String,
    pub style: Option<Style>,
    pub color: &'static str,
}

pub fn series_color(plot: &Plot, index: usize) -> &'static str {
    plot.series[index]
        .color
        .unwrap_or(PALETTE[index % PALETTE.len()])
}

pub fn legend_entries(plot: &Plot) -> Vec<Entry> {
    let mut out: Vec<Entry> = Vec::new();
    for band in &plot.bands {
        if !out.iter().any(|e| e.style.is_none() && e.name == band.name) {
            out.push(Entry {
                name: band.name.clone(),
                style: None,
                color: BAND_FILL,
            });
        }
    }
    for a in &plot.areas {
        if !out.iter().any(|e| e.style.is_none() && e.name == a.name) {
            out.push(Entry {
                name: a.name.clone(),
                style: None,
                color: a.color,
            });
        }
    }
    for (i, s) in plot
        .series
        .iter()
        .enumerate()
        .filter(|(_, s)| s.in_legend && !s.name.is_empty())
    {
        // A long name (a user's model name) gets at most half the width of a small plot.
        out.push(Entry {
            name: fit_text(&s.name, LEGEND_SIZE, 300.0),
            style: Some(s.style),
            color: series_color(plot, i),
        });
    }
    out
}

/// Positions of the legend entries in rows under the title, and the number of rows.
pub fn legend_layout(entries: &[Entry], left: f64, right: f64) -> (Vec<[f64; 2]>, usize) {
    let (mut x, mut row, mut at) = (left, 0usize, Vec::with_capacity(entries.len()));
    for e in entries {
        let w = SWATCH + 6.0 + text_width(&e.name, LEGEND_SIZE) + 18.0;
        if x > left && x + w > right {
            (x, row) = (left, row + 1);
        }
        at.push([x, row as f64]);
        x += w;
    }
    (at, if entries.is_empty() { 0 } else { row + 1 })
}

/// The plot area in pixels: left, top, right, bottom.
pub struct Frame {
    pub left: f64,
    pub top: f64,
    pub right: f64,
    pub bottom: f64,
}

/// Everything the drawing needs to know about where things go.
pub struct Layout {
    pub xt: Ticks,
    pub yt: Ticks,
    pub frame: Frame,
    pub xm: Map,
    pub ym: Map,
    pub entries: Vec<Entry>,
    pub legend_at: Vec<[f64; 2]>,
    pub legend_top: f64,
}

/// Ticks first (the y labels set the left margin), then the legend rows (they set the top).
pub fn layout(plot: &Plot) -> Layout {
    let x_target = ((plot.width - 120.0) / 85.0).round().max(2.0) as usize;
    let y_target = ((plot.height - 110.0) / 45.0).round().max(2.0) as usize;
    let xt = axis_ticks(&plot.x, data_range(plot, true), x_target);
    let yt = axis_ticks(&plot.y, data_range(plot, false), y_target);
    let widest = yt
        .labels
        .iter()
        .map(|l| text_width(l, TICK_SIZE))
        .fold(0.0, f64::max);
    let left = 10.0 + LABEL_SIZE + 10.0 + widest + 8.0;
    let entries = legend_entries(plot);
    let (legend_at, rows) = legend_layout(&entries, left, plot.width - 12.0);
    let legend_top = 12.0 + TITLE_SIZE + 8.0;
    let top = legend_top + rows as f64 * LEGEND_ROW + 8.0;
    let bottom = plot.height - (14.0 + LABEL_SIZE + TICK_SIZE + 12.0);
    let frame = Frame {
        left,
        top,
        right: plot.width - 18.0,
        bottom,
    };
    let xm = Map {
        scale: plot.x.scale,
        lo: xt.lo,
        hi: xt.hi,
        a: frame.left,
        b: frame.right,
    };
    let ym = Map {
        scale: plot.y.scale,
        lo: yt.lo,
        hi: yt.hi,
        a: frame.bottom,
        b: frame.top,
    };
    Layout {
        xt,
        yt,
        frame,
        xm,
        ym,
        entries,
        legend_at,
        legend_top,
    }
}

/// `text` cut with an ellipsis to fit `max_px` at `size` (long log names in titles).
pub fn fit_text(text: &str, size: f64, max_px: f64) -> String {
    if text_width(text, size) <= max_px {
        return text.to_string();
    }
    let keep = ((max_px / (size * CHAR_WIDTH)).floor() as usize).saturating_sub(1);
    let mut out: String = text.chars().take(keep).collect();
    out.push('…');
    out
}
