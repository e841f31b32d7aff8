//! Plots of known data: what the SVG must contain.

use super::layout::LEGEND_ROW;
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
fn long_titles_and_names_are_cut_to_fit() {
    let long = "a".repeat(300);
    let s = Plot::new("t", &long, Axis::linear("x"), Axis::linear("y"))
        .with(Series::line(&long, vec![0.0, 1.0], vec![0.0, 1.0]))
        .to_svg()
        .into_string();
    let drawn: Vec<&str> = s.split("<text").skip(1).collect();
    let wide = "a".repeat(120);
    assert!(
        drawn.iter().all(|t| !t.contains(&wide)),
        "no text 300 characters wide is drawn"
    );
    assert_eq!(
        s.matches('…').count(),
        2,
        "the title and the legend entry are cut"
    );
    assert!(
        s.contains(&format!("<title>{long}</title>")),
        "the full title stays for screen readers"
    );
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
