//! Writing HTML that cannot carry markup from data: text goes in escaped, and only string
//! literals of this crate go in as markup. Plus the page frame and number formatting.

use crate::plot::{escape, Svg};

/// An HTML fragment under construction.
#[derive(Debug, Default)]
pub struct Html(String);

impl Html {
    pub fn new() -> Self {
        Self(String::with_capacity(8 * 1024))
    }

    /// Markup written in this crate's source. `&'static str` keeps runtime strings (log
    /// names, notes, anything from a request) out: those must go through [`Html::text`].
    pub fn raw(&mut self, markup: &'static str) -> &mut Self {
        self.0.push_str(markup);
        self
    }

    /// Text, escaped for element content and for quoted attribute values alike.
    pub fn text(&mut self, text: &str) -> &mut Self {
        self.0.push_str(&escape(text));
        self
    }

    /// A number with four significant digits.
    pub fn num(&mut self, v: f64) -> &mut Self {
        self.0.push_str(&sig(v));
        self
    }

    pub fn int(&mut self, v: i64) -> &mut Self {
        self.0.push_str(&v.to_string());
        self
    }

    /// A number exactly as JSON would write it (for `data-value` attributes the tests read).
    pub fn exact(&mut self, v: f64) -> &mut Self {
        self.0.push_str(
            &serde_json::Number::from_f64(v)
                .map(|n| n.to_string())
                .unwrap_or_default(),
        );
        self
    }

    /// A plot: its text was escaped when it was drawn.
    pub fn svg(&mut self, svg: &Svg) -> &mut Self {
        self.0.push_str(svg.as_str());
        self
    }

    pub fn append(&mut self, other: Html) -> &mut Self {
        self.0.push_str(&other.0);
        self
    }

    /// `<tag>text</tag>` for a literal tag name.
    pub fn el(&mut self, open: &'static str, text: &str, close: &'static str) -> &mut Self {
        self.raw(open).text(text).raw(close)
    }

    pub fn into_string(self) -> String {
        self.0
    }
}

/// Four significant digits, e-notation outside 1e-3..1e5, and "—" for what is not a number.
pub fn sig(v: f64) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs().log10().floor();
    if !(-3.0..5.0).contains(&magnitude) {
        return format!("{v:.3e}");
    }
    let decimals = (3.0 - magnitude).max(0.0) as usize;
    format!("{v:.decimals$}")
}

/// A percentage with two decimals.
pub fn percent(v: Option<f64>) -> String {
    v.filter(|v| v.is_finite())
        .map(|v| format!("{v:.2} %"))
        .unwrap_or_else(|| "—".into())
}

/// The whole document around a page's body.
/// A value as one URL path segment: every byte but the unreserved ones percent-encoded.
pub fn path_segment(value: &str) -> String {
    let mut out = String::with_capacity(value.len());
    for b in value.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'-' | b'.' | b'_' | b'~') {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

/// A `<select>`'s option for a stored log: "ID: name", chosen or not.
pub fn log_option(h: &mut Html, id: i64, name: &str, selected: bool) {
    h.raw("<option value=\"")
        .int(id)
        .raw(if selected { "\" selected>" } else { "\">" });
    h.int(id).raw(": ").text(name).raw("</option>");
}

/// A link to a drone's cross-validation page.
pub fn drone_link(h: &mut Html, drone: &str) {
    h.raw("<a class=\"drone\" href=\"/drones/")
        .text(&path_segment(drone))
        .raw("/validation\" title=\"every model of this drone on every log of it\">")
        .text(drone)
        .raw("</a>");
}

pub fn page(title: &str, token_required: bool, body: Html) -> String {
    let mut h = Html::new();
    h.raw("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">")
        .raw("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">")
        .el("<title>", title, " · quadid</title>")
        .raw("<link rel=\"stylesheet\" href=\"/assets/dashboard.css\">")
        .raw("<script src=\"/assets/dashboard.js\" defer></script></head><body>")
        .raw("<header><a class=\"brand\" href=\"/\">quadid</a>")
        .raw("<nav><a href=\"/\">Models and logs</a><a href=\"/api/openapi.json\">API</a></nav>")
        .raw("<label class=\"token\">Token <input id=\"token\" type=\"password\" autocomplete=\"off\" ")
        .raw("placeholder=\"QUADID_TOKEN\"></label>");
    if token_required {
        h.raw("<span class=\"hint\">this server needs its token for changes</span>");
    } else {
        h.raw("<span class=\"hint\">changes need no token here</span>");
    }
    h.raw("</header><div id=\"status\" role=\"status\" aria-live=\"polite\"></div><main>")
        .append(body)
        .raw("</main></body></html>");
    h.into_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_and_literals_are_not() {
        let mut h = Html::new();
        h.raw("<td title=\"")
            .text("\"onmouseover=\"x")
            .raw("\">")
            .text("<script>alert(1)</script>")
            .raw("</td>");
        assert_eq!(
            h.into_string(),
            "<td title=\"&quot;onmouseover=&quot;x\">&lt;script&gt;alert(1)&lt;/script&gt;</td>"
        );
    }

    #[test]
    fn path_segments_are_percent_encoded() {
        assert_eq!(path_segment("ar-drone_2.0~x"), "ar-drone_2.0~x");
        assert_eq!(path_segment("a b/c?d#é"), "a%20b%2Fc%3Fd%23%C3%A9");
    }

    #[test]
    fn numbers_have_four_significant_digits() {
        assert_eq!(sig(0.428423409), "0.4284");
        assert_eq!(sig(95.2626), "95.26");
        assert_eq!(sig(-1518.88), "-1519");
        assert_eq!(sig(12345.6), "12346");
        assert_eq!(sig(2.5e-5), "2.500e-5");
        assert_eq!(sig(f64::NAN), "—");
        assert_eq!(percent(Some(95.26260802544397)), "95.26 %");
    }

    #[test]
    fn the_page_title_is_escaped() {
        let html = page("<img src=x onerror=alert(1)>", false, Html::new());
        assert!(html.contains("<title>&lt;img src=x onerror=alert(1)&gt; · quadid</title>"));
        assert!(!html.contains("<img"));
    }
}
