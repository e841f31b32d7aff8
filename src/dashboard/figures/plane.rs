//! Figures in the complex plane: the pole-zero map (figure 9) and the root locus of the
//! height loop over kp (figure 3).

use super::{solid, MODEL, THEORY};
use crate::dashboard::html::sig;
use crate::identify::bands::PoleRegion;
use crate::model::height::kp_root_locus;
use crate::model::TransferFunction;
use crate::plot::{Axis, Marker, Plot, Series, Style, Svg, PALETTE};
use faer::c64;

const LOCUS: &str = PALETTE[2];

fn plane(id: &str, title: &str) -> Plot {
    Plot::new(
        id,
        title,
        Axis::linear("real part σ (1/s)"),
        Axis::linear("imaginary part ω (rad/s)"),
    )
    .origin_lines()
}

fn marks(name: &str, points: &[c64], marker: Marker, color: &'static str) -> Series {
    Series::markers(
        name,
        points.iter().map(|z| z.re).collect(),
        points.iter().map(|z| z.im).collect(),
        marker,
    )
    .color(color)
}

/// Figure 9: poles (×) and zeros (○) of the identified model's rational part; the theory's as
/// hollow squares and diamonds, so marks at the same place stay visible.
pub fn pole_zero(
    id: &str,
    rational: &TransferFunction,
    theory: Option<(&str, &TransferFunction)>,
    regions: &[PoleRegion],
) -> Svg {
    let mut plot = plane(id, "Pole-zero map");
    let mut all = Vec::new();
    for (k, r) in regions.iter().enumerate() {
        let (x, y): (Vec<f64>, Vec<f64>) = r.outline.iter().map(|p| (p[0], p[1])).unzip();
        let mut outline = Series::line("95 % region of each pole", x, y)
            .color(MODEL)
            .style(Style::Dashed);
        if k > 0 {
            outline = outline.unlisted();
        }
        plot = plot.with(outline);
        all.extend(r.outline.iter().map(|p| c64::new(p[0], p[1])));
    }
    let systems = [Some(("identified", rational)), theory];
    for (k, (name, tf)) in systems.into_iter().flatten().enumerate() {
        let (color, pole, zero) = if k == 0 {
            (MODEL, Marker::Cross, Marker::Circle)
        } else {
            (THEORY, Marker::Square, Marker::Diamond)
        };
        let (poles, zeros) = (tf.poles(), tf.zeros());
        plot = plot.with(marks(&format!("{name} poles"), &poles, pole, color));
        if !zeros.is_empty() {
            plot = plot.with(marks(&format!("{name} zeros"), &zeros, zero, color));
        }
        all.extend(poles.into_iter().chain(zeros));
    }
    frame_points(plot, all.iter().map(|z| [z.re, z.im])).to_svg()
}

/// Limits that keep the origin in view, pad the points, and keep the imaginary axis symmetric
/// and not flatter than a quarter of the real span (so a near-real pair does not look wide).
fn frame_points(mut plot: Plot, points: impl Iterator<Item = [f64; 2]>) -> Plot {
    let (mut lo, mut hi, mut im) = (0.0f64, 0.0f64, 0.0f64);
    for [re, i] in points.filter(|p| p[0].is_finite() && p[1].is_finite()) {
        (lo, hi, im) = (lo.min(re), hi.max(re), im.max(i.abs()));
    }
    let span = (hi - lo).max(im).max(1e-3);
    let pad = 0.12 * span;
    let half = (im * 1.2).max(0.25 * span).max(pad);
    plot.x = plot.x.limits(lo - pad, hi + pad);
    plot.y = plot.y.limits(-half, half);
    plot
}

/// Figure 3: the closed-loop poles of s² + (kd/m)s + kp/m as kp grows from 0 (past the gain
/// kd²/(4m) where the branches meet at −kd/(2m)), with the poles the model identified.
pub fn root_locus(
    id: &str,
    (mass, kd, kp): (f64, f64, f64),
    identified: &[[f64; 2]],
) -> Option<Svg> {
    let kp_max = (4.0 * kp).max(3.0 * kd * kd / (4.0 * mass));
    let gains: Vec<f64> = (0..=400).map(|k| kp_max * k as f64 / 400.0).collect();
    let locus = kp_root_locus(mass, kd, &gains).ok()?;
    let mut plot = plane(
        id,
        &format!(
            "Root locus over kp (m = {} kg, kd = {} N·s/m)",
            sig(mass),
            sig(kd)
        ),
    );
    let name = format!("locus, kp from 0 to {}", sig(kp_max));
    for (i, branch) in locus.branches.iter().enumerate() {
        let (re, im): (Vec<f64>, Vec<f64>) = branch.iter().map(|p| (p[0], p[1])).unzip();
        let series = solid(&name, &re, &im, LOCUS);
        plot = plot.with(if i == 0 { series } else { series.unlisted() });
    }
    let open = [c64::new(0.0, 0.0), c64::new(-kd / mass, 0.0)];
    plot = plot.with(marks(
        "open-loop poles (kp = 0)",
        &open,
        Marker::Cross,
        LOCUS,
    ));
    let found: Vec<c64> = identified.iter().map(|p| c64::new(p[0], p[1])).collect();
    plot = plot.with(marks(
        &format!("identified poles (kp = {})", sig(kp)),
        &found,
        Marker::Diamond,
        THEORY,
    ));
    let ends = locus.branches.iter().filter_map(|b| b.last().copied());
    Some(
        frame_points(
            plot,
            ends.chain(identified.iter().copied())
                .chain([[-kd / mass, 0.0]]),
        )
        .to_svg(),
    )
}
