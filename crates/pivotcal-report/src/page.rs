//! The page around the figures: the HTML skeleton and its style sheet (inline: the page
//! fetches nothing), the summary table's rows, and how numbers are written in it.

use pivotcal_engine::ReportData;
use std::fmt::Write as _;

/// One figure of the page.
pub(crate) struct Figure {
    /// The element id (tests and links find the figure by it).
    pub id: &'static str,
    /// The heading above it.
    pub title: String,
    /// The drawing, inline SVG.
    pub svg: String,
    /// What to read in it.
    pub caption: String,
}

/// The whole page: the heading, the summary block (HTML) and the figures.
pub(crate) fn page(title: &str, heading: &str, summary: &str, figures: &[Figure]) -> String {
    let mut h = String::with_capacity(1 << 20);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{}</style>\n</head>\n<body>\n",
        esc(title),
        STYLE
    );
    let _ = writeln!(h, "<h1>{}</h1>", esc(heading));
    h += summary;
    for f in figures {
        let _ = write!(
            h,
            "<figure id=\"{}\">\n<h2>{}</h2>\n{}\n<figcaption>{}</figcaption>\n</figure>\n",
            f.id,
            esc(&f.title),
            f.svg,
            esc(&f.caption)
        );
    }
    let _ = writeln!(
        h,
        "<footer>Written by pivotcal {} on {}. The page is self-contained: it fetches nothing.</footer>\n</body>\n</html>",
        esc(env!("CARGO_PKG_VERSION")),
        crate::civil::UtcTime::now().minutes()
    );
    h
}

const STYLE: &str = "body{font-family:sans-serif;margin:1.5em auto;max-width:1000px;padding:0 1em;color:#222;line-height:1.4}\
h1{font-size:1.5em;margin:0 0 .4em}h2{font-size:1.15em;margin:0 0 .3em}\
.verdict{font-size:1.15em;font-weight:bold;padding:.5em .8em;border-radius:4px;margin:.5em 0 1em}\
.good{background:#e3f4e1;border-left:6px solid #2ca02c}.check{background:#fff3d6;border-left:6px solid #e69500}\
.refused,.changed{background:#fde2e2;border-left:6px solid #d62728}\
table.summary{border-collapse:collapse;width:100%;margin-bottom:1em}\
table.summary th{text-align:left;vertical-align:top;padding:.25em 1em .25em 0;white-space:nowrap;font-weight:600;width:13em}\
table.summary td{padding:.25em 0;vertical-align:top}table.summary tr{border-bottom:1px solid #eee}\
table.grid{border-collapse:collapse;margin:.3em 0 .5em;font-size:.95em}\
table.grid th,table.grid td{border:1px solid #ddd;padding:.15em .5em;text-align:right;white-space:nowrap;width:auto}\
table.grid th{background:#f4f4f4;font-weight:600}table.grid td.self{background:#fafafa;color:#aaa;text-align:center}\
.swatch{display:inline-block;width:.8em;height:.8em;border-radius:50%;margin-right:.3em;vertical-align:-.05em}\
.num{font-family:monospace;font-size:1.05em}ul.warnings{margin:.2em 0;padding-left:1.2em}\
figure{margin:1.5em 0;padding:.8em;border:1px solid #ddd;border-radius:4px}\
figure svg{width:100%;height:auto;display:block}figcaption{margin-top:.4em;color:#444}\
footer{color:#777;font-size:.85em;margin-top:2em}";

/// Escapes text for HTML.
pub(crate) fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            _ => o.push(c),
        }
    }
    o
}

/// Three coordinates with `digits` decimals.
pub(crate) fn v3(v: &[f64; 3], digits: usize) -> String {
    format!("{:.d$} {:.d$} {:.d$}", v[0], v[1], v[2], d = digits)
}

/// Three summary numbers ([`num`]).
pub(crate) fn n3(v: &[f64; 3]) -> String {
    format!("{} {} {}", num(v[0]), num(v[1]), num(v[2]))
}

/// A number of the summary: four decimals, or three significant digits when smaller.
pub(crate) fn num(v: f64) -> String {
    if v == 0.0 || v.abs() >= 1e-3 || !v.is_finite() {
        format!("{v:.4}")
    } else {
        format!("{v:.3e}")
    }
}

/// A row of the summary table: its name (text) and value (HTML).
pub(crate) fn row(h: &mut String, name: &str, value_html: &str) {
    let _ = writeln!(h, "<tr><th>{}</th><td>{value_html}</td></tr>", esc(name));
}

/// A list of sentences as the summary shows them: "none", or one item each.
pub(crate) fn list(items: &[String]) -> String {
    if items.is_empty() {
        return "none".to_string();
    }
    let items: String = items
        .iter()
        .map(|w| format!("<li>{}</li>", esc(w)))
        .collect();
    format!("<ul class=\"warnings\">{items}</ul>")
}

/// The recording's duration, from its time column.
pub(crate) fn duration(data: &ReportData) -> String {
    match data.time_span {
        Some((a, b)) if a.abs() < 1e5 => format!("{:.2} s (time {a:.3} s to {b:.3} s)", b - a),
        Some((a, b)) => format!("{:.2} s", b - a),
        None => "unknown (no time column)".to_string(),
    }
}
