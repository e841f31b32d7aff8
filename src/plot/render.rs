//! Drawing a laid-out [`Plot`]: the grid, the data clipped to the frame, the axes with their
//! ticks and labels, the title, and a legend that never covers data.

use super::layout::{fit_text, layout, Entry, Frame, Layout, Map, BAND_FILL, DASH, LABEL_SIZE};
use super::layout::{series_color, LEGEND_ROW, LEGEND_SIZE, SWATCH, TICK_SIZE, TITLE_SIZE};
use super::svg::{escape, px, Svg, Writer};
use super::ticks::Ticks;
use super::{Marker, Plot, Style, MEASURED};

pub fn render(plot: &Plot) -> Svg {
    let l: Layout = layout(plot);
    let (f, xm, ym) = (&l.frame, &l.xm, &l.ym);
    let mut w = Writer::new(plot.width, plot.height, &plot.id, &plot.title);
    w.rect(0.0, 0.0, plot.width, plot.height, "#ffffff", "none");
    draw_bands(&mut w, plot, xm, f);
    draw_grid(&mut w, &l.xt, &l.yt, xm, ym, f);
    if plot.origin_lines {
        draw_origin(&mut w, xm, ym, f);
    }
    draw_areas(&mut w, plot, xm, ym, f);
    draw_series(&mut w, plot, xm, ym, f);
    draw_axes(&mut w, plot, &l, f);
    let title = fit_text(&plot.title, TITLE_SIZE, plot.width - 24.0);
    w.text(
        [plot.width / 2.0, 12.0 + TITLE_SIZE * 0.8],
        &title,
        TITLE_SIZE,
        "middle",
        None,
    );
    draw_legend(&mut w, &l.entries, &l.legend_at, l.legend_top);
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

/// Each area as polygons (upper curve forward, lower back) wherever both bounds are drawable,
/// translucent, clipped to the frame.
fn draw_areas(w: &mut Writer, plot: &Plot, xm: &Map, ym: &Map, f: &Frame) {
    if plot.areas.is_empty() {
        return;
    }
    open_clip(w, &format!("clip-area-{}", plot.id), f);
    for a in &plot.areas {
        let pts: Vec<Option<([f64; 2], [f64; 2])>> =
            (0..a.x.len().min(a.lower.len()).min(a.upper.len()))
                .map(|k| {
                    let x = xm.at(a.x[k])?;
                    Some(([x, ym.at(a.upper[k])?], [x, ym.at(a.lower[k])?]))
                })
                .collect();
        for run in pts.split(Option::is_none).filter(|r| r.len() > 1) {
            let run: Vec<([f64; 2], [f64; 2])> = run.iter().flatten().copied().collect();
            let mut outline: Vec<[f64; 2]> = run.iter().map(|p| p.0).collect();
            outline.extend(run.iter().rev().map(|p| p.1));
            w.polygon(&outline, a.color, 0.22);
        }
    }
    w.raw("</g>");
}

/// Opens a group clipped to the frame (the caller closes it with `</g>`).
fn open_clip(w: &mut Writer, clip: &str, f: &Frame) {
    w.raw(&format!(
        "<clipPath id=\"{}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath><g clip-path=\"url(#{})\">",
        escape(clip),
        px(f.left),
        px(f.top),
        px(f.right - f.left),
        px(f.bottom - f.top),
        escape(clip)
    ));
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
    open_clip(w, &format!("clip-{}", plot.id), f);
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

fn draw_axes(w: &mut Writer, plot: &Plot, l: &Layout, f: &Frame) {
    w.rect(
        f.left,
        f.top,
        f.right - f.left,
        f.bottom - f.top,
        "none",
        "#444444",
    );
    draw_ticks(w, &l.xt, &l.xm, |w, x, label| {
        w.line([x, f.bottom], [x, f.bottom + 5.0], "#444444", 1.0, None);
        w.text(
            [x, f.bottom + 7.0 + TICK_SIZE],
            label,
            TICK_SIZE,
            "middle",
            None,
        );
    });
    draw_ticks(w, &l.yt, &l.ym, |w, y, label| {
        w.line([f.left - 5.0, y], [f.left, y], "#444444", 1.0, None);
        w.text(
            [f.left - 8.0, y + TICK_SIZE * 0.35],
            label,
            TICK_SIZE,
            "end",
            None,
        );
    });
    let x_label = fit_text(&plot.x.label, LABEL_SIZE, f.right - f.left);
    w.text(
        [(f.left + f.right) / 2.0, plot.height - 12.0],
        &x_label,
        LABEL_SIZE,
        "middle",
        None,
    );
    let y_label = fit_text(&plot.y.label, LABEL_SIZE, f.bottom - f.top);
    let at = [10.0 + LABEL_SIZE * 0.8, (f.top + f.bottom) / 2.0];
    w.text(at, &y_label, LABEL_SIZE, "middle", Some(-90.0));
}

/// Calls `draw` with the pixel position and label of each major tick on the axis.
fn draw_ticks(w: &mut Writer, t: &Ticks, m: &Map, draw: impl Fn(&mut Writer, f64, &str)) {
    for (v, label) in t.major.iter().zip(&t.labels) {
        if let Some(p) = m.at(*v) {
            draw(w, p, label);
        }
    }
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
