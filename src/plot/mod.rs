//! Plots as SVG text: lines and markers over linear or logarithmic axes, with nice ticks, a
//! grid, axis labels with units, a title and a legend.
//!
//! Pure functions of their data, so the dashboard draws the lab's figures on the server and
//! the tests can read them; nothing runs in the browser. Every string that reaches the SVG
//! (titles, labels, series names, which may be users' log names) is escaped.

mod layout;
mod render;
mod svg;
#[cfg(test)]
mod tests;
pub mod ticks;

pub use svg::{escape, Svg};

/// Colours that stay apart for colour-blind readers (Okabe and Ito), on white.
pub const PALETTE: [&str; 7] = [
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#7F7F7F",
];
/// Measured data is drawn in near-black, so the models' colours stand out over it.
pub const MEASURED: &str = "#222222";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    Linear,
    /// Base-10; values ≤ 0 are left out.
    Log,
}

/// One axis: its label (with the unit, e.g. "time (s)"), scale and optional fixed limits.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub label: String,
    pub scale: Scale,
    pub limits: Option<[f64; 2]>,
    /// Keep 0 inside the range (pole-zero maps, responses from rest).
    pub include_zero: bool,
}

impl Axis {
    pub fn linear(label: &str) -> Self {
        Self {
            label: label.into(),
            scale: Scale::Linear,
            limits: None,
            include_zero: false,
        }
    }
    pub fn log(label: &str) -> Self {
        Self {
            label: label.into(),
            scale: Scale::Log,
            limits: None,
            include_zero: false,
        }
    }
    pub fn with_zero(mut self) -> Self {
        self.include_zero = true;
        self
    }
    pub fn limits(mut self, lo: f64, hi: f64) -> Self {
        self.limits = Some([lo, hi]);
        self
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    /// ○ filled white, so a measured point shows over a line.
    Circle,
    /// ×, the pole of a pole-zero map.
    Cross,
    /// A hollow square, larger than a cross, so it frames one at the same place.
    Square,
    /// A hollow diamond, larger than a circle, likewise.
    Diamond,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Line,
    Dashed,
    Markers(Marker),
}

/// A named set of points and how to draw them.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub style: Style,
    /// A colour of [`PALETTE`] by the series' position when `None`.
    pub color: Option<&'static str>,
    /// Several branches of one root locus share one legend entry.
    pub in_legend: bool,
}

impl Series {
    pub fn new(name: &str, x: Vec<f64>, y: Vec<f64>, style: Style) -> Self {
        Self {
            name: name.into(),
            x,
            y,
            style,
            color: None,
            in_legend: true,
        }
    }
    pub fn line(name: &str, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self::new(name, x, y, Style::Line)
    }
    pub fn markers(name: &str, x: Vec<f64>, y: Vec<f64>, marker: Marker) -> Self {
        Self::new(name, x, y, Style::Markers(marker))
    }
    pub fn color(mut self, color: &'static str) -> Self {
        self.color = Some(color);
        self
    }
    pub fn style(mut self, style: Style) -> Self {
        self.style = style;
        self
    }
    pub fn unlisted(mut self) -> Self {
        self.in_legend = false;
        self
    }
}

/// A shaded interval of x (the window a fit used), listed once in the legend.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    pub x: [f64; 2],
    pub name: String,
}

/// A shaded region between two curves over the same x (an uncertainty band), listed once in
/// the legend.
#[derive(Debug, Clone, PartialEq)]
pub struct Area {
    pub name: String,
    pub x: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub color: &'static str,
}

/// One plot: a title, two axes and what is drawn over them.
#[derive(Debug, Clone, PartialEq)]
pub struct Plot {
    /// A page-unique id, kept to `[a-z0-9-]` (clip paths are named after it).
    pub id: String,
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    pub series: Vec<Series>,
    pub bands: Vec<Band>,
    /// Shaded regions, drawn under the series.
    pub areas: Vec<Area>,
    /// Dotted lines at x = 0 and y = 0 (the axes of the complex plane).
    pub origin_lines: bool,
    pub width: f64,
    pub height: f64,
}

impl Plot {
    pub fn new(id: &str, title: &str, x: Axis, y: Axis) -> Self {
        let id = id
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() {
                    c.to_ascii_lowercase()
                } else {
                    '-'
                }
            })
            .collect();
        Self {
            id,
            title: title.into(),
            x,
            y,
            series: Vec::new(),
            bands: Vec::new(),
            areas: Vec::new(),
            origin_lines: false,
            width: 640.0,
            height: 360.0,
        }
    }
    pub fn with(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }
    pub fn band(mut self, x: [f64; 2], name: &str) -> Self {
        self.bands.push(Band {
            x,
            name: name.into(),
        });
        self
    }
    /// Shades the region between `lower` and `upper` over `x`.
    pub fn area(
        mut self,
        name: &str,
        x: &[f64],
        lower: &[f64],
        upper: &[f64],
        color: &'static str,
    ) -> Self {
        self.areas.push(Area {
            name: name.into(),
            x: x.to_vec(),
            lower: lower.to_vec(),
            upper: upper.to_vec(),
            color,
        });
        self
    }

    pub fn size(mut self, width: f64, height: f64) -> Self {
        (self.width, self.height) = (width.max(200.0), height.max(120.0));
        self
    }
    pub fn origin_lines(mut self) -> Self {
        self.origin_lines = true;
        self
    }

    /// The plot as an SVG document.
    pub fn to_svg(&self) -> Svg {
        render::render(self)
    }
}
