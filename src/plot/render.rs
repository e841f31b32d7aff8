//! Laying out and drawing a [`Plot`]: ranges and ticks, margins that fit the labels, the grid,
//! the data clipped to the frame, the axes, the title and a legend that never covers data.

use super::svg::{escape, px, Svg, Writer};
use super::ticks::{self, Ticks};
use super::{Axis, Marker, Plot, Scale, Style, MEASURED, PALETTE};

const TITLE_SIZE: f64 = 15.0;
const LABEL_SIZE: f64 = 12.5;
const TICK_SIZE: f64 = 11.0;
const LEGEND_SIZE: f64 = 12.0;
const LEGEND_ROW: f64 = 18.0;
const SWATCH: f64 = 22.0;
/// Average advance of a sans-serif glyph as a fraction of its size, to size margins.
const CHAR_WIDTH: f64 = 0.58;
const DASH: &str = "6 4";
const BAND_FILL: &str = "#FFF3C4";

fn text_width(text: &str, size: f64) -> f64 {
    text.chars().count() as f64 * size * CHAR_WIDTH
}

/// Data coordinates to pixels along one axis.
struct Map {
    scale: Scale,
    lo: f64,
    hi: f64,
    a: f64,
    b: f64,
}

impl Map {
    fn at(&self, v: f64) -> Option<f64> {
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
fn data_range(plot: &Plot, along_x: bool) -> Option<(f64, f64)> {
    let axis = if along_x { &plot.x } else { &plot.y };
    let usable = |v: &f64| v.is_finite() && (axis.scale == Scale::Linear || *v > 0.0);
    let mut values: Vec<f64> = plot
        .series
        .iter()
        .flat_map(|s| if along_x { &s.x } else { &s.y })
        .copied()
        .filter(usable)
        .collect();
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
fn axis_ticks(axis: &Axis, range: Option<(f64, f64)>, target: usize) -> Ticks {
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
struct Entry {
    name: String,
    style: Option<Style>,
    color: &'static str,
}

fn series_color(plot: &Plot, index: usize) -> &'static str {
    plot.series[index]
        .color
        .unwrap_or(PALETTE[index % PALETTE.len()])
}

fn legend_entries(plot: &Plot) -> Vec<Entry> {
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
    for (i, s) in plot
        .series
        .iter()
        .enumerate()
        .filter(|(_, s)| s.in_legend && !s.name.is_empty())
    {
        out.push(Entry {
            name: s.name.clone(),
            style: Some(s.style),
            color: series_color(plot, i),
        });
    }
    out
}

/// Positions of the legend entries in rows under the title, and the number of rows.
fn legend_layout(entries: &[Entry], left: f64, right: f64) -> (Vec<[f64; 2]>, usize) {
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
struct Frame {
    left: f64,
    top: f64,
    right: f64,
    bottom: f64,
}

pub fn render(plot: &Plot) -> Svg {
    let xt = axis_ticks(
        &plot.x,
        data_range(plot, true),
        ((plot.width - 120.0) / 85.0).round().max(2.0) as usize,
    );
    let yt = axis_ticks(
        &plot.y,
        data_range(plot, false),
        ((plot.height - 110.0) / 45.0).round().max(2.0) as usize,
    );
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
    let frame = Frame {
        left,
        top,
        right: plot.width - 18.0,
        bottom: plot.height - (14.0 + LABEL_SIZE + TICK_SIZE + 12.0),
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
    let mut w = Writer::new(plot.width, plot.height, &plot.id, &plot.title);
    w.rect(0.0, 0.0, plot.width, plot.height, "#ffffff", "none");
    draw_bands(&mut w, plot, &xm, &frame);
    draw_grid(&mut w, &xt, &yt, &xm, &ym, &frame);
    if plot.origin_lines {
        draw_origin(&mut w, &xm, &ym, &frame);
    }
    draw_series(&mut w, plot, &xm, &ym, &frame);
    draw_axes(&mut w, plot, &xt, &yt, &xm, &ym, &frame);
    w.text(
        [plot.width / 2.0, 12.0 + TITLE_SIZE * 0.8],
        &plot.title,
        TITLE_SIZE,
        "middle",
        None,
    );
    draw_legend(&mut w, &entries, &legend_at, legend_top);
    w.finish()
}

fn draw_bands(w: &mut Writer, plot: &Plot, xm: &Map, f: &Frame) {
    for band in &plot.bands {
        let (Some(a), Some(b)) = (xm.at(band.x[0]), xm.at(band.x[1])) else {
            continue;
        };
        let (a, b) = (a.clamp(f.left, f.right), b.clamp(f.left, f.right));
        w.rect(
            a.min(b),
            f.top,
            (b - a).abs(),
            f.bottom - f.top,
            BAND_FILL,
            "none",
        );
    }
}

fn draw_grid(w: &mut Writer, xt: &Ticks, yt: &Ticks, xm: &Map, ym: &Map, f: &Frame) {
    for (values, color) in [(&xt.minor, "#f0f0f0"), (&xt.major, "#dddddd")] {
        for x in values.iter().filter_map(|&v| xm.at(v)) {
            w.line([x, f.top], [x, f.bottom], color, 1.0, None);
        }
    }
    for (values, color) in [(&yt.minor, "#f0f0f0"), (&yt.major, "#dddddd")] {
        for y in values.iter().filter_map(|&v| ym.at(v)) {
            w.line([f.left, y], [f.right, y], color, 1.0, None);
        }
    }
}

fn draw_origin(w: &mut Writer, xm: &Map, ym: &Map, f: &Frame) {
    if let Some(x) = xm.at(0.0).filter(|x| (f.left..=f.right).contains(x)) {
        w.line([x, f.top], [x, f.bottom], "#888888", 1.0, Some("2 3"));
    }
    if let Some(y) = ym.at(0.0).filter(|y| (f.top..=f.bottom).contains(y)) {
        w.line([f.left, y], [f.right, y], "#888888", 1.0, Some("2 3"));
    }
}

/// Lines first, then markers over them, all clipped to the frame.
fn draw_series(w: &mut Writer, plot: &Plot, xm: &Map, ym: &Map, f: &Frame) {
    let clip = format!("clip-{}", plot.id);
    w.raw(&format!(
        "<clipPath id=\"{}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath><g clip-path=\"url(#{})\">",
        escape(&clip),
        px(f.left),
        px(f.top),
        px(f.right - f.left),
        px(f.bottom - f.top),
        escape(&clip)
    ));
    let order =
        (0..plot.series.len()).filter(|&i| !matches!(plot.series[i].style, Style::Markers(_)));
    let markers =
        (0..plot.series.len()).filter(|&i| matches!(plot.series[i].style, Style::Markers(_)));
    for i in order.chain(markers) {
        let s = &plot.series[i];
        let points: Vec<Option<[f64; 2]>> =
            s.x.iter()
                .zip(&s.y)
                .map(|(&x, &y)| Some([xm.at(x)?, ym.at(y)?]))
                .collect();
        let color = series_color(plot, i);
        match s.style {
            Style::Line | Style::Dashed => {
                let dash = (s.style == Style::Dashed).then_some(DASH);
                let width = if color == MEASURED { 1.4 } else { 2.0 };
                for segment in points.split(Option::is_none).filter(|s| s.len() > 1) {
                    let pts: Vec<[f64; 2]> = segment.iter().flatten().copied().collect();
                    w.polyline(&decimate(pts, f.right - f.left), color, width, dash);
                }
            }
            Style::Markers(m) => points
                .iter()
                .flatten()
                .for_each(|&p| marker(w, p, m, color)),
        }
    }
    w.raw("</g>");
}

/// Keeps the first, lowest, highest and last point of each pixel column when a line has
/// many more points than the plot has pixels: the drawing looks the same, the SVG stays small.
fn decimate(points: Vec<[f64; 2]>, width_px: f64) -> Vec<[f64; 2]> {
    if (points.len() as f64) < 3.0 * width_px.max(1.0) {
        return points;
    }
    let mut out = Vec::new();
    for column in points.chunk_by(|a, b| a[0].floor() == b[0].floor()) {
        let lowest = column
            .iter()
            .copied()
            .fold(column[0], |m, p| if p[1] < m[1] { p } else { m });
        let highest = column
            .iter()
            .copied()
            .fold(column[0], |m, p| if p[1] > m[1] { p } else { m });
        let (first, last) = (column[0], column[column.len() - 1]);
        let mut kept = vec![first, lowest, highest, last];
        kept[1..3].sort_by(|a, b| a[0].total_cmp(&b[0]));
        kept.dedup();
        out.extend(kept);
    }
    out
}

fn marker(w: &mut Writer, [x, y]: [f64; 2], m: Marker, color: &str) {
    let r = 4.5;
    let shape = match m {
        Marker::Circle => format!("<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"#ffffff\" stroke=\"{color}\" stroke-width=\"1.8\"/>", px(x), px(y), px(r)),
        Marker::Cross => format!(
            "<path d=\"M{} {}L{} {}M{} {}L{} {}\" stroke=\"{color}\" stroke-width=\"2.2\" fill=\"none\"/>",
            px(x - r), px(y - r), px(x + r), px(y + r), px(x - r), px(y + r), px(x + r), px(y - r)
        ),
        Marker::Square => format!(
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"{color}\" stroke-width=\"1.6\"/>",
            px(x - r * 1.3), px(y - r * 1.3), px(r * 2.6), px(r * 2.6)
        ),
        Marker::Diamond => format!(
            "<path d=\"M{} {}L{} {}L{} {}L{} {}Z\" fill=\"none\" stroke=\"{color}\" stroke-width=\"1.6\"/>",
            px(x), px(y - r * 1.5), px(x + r * 1.5), px(y), px(x), px(y + r * 1.5), px(x - r * 1.5), px(y)
        ),
    };
    w.raw(&shape);
}

fn draw_axes(w: &mut Writer, plot: &Plot, xt: &Ticks, yt: &Ticks, xm: &Map, ym: &Map, f: &Frame) {
    w.rect(
        f.left,
        f.top,
        f.right - f.left,
        f.bottom - f.top,
        "none",
        "#444444",
    );
    for (v, label) in xt.major.iter().zip(&xt.labels) {
        let Some(x) = xm.at(*v) else { continue };
        w.line([x, f.bottom], [x, f.bottom + 5.0], "#444444", 1.0, None);
        w.text(
            [x, f.bottom + 7.0 + TICK_SIZE],
            label,
            TICK_SIZE,
            "middle",
            None,
        );
    }
    for (v, label) in yt.major.iter().zip(&yt.labels) {
        let Some(y) = ym.at(*v) else { continue };
        w.line([f.left - 5.0, y], [f.left, y], "#444444", 1.0, None);
        w.text(
            [f.left - 8.0, y + TICK_SIZE * 0.35],
            label,
            TICK_SIZE,
            "end",
            None,
        );
    }
    let x_label_at = [(f.left + f.right) / 2.0, plot.height - 12.0];
    w.text(x_label_at, &plot.x.label, LABEL_SIZE, "middle", None);
    let y_label_at = [10.0 + LABEL_SIZE * 0.8, (f.top + f.bottom) / 2.0];
    w.text(y_label_at, &plot.y.label, LABEL_SIZE, "middle", Some(-90.0));
}

fn draw_legend(w: &mut Writer, entries: &[Entry], at: &[[f64; 2]], top: f64) {
    for (e, &[x, row]) in entries.iter().zip(at) {
        let y = top + row * LEGEND_ROW + LEGEND_ROW / 2.0;
        match e.style {
            None => w.rect(x, y - 6.0, SWATCH, 12.0, e.color, "#d9c27a"),
            Some(Style::Line) => w.line([x, y], [x + SWATCH, y], e.color, 2.0, None),
            Some(Style::Dashed) => w.line([x, y], [x + SWATCH, y], e.color, 2.0, Some(DASH)),
            Some(Style::Markers(m)) => marker(w, [x + SWATCH / 2.0, y], m, e.color),
        }
        w.text(
            [x + SWATCH + 6.0, y + LEGEND_SIZE * 0.35],
            &e.name,
            LEGEND_SIZE,
            "start",
            None,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Axis, Plot, Series};
    use super::*;

    fn step_plot() -> Plot {
        let t: Vec<f64> = (0..=10).map(|k| k as f64).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&x| if x >= 2.0 { 1.0 } else { 0.0 })
            .collect();
        Plot::new(
            "step",
            "Step response",
            Axis::linear("time (s)"),
            Axis::linear("height (m)"),
        )
        .with(Series::line("measured <h>", t.clone(), y.clone()).color(MEASURED))
        .with(Series::markers("samples", t, y, Marker::Circle))
    }

    #[test]
    fn a_plot_has_its_title_axis_labels_ticks_and_legend() {
        let svg = step_plot().to_svg();
        let s = svg.as_str();
        assert!(s.starts_with("<svg") && s.ends_with("</svg>"));
        for text in [
            ">Step response</text>",
            ">time (s)</text>",
            ">height (m)</text>",
            ">0.0</text>",
            ">1.0</text>",
            ">10</text>",
        ] {
            assert!(s.contains(text), "missing {text} in {s}");
        }
        assert!(
            s.contains(">measured &lt;h&gt;</text>"),
            "series names are escaped"
        );
        assert_eq!(
            s.matches("<polyline").count(),
            1,
            "one line; its legend swatch is a <line>"
        );
        assert_eq!(
            s.matches("<circle").count(),
            11 + 1,
            "eleven samples and the legend's swatch"
        );
    }

    #[test]
    fn the_line_runs_through_the_mapped_points() {
        let plot = Plot::new(
            "l",
            "t",
            Axis::linear("x").limits(0.0, 1.0),
            Axis::linear("y").limits(0.0, 1.0),
        )
        .with(Series::line("", vec![0.0, 1.0], vec![0.0, 1.0]));
        let s = plot.to_svg().into_string();
        let start = s.find("<polyline points=\"").expect("a polyline") + 18;
        let coords: Vec<f64> = s[start..]
            .split('"')
            .next()
            .unwrap()
            .split([' ', ','])
            .map(|v| v.parse().unwrap())
            .collect();
        // (0, 0) is the frame's bottom-left corner and (1, 1) its top-right.
        assert_eq!(coords.len(), 4);
        assert!(coords[0] < coords[2] && coords[1] > coords[3]);
        assert_eq!(coords[2], 640.0 - 18.0);
    }

    #[test]
    fn log_axes_skip_non_positive_values_and_label_decades() {
        let plot = Plot::new(
            "b",
            "Bode",
            Axis::log("frequency (rad/s)"),
            Axis::linear("magnitude (dB)"),
        )
        .with(Series::line(
            "G",
            vec![0.0, 0.01, 1.0, 100.0],
            vec![5.0, 0.0, -3.0, -40.0],
        ));
        let s = plot.to_svg().into_string();
        for label in [">0.01</text>", ">1</text>", ">100</text>"] {
            assert!(s.contains(label), "missing {label}");
        }
        let line = s
            .split("<polyline points=\"")
            .nth(1)
            .expect("line")
            .split('"')
            .next()
            .unwrap();
        assert_eq!(
            line.split(' ').count(),
            3,
            "the ω = 0 point is left out: {line}"
        );
    }

    #[test]
    fn gaps_in_the_data_break_the_line() {
        let plot = Plot::new("g", "g", Axis::linear("x"), Axis::linear("y")).with(Series::line(
            "y",
            vec![0.0, 1.0, 2.0, 3.0, 4.0],
            vec![0.0, 1.0, f64::NAN, 1.0, 0.0],
        ));
        assert_eq!(plot.to_svg().as_str().matches("<polyline").count(), 2);
    }

    #[test]
    fn long_lines_are_thinned_to_the_pixels() {
        let x: Vec<f64> = (0..100_000).map(|k| k as f64 * 1e-3).collect();
        let y: Vec<f64> = x.iter().map(|t| (t * 7.0).sin()).collect();
        let s = Plot::new("d", "d", Axis::linear("x"), Axis::linear("y"))
            .with(Series::line("y", x, y))
            .to_svg()
            .into_string();
        assert!(s.len() < 60_000, "{} bytes", s.len());
    }

    #[test]
    fn many_entries_wrap_the_legend_and_push_the_frame_down() {
        let mut plot = Plot::new("w", "w", Axis::linear("x"), Axis::linear("y"));
        let one_row = plot
            .clone()
            .with(Series::line("a", vec![0.0, 1.0], vec![0.0, 1.0]));
        for k in 0..12 {
            plot = plot.with(Series::line(
                &format!("a rather long model name {k}"),
                vec![0.0, 1.0],
                vec![0.0, k as f64],
            ));
        }
        let frame_top = |p: &Plot| {
            let s = p.to_svg().into_string();
            let clip = s.split("<clipPath").nth(1).unwrap().to_string();
            clip.split("y=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap()
                .parse::<f64>()
                .unwrap()
        };
        assert!(frame_top(&plot) > frame_top(&one_row) + 3.0 * LEGEND_ROW);
    }
}
