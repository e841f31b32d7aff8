//! Writing SVG text: escaping, and the few elements the plots are made of.

use std::fmt::Write;

/// SVG markup produced by this module, so a page can embed it as trusted markup: every string
/// that went into it was escaped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Svg(String);

impl Svg {
    pub fn as_str(&self) -> &str {
        &self.0
    }
    pub fn into_string(self) -> String {
        self.0
    }
}

/// Text made safe for XML and HTML content and for quoted attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            // Control characters other than tab and newlines are not allowed in XML at all.
            c if c.is_control() && !matches!(c, '\t' | '\n' | '\r') => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

/// A pixel coordinate with one decimal, enough at any zoom and compact.
pub fn px(v: f64) -> String {
    let r = (v * 10.0).round() / 10.0;
    if r == r.trunc() {
        format!("{}", r as i64)
    } else {
        format!("{r:.1}")
    }
}

/// An SVG document being written.
pub struct Writer {
    out: String,
}

impl Writer {
    /// Opens an `<svg>` of `width` × `height` user units that scales to its container.
    pub fn new(width: f64, height: f64, id: &str, title: &str) -> Self {
        let mut out = String::new();
        let _ = write!(
            out,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"plot\" data-plot=\"{}\" viewBox=\"0 0 {} {}\" \
             role=\"img\" aria-label=\"{}\" font-family=\"sans-serif\">",
            escape(id),
            px(width),
            px(height),
            escape(title)
        );
        let _ = write!(out, "<title>{}</title>", escape(title));
        Self { out }
    }

    /// Raw markup from this module's own code (never from data).
    pub fn raw(&mut self, markup: &str) {
        self.out.push_str(markup);
    }

    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], stroke: &str, width: f64, dash: Option<&str>) {
        let dash = dash
            .map(|d| format!(" stroke-dasharray=\"{d}\""))
            .unwrap_or_default();
        let _ = write!(
            self.out,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{stroke}\" stroke-width=\"{}\"{dash}/>",
            px(a[0]),
            px(a[1]),
            px(b[0]),
            px(b[1]),
            px(width)
        );
    }

    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: &str, stroke: &str) {
        let _ = write!(
            self.out,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{fill}\" stroke=\"{stroke}\"/>",
            px(x),
            px(y),
            px(w.max(0.0)),
            px(h.max(0.0))
        );
    }

    /// Text at a point; `anchor` is start, middle or end; `rotate` turns it about the point.
    pub fn text(&mut self, at: [f64; 2], text: &str, size: f64, anchor: &str, rotate: Option<f64>) {
        let transform = rotate
            .map(|deg| {
                format!(
                    " transform=\"rotate({} {} {})\"",
                    px(deg),
                    px(at[0]),
                    px(at[1])
                )
            })
            .unwrap_or_default();
        let _ = write!(
            self.out,
            "<text x=\"{}\" y=\"{}\" font-size=\"{}\" text-anchor=\"{anchor}\" fill=\"#222\"{transform}>{}</text>",
            px(at[0]),
            px(at[1]),
            px(size),
            escape(text)
        );
    }

    /// A filled polygon through pixel points, no outline.
    pub fn polygon(&mut self, points: &[[f64; 2]], fill: &str, opacity: f64) {
        let coords: Vec<String> = points
            .iter()
            .map(|p| format!("{},{}", px(p[0]), px(p[1])))
            .collect();
        let _ = write!(
            self.out,
            "<polygon points=\"{}\" fill=\"{fill}\" fill-opacity=\"{}\" stroke=\"none\"/>",
            coords.join(" "),
            px(opacity)
        );
    }

    /// A polyline through pixel points.
    pub fn polyline(&mut self, points: &[[f64; 2]], stroke: &str, width: f64, dash: Option<&str>) {
        let coords: Vec<String> = points
            .iter()
            .map(|p| format!("{},{}", px(p[0]), px(p[1])))
            .collect();
        let dash = dash
            .map(|d| format!(" stroke-dasharray=\"{d}\""))
            .unwrap_or_default();
        let _ = write!(
            self.out,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{stroke}\" stroke-width=\"{}\" \
             stroke-linejoin=\"round\"{dash}/>",
            coords.join(" "),
            px(width)
        );
    }

    pub fn finish(mut self) -> Svg {
        self.out.push_str("</svg>");
        Svg(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escaping_covers_markup_quotes_and_control_characters() {
        assert_eq!(
            escape("<script>alert(1)</script>"),
            "&lt;script&gt;alert(1)&lt;/script&gt;"
        );
        assert_eq!(escape("a\"b'c&d"), "a&quot;b&#39;c&amp;d");
        assert_eq!(escape("x\u{0}y"), "x\u{FFFD}y");
        assert_eq!(escape("θ [rad] ≤ 1"), "θ [rad] ≤ 1");
    }

    #[test]
    fn pixels_have_at_most_one_decimal() {
        assert_eq!(px(12.0), "12");
        assert_eq!(px(12.345), "12.3");
        assert_eq!(px(-0.04), "0");
    }

    #[test]
    fn titles_and_ids_are_escaped_in_the_document() {
        let svg = Writer::new(100.0, 50.0, "a\"b", "<b>").finish();
        assert!(svg.as_str().contains("data-plot=\"a&quot;b\""));
        assert!(svg.as_str().contains("<title>&lt;b&gt;</title>"));
        assert!(!svg.as_str().contains("<b>"));
    }
}
