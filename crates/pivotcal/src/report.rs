//! `--report FILE.html`: one self-contained page a person reads at a glance. A summary
//! (tip, pivot, ellipsoid, the four error figures, a one-line verdict, the warnings, the
//! input and the method) above figures drawn with `plotters` as inline SVG: no script,
//! no style sheet, image or font from elsewhere, so it opens offline and travels as one
//! file. The figures' data come from the engine's bounded extra pass
//! ([`pivotcal_engine::ReportData`]), so the page is the same size for any number of
//! poses.

use crate::error::{warning_text, CliResult};
use nalgebra::{Matrix2, Matrix3, Vector3};
use pivotcal_engine::report_data::{
    AxisKind, Basis, Coverage, ReportData, Residuals, LIMIT_LEVEL, SECTORS, SPIN_BINS,
    TILT_TARGET_DEG,
};
use pivotcal_engine::{Layout, LimitFailure, Report};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::fmt::Write as _;

mod verify;
pub use verify::{write_verify, Checked, VerifyContext};

/// How the figures' data are binned: one column per pixel column of the plots over time.
pub fn layout() -> Layout {
    Layout {
        columns: PLOT_COLUMNS,
        ..Layout::default()
    }
}

/// Width of the SVG figures (px), and the columns of the plots over time within them.
const WIDTH: u32 = 960;
const PLOT_COLUMNS: usize = 820;

const BLUE: RGBColor = RGBColor(31, 119, 180);
const DARK_BLUE: RGBColor = RGBColor(8, 48, 107);
const RED_: RGBColor = RGBColor(214, 39, 40);
const ORANGE: RGBColor = RGBColor(255, 127, 14);
const GREY: RGBColor = RGBColor(140, 140, 140);
const LIGHT: RGBColor = RGBColor(225, 225, 225);
const DIVOT_COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(127, 127, 127),
];
const FONT: &str = "sans-serif";

/// What the page says about where the poses came from.
pub struct Context<'a> {
    /// The input as named (file path or live URL).
    pub input: &'a str,
    /// How it was read (format, layout, tool picked).
    pub description: String,
    /// The tool asked for, if any.
    pub tool: Option<&'a str>,
    /// The moving reference, if any.
    pub reference: Option<&'a str>,
    /// Length unit where the source states it.
    pub units: Option<&'a str>,
    /// The method and robust step asked for (shown for a refusal).
    pub method: String,
    /// Whether the poses came live.
    pub live: bool,
}

/// The outcome the page shows.
pub enum Shown<'a> {
    /// A calibration.
    Calibrated(&'a Report),
    /// A refusal: its reason in a few words, and the message the command prints.
    Refused {
        /// The reason, short.
        reason: String,
        /// The whole message.
        message: &'a str,
    },
}

/// One figure of the page.
struct Figure {
    id: &'static str,
    title: String,
    svg: String,
    caption: String,
}

type Draw<T = ()> = Result<T, String>;

fn fail<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Writes the page to `path` (whole, or not at all: see [`crate::outfile`]).
pub fn write(path: &str, ctx: &Context, shown: Shown, data: &ReportData) -> CliResult<()> {
    let html = render(ctx, &shown, data).map_err(|e| {
        crate::error::CliError::input(format!("{path}: cannot draw the report: {e}"))
    })?;
    crate::outfile::write_whole(path, html.as_bytes())
}

/// The page.
pub fn render(ctx: &Context, shown: &Shown, data: &ReportData) -> Draw<String> {
    let u = ctx.units.unwrap_or("input units");
    let mut figures = Vec::new();
    let report = match shown {
        Shown::Calibrated(r) => Some(*r),
        Shown::Refused { .. } => None,
    };
    if let Some(res) = &data.residuals {
        figures.push(residual_figure(res, data, u)?);
        figures.push(histogram_figure(res, u)?);
    }
    figures.push(coverage_figure(&data.coverage, report.is_none())?);
    if let Some(r) = report {
        if let Some(e) = &r.tip_ellipsoid {
            figures.push(ellipsoid_figure(e, u)?);
        }
        if let Some(mp) = &r.multi_pivot {
            figures.push(segments_figure(mp, data)?);
            if mp.pivots.len() >= 2 {
                figures.push(layout_figure(mp, u)?);
            }
        }
    }
    if let Some(reference) = &data.reference {
        figures.push(reference_figure(reference, data, u, ctx.reference)?);
    }
    let mut h = String::new();
    summary(&mut h, ctx, shown, data);
    Ok(page(
        &format!("pivotcal report: {}", ctx.input),
        "Pivot calibration report",
        &h,
        &figures,
    ))
}

/// The whole page: the heading, the summary block (HTML) and the figures.
fn page(title: &str, heading: &str, summary: &str, figures: &[Figure]) -> String {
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
        utc_now()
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
.num{font-family:monospace;font-size:1.05em}ul.warnings{margin:.2em 0;padding-left:1.2em}\
figure{margin:1.5em 0;padding:.8em;border:1px solid #ddd;border-radius:4px}\
figure svg{width:100%;height:auto;display:block}figcaption{margin-top:.4em;color:#444}\
footer{color:#777;font-size:.85em;margin-top:2em}";

/// Escapes text for HTML.
fn esc(s: &str) -> String {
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

fn v3(v: &[f64; 3], digits: usize) -> String {
    format!("{:.d$} {:.d$} {:.d$}", v[0], v[1], v[2], d = digits)
}

/// Three summary numbers ([`num`]).
fn n3(v: &[f64; 3]) -> String {
    format!("{} {} {}", num(v[0]), num(v[1]), num(v[2]))
}

fn row(h: &mut String, name: &str, value_html: &str) {
    let _ = writeln!(h, "<tr><th>{}</th><td>{value_html}</td></tr>", esc(name));
}

fn summary(h: &mut String, ctx: &Context, shown: &Shown, data: &ReportData) {
    let unit = ctx
        .units
        .map(|u| format!(" {u}"))
        .unwrap_or_else(|| " (input units)".to_string());
    let (class, verdict) = verdict(shown, &unit);
    let _ = writeln!(
        h,
        "<p class=\"verdict {class}\" id=\"verdict\">{}</p>",
        esc(&verdict)
    );
    let _ = writeln!(h, "<table class=\"summary\">");
    match shown {
        Shown::Calibrated(r) => {
            let tip = [r.tip.x, r.tip.y, r.tip.z];
            row(
                h,
                "Tip (tool frame)",
                &format!(
                    "<span class=\"num\" id=\"tip\">{}</span>{}",
                    n3(&tip),
                    esc(&unit)
                ),
            );
            match &r.multi_pivot {
                Some(mp) => {
                    let mut s = String::new();
                    for (k, p) in mp.pivots.iter().enumerate() {
                        let _ = write!(
                            s,
                            "pivot {k}: <span class=\"num\">{}</span>{} ({} poses)<br>",
                            v3(&[p.x, p.y, p.z], 4),
                            esc(&unit),
                            mp.pivot_poses.get(k).copied().unwrap_or(0)
                        );
                    }
                    for d in &mp.pivot_distances {
                        let _ = write!(
                            s,
                            "distance pivot {} to pivot {}: <span class=\"num\">{:.4}</span>",
                            d.from, d.to, d.distance
                        );
                        if let Some(sd) = d.distance_sd {
                            let _ =
                                write!(s, " &plusmn; <span class=\"num\">{:.4}</span>", 1.96 * sd);
                        }
                        let _ = write!(s, "{} (95%)<br>", esc(&unit));
                    }
                    row(h, &format!("Pivots ({:?} frame)", r.frame), &s);
                }
                None => row(
                    h,
                    &format!("Pivot ({:?} frame)", r.frame),
                    &format!(
                        "<span class=\"num\" id=\"pivot\">{}</span>{}",
                        v3(&[r.pivot.x, r.pivot.y, r.pivot.z], 4),
                        esc(&unit)
                    ),
                ),
            }
            match &r.tip_ellipsoid {
                Some(e) => {
                    let mut s = format!(
                        "semi-axes <span class=\"num\" id=\"semi-axes\">{}</span>{}; directions (tool frame):",
                        n3(&e.semi_axes),
                        esc(&unit)
                    );
                    for a in &e.axes {
                        let _ = write!(s, " <span class=\"num\">[{}]</span>", v3(a, 3));
                    }
                    row(h, "Tip 95% ellipsoid", &s);
                }
                None => row(
                    h,
                    "Tip 95% ellipsoid",
                    "not estimable (no residual degrees of freedom)",
                ),
            }
            if let Some(line) = crate::output::covers_line(r) {
                let _ = writeln!(
                    h,
                    "<tr><th>What it covers</th><td id=\"covers\">The ellipsoid {}</td></tr>",
                    esc(&line)
                );
            }
            let figs = format!(
                "rms_component <span class=\"num\">{}</span>, rms_distance <span class=\"num\">{}</span>, mean_distance <span class=\"num\">{}</span>, max_distance <span class=\"num\">{}</span>{}",
                num(r.rms_component),
                num(r.rms_distance),
                num(r.mean_distance),
                num(r.max_distance),
                esc(&unit)
            );
            row(h, "Error figures", &figs);
            if let Some(s) = r.orientation_spread_deg {
                row(
                    h,
                    "Orientation spread",
                    &format!("{s:.1} deg (RMS angle of the poses from their mean orientation)"),
                );
            }
            if let Some(n) = &r.noise_model {
                row(
                    h,
                    "Fitted noise",
                    &format!(
                        "translation sd {}{} per coordinate, rotation sd {} deg",
                        num(n.trans_sd),
                        esc(&unit),
                        num(n.rot_sd_deg)
                    ),
                );
            }
            let warnings = if r.warnings.is_empty() {
                "none".to_string()
            } else {
                let items: String = r
                    .warnings
                    .iter()
                    .map(|w| format!("<li>{}</li>", esc(&warning_text(w))))
                    .collect();
                format!("<ul class=\"warnings\">{items}</ul>")
            };
            row(h, "Warnings", &warnings);
        }
        Shown::Refused { message, .. } => {
            row(h, "Tip", "none: the calibration was refused");
            row(h, "Why", &esc(message));
        }
    }
    let mut input = esc(ctx.input);
    if ctx.live {
        input += " (live)";
    }
    row(h, "Input", &input);
    row(h, "Format", &esc(&ctx.description));
    row(
        h,
        "Tool",
        &esc(ctx.tool.unwrap_or(if ctx.live {
            "as named by the source"
        } else {
            "not named (the file's one tool)"
        })),
    );
    row(h, "Reference", &esc(ctx.reference.unwrap_or("none")));
    let mut poses = format!("{} read", data.total);
    match shown {
        Shown::Calibrated(r) => {
            let _ = write!(poses, ", {} used", r.poses_used);
            let skipped: usize = r.skipped.values().sum();
            let _ = write!(poses, ", {skipped} skipped");
            for (reason, n) in &r.skipped {
                let _ = write!(poses, " ({n} {reason})");
            }
            let _ = write!(poses, ", {} rejected", r.poses_rejected);
            if r.poses_trimmed > 0 {
                let _ = write!(poses, ", {} cut away as motion", r.poses_trimmed);
            }
        }
        Shown::Refused { .. } => {
            let _ = write!(poses, ", {} usable", data.usable);
            let skipped: usize = data.skipped.values().sum();
            let _ = write!(poses, ", {skipped} skipped");
            for (reason, n) in &data.skipped {
                let _ = write!(poses, " ({n} {reason})");
            }
        }
    }
    row(h, "Poses", &esc(&poses));
    row(h, "Duration", &duration(data));
    let method = match shown {
        Shown::Calibrated(r) => format!("{} (robust step: {})", r.method.name(), r.robust.name()),
        Shown::Refused { .. } => ctx.method.clone(),
    };
    row(h, "Method", &esc(&method));
    row(
        h,
        "pivotcal version",
        esc(env!("CARGO_PKG_VERSION")).as_str(),
    );
    let _ = writeln!(h, "</table>");
}

/// The recording's duration, from its time column.
fn duration(data: &ReportData) -> String {
    match data.time_span {
        Some((a, b)) if a.abs() < 1e5 => format!("{:.2} s (time {a:.3} s to {b:.3} s)", b - a),
        Some((a, b)) => format!("{:.2} s", b - a),
        None => "unknown (no time column)".to_string(),
    }
}

/// The one-line verdict and its class.
fn verdict(shown: &Shown, unit: &str) -> (&'static str, String) {
    match shown {
        Shown::Refused { reason, .. } => ("refused", format!("Refused: {reason}")),
        Shown::Calibrated(r) => {
            if let Some(LimitFailure::RmsDistance { value, limit }) = r.limit_failures.first() {
                return (
                    "check",
                    format!("Check: rms_distance {value:.4}{unit} exceeds the limit {limit}{unit}"),
                );
            }
            if let Some(first) = r.warnings.first() {
                let n = r.warnings.len();
                let more = if n > 1 {
                    format!(" (and {} more below)", n - 1)
                } else {
                    String::new()
                };
                return (
                    "check",
                    format!("Check the warnings: {}{more}", warning_text(first)),
                );
            }
            let radius = r
                .tip_ellipsoid
                .as_ref()
                .map(|e| format!(", 95% radius {}{unit}", num(e.semi_axes[0])))
                .unwrap_or_default();
            (
                "good",
                format!("Good: no warnings; {} poses used{radius}", r.poses_used),
            )
        }
    }
}

/// A refusal's reason in a few words: the sentence of the estimation error up to its
/// details.
pub fn short_reason(e: &pivotcal_core::CalibrationError) -> String {
    let text = e.to_string();
    let cut = [": ", " (", ". "]
        .iter()
        .filter_map(|p| text.find(p))
        .min()
        .unwrap_or(text.len());
    text[..cut].to_string()
}

/// The current UTC time, `YYYY-MM-DD HH:MM UTC`.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02} UTC",
        rem / 3600,
        rem % 3600 / 60
    )
}

/// Draws into an SVG string of `size` px.
fn svg(
    size: (u32, u32),
    draw: impl FnOnce(DrawingArea<SVGBackend, plotters::coord::Shift>) -> Draw,
) -> Draw<String> {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, size).into_drawing_area();
        root.fill(&WHITE).map_err(fail)?;
        draw(root.clone())?;
        root.present().map_err(fail)?;
    }
    Ok(s)
}

fn text_style(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().into()
}

/// The x axis of the plots over time: seconds from the first record when every record
/// carries a time (the columns placed at their records' times), else the input index.
struct TimeAxis<'a> {
    total: usize,
    columns: usize,
    /// The first record's time and each column's first and last time.
    times: Option<(f64, &'a [(f64, f64)])>,
    /// Whether the recording has a time column at all.
    has_time: bool,
    data: &'a ReportData,
}

impl<'a> TimeAxis<'a> {
    /// The axis of `columns` columns over the records of `data`.
    fn new(data: &'a ReportData, columns: usize) -> Self {
        let times = match (&data.column_times, data.time_span) {
            (Some(t), Some((start, end))) if t.len() == columns && end > start => {
                Some((start, t.as_slice()))
            }
            _ => None,
        };
        TimeAxis {
            total: data.total.max(1),
            columns: columns.max(1),
            times,
            has_time: data.time_span.is_some(),
            data,
        }
    }

    /// Whether the axis is time.
    fn is_time(&self) -> bool {
        self.times.is_some()
    }

    /// The end of the axis.
    fn end(&self) -> f64 {
        match self.times {
            Some((start, t)) => {
                let last = t.last().map_or(start, |c| c.1) - start;
                // Half a record's interval past the last one, as the index axis has.
                last + 0.5 * last / (self.total.max(2) - 1) as f64
            }
            None => self.total as f64,
        }
    }

    /// The middle of column `c` and its half-width (at least half a column's share).
    fn column(&self, c: usize) -> (f64, f64) {
        let share = 0.5 * self.end() / self.columns as f64;
        match self.times {
            Some((start, t)) => {
                let (a, b) = t[c.min(t.len() - 1)];
                (0.5 * (a + b) - start, (0.5 * (b - a)).max(share))
            }
            None => (
                (c as f64 + 0.5) * self.total as f64 / self.columns as f64,
                share,
            ),
        }
    }

    /// Where the record of input index `index` lies (an index past the last is the
    /// axis's end).
    fn index(&self, index: usize) -> f64 {
        match self.times {
            Some((start, _)) if index < self.total => {
                self.data.time_of(index).map_or(0.0, |t| t - start)
            }
            Some(_) => self.end(),
            None => index as f64,
        }
    }

    /// The axis label, saying which it is.
    fn desc(&self) -> String {
        match (self.times, self.has_time) {
            (Some(_), _) => "time from the first record (s)".to_string(),
            (None, true) => {
                "pose (input index: the recording's times do not increase throughout)".to_string()
            }
            (None, false) => "pose (input index: the recording has no time column)".to_string(),
        }
    }

    /// A tick label.
    fn tick(&self, v: f64) -> String {
        if self.is_time() {
            tick(v, self.end())
        } else {
            format!("{v:.0}")
        }
    }
}

fn residual_figure(res: &Residuals, data: &ReportData, u: &str) -> Draw<Figure> {
    let axis = TimeAxis::new(data, res.columns.len());
    let columns = res.columns.len().max(1);
    let max_of = |f: &dyn Fn(&pivotcal_engine::report_data::Column) -> f64| {
        res.columns.iter().map(f).fold(0.0f64, f64::max)
    };
    let used_max = max_of(&|c| if c.used.is_empty() { 0.0 } else { c.used.max });
    let all_max = max_of(&|c| {
        [c.used, c.rejected, c.trimmed]
            .iter()
            .filter(|s| !s.is_empty())
            .map(|s| s.max)
            .fold(0.0, f64::max)
    });
    let nominal = used_max.max(res.limit.map_or(0.0, |l| 1.25 * l));
    let top = if all_max <= 3.0 * nominal {
        all_max.max(nominal) * 1.06
    } else {
        3.0 * nominal
    };
    let top = if top > 0.0 && top.is_finite() {
        top
    } else {
        1.0
    };
    let clipped = all_max > top;
    let dense = data.total > 2 * columns;
    let limit = res.limit;
    let svg = svg((WIDTH, 380), |root| {
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .margin_right(20)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(0f64..axis.end(), 0f64..top)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc(axis.desc())
            .y_desc(format!("tip-to-pivot distance |r| ({u})"))
            .label_style(text_style(14))
            .axis_desc_style(text_style(15))
            .light_line_style(WHITE)
            .bold_line_style(LIGHT)
            .x_label_formatter(&|v| axis.tick(*v))
            .y_label_formatter(&|v| tick(*v, top))
            .draw()
            .map_err(fail)?;
        let clamp = |y: f64| y.min(top);
        // Skipped records: grey ticks along the bottom.
        let tick = top * 0.025;
        let skipped: Vec<usize> = (0..res.columns.len())
            .filter(|&c| res.columns[c].skipped > 0)
            .collect();
        if !skipped.is_empty() {
            chart
                .draw_series(skipped.iter().map(|&c| {
                    let (x, w) = axis.column(c);
                    Rectangle::new([(x - w, 0.0), (x + w, tick)], GREY.filled())
                }))
                .map_err(fail)?
                .label("records skipped (invalid status or repeats)")
                .legend(|(x, y)| Rectangle::new([(x, y - 4), (x + 16, y + 4)], GREY.filled()));
        }
        // Used poses: the lowest-to-highest band of each column.
        let used: Vec<(f64, f64, f64)> = res
            .columns
            .iter()
            .enumerate()
            .filter(|(_, c)| !c.used.is_empty())
            .map(|(k, c)| (axis.column(k).0, c.used.min, clamp(c.used.max)))
            .collect();
        let band_label = if dense {
            "poses used: lowest to highest in each pixel column"
        } else {
            "poses used"
        };
        if dense {
            chart
                .draw_series(used.iter().map(|&(x, lo, hi)| {
                    PathElement::new(vec![(x, lo), (x, hi)], BLUE.mix(0.55).stroke_width(2))
                }))
                .map_err(fail)?
                .label(band_label)
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 16, y + 5)], BLUE.mix(0.55).filled())
                });
            let rms: Vec<(f64, f64)> = res
                .columns
                .iter()
                .enumerate()
                .filter(|(_, c)| !c.used.is_empty())
                .map(|(k, c)| (axis.column(k).0, clamp(c.used.rms())))
                .collect();
            chart
                .draw_series(LineSeries::new(rms, DARK_BLUE.stroke_width(1)))
                .map_err(fail)?
                .label("RMS distance in each pixel column")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], DARK_BLUE));
        } else {
            chart
                .draw_series(
                    used.iter()
                        .map(|&(x, _, hi)| Circle::new((x, hi), 2, BLUE.mix(0.8).filled())),
                )
                .map_err(fail)?
                .label(band_label)
                .legend(|(x, y)| Circle::new((x + 8, y), 3, BLUE.filled()));
            // Columns holding two poses: the lower one too.
            chart
                .draw_series(
                    used.iter()
                        .filter(|(_, lo, hi)| lo < hi)
                        .map(|&(x, lo, _)| Circle::new((x, lo), 2, BLUE.mix(0.8).filled())),
                )
                .map_err(fail)?;
        }
        let marks = |pick: &dyn Fn(
            &pivotcal_engine::report_data::Column,
        ) -> pivotcal_engine::report_data::Span| {
            res.columns
                .iter()
                .enumerate()
                .filter(|(_, c)| !pick(c).is_empty())
                .map(|(k, c)| (axis.column(k).0, pick(c)))
                .collect::<Vec<_>>()
        };
        for (spans, colour, label) in [
            (
                marks(&|c| c.trimmed),
                ORANGE,
                "cut away as motion (not used)",
            ),
            (marks(&|c| c.rejected), RED_, "rejected as slips (not used)"),
        ] {
            if spans.is_empty() {
                continue;
            }
            chart
                .draw_series(spans.iter().filter(|(_, s)| s.min < s.max).map(|(x, s)| {
                    PathElement::new(
                        vec![(*x, clamp(s.min)), (*x, clamp(s.max))],
                        colour.stroke_width(2),
                    )
                }))
                .map_err(fail)?;
            chart
                .draw_series(
                    spans
                        .iter()
                        .filter(|(_, s)| s.max > top)
                        .map(|(x, _)| TriangleMarker::new((*x, top * 0.985), 6, colour.filled())),
                )
                .map_err(fail)?;
            chart
                .draw_series(
                    spans
                        .iter()
                        .filter(|(_, s)| s.max <= top)
                        .map(|(x, s)| Circle::new((*x, s.max), 3, colour.filled())),
                )
                .map_err(fail)?
                .label(label)
                .legend(move |(x, y)| Circle::new((x + 8, y), 4, colour.filled()));
        }
        if let Some(l) = limit.filter(|&l| l < top) {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(0.0, l), (axis.end(), l)],
                    8,
                    5,
                    RED_.stroke_width(2),
                ))
                .map_err(fail)?
                .label(format!(
                    "noise model's {:.1}% limit ({l:.3} {u})",
                    LIMIT_LEVEL * 100.0
                ))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RED_.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(GREY)
            .label_font(text_style(13))
            .draw()
            .map_err(fail)?;
        Ok(())
    })?;
    let any = |f: &dyn Fn(&pivotcal_engine::report_data::Column) -> bool| res.columns.iter().any(f);
    let mut caption = match res.basis {
        Basis::Calibration => {
            let mut c = "Each pose's distance from the pivot with the calibrated tip.".to_string();
            if limit.is_some() {
                c += " Clean pivoting stays below the red dashed line (the fitted noise model puts 99.9% of distances below it).";
            } else {
                c += " Look for jumps or drifts (a slipping tip, a moving divot).";
            }
            if any(&|c| !c.rejected.is_empty()) {
                c += " Red points were rejected as slips.";
            }
            if any(&|c| !c.trimmed.is_empty()) {
                c += " Orange points were cut away as motion (between divots, or before and after the pivoting).";
            }
            c
        }
        Basis::StoredTip { from_stored_pivot } => {
            let mut c = if from_stored_pivot {
                "Each pose's distance, with the stored tip, from the stored pivot (checked in the same divot, not moved since the calibration)."
            } else {
                "Each pose's distance, with the stored tip, from the divot (the point the stored tip fits best)."
            }
            .to_string();
            if limit.is_some() {
                c += " An unchanged tip stays below the red dashed line (this recording's own noise puts 99.9% of distances below it); a moved tip lifts the distances where the tool tilted most.";
            } else {
                c += " The recording gives no noise level to compare them with.";
            }
            c
        }
        _ => "Each pose's distance under the plain least-squares fit of every pose, which the robust step then refused: distances far above the tracker's noise, or in groups, mean the poses do not share one pivot (a second divot, or slips).".to_string(),
    };
    if clipped {
        let _ = write!(
            caption,
            " The axis is cut at {top:.3} {u}: triangles at the top mark poses beyond it (up to {all_max:.3} {u})."
        );
    }
    let title = match res.basis {
        Basis::Calibration => "Residual per pose over time".to_string(),
        Basis::StoredTip { .. } => "Residual per pose over time against the stored tip".to_string(),
        _ => "Residual per pose over time (plain least squares; refused)".to_string(),
    };
    Ok(Figure {
        id: "fig-residuals",
        title,
        svg,
        caption,
    })
}

fn histogram_figure(res: &Residuals, u: &str) -> Draw<Figure> {
    let h = &res.histogram;
    let bins = h.used.len().max(1);
    let range = h.width * bins as f64;
    let n_used: u64 = h.used.iter().sum::<u64>() + h.used_beyond;
    let expected = |x: f64| -> f64 {
        res.model.map_or(0.0, |m| {
            n_used as f64 * (m.cdf(x + h.width / 2.0) - m.cdf((x - h.width / 2.0).max(0.0)))
        })
    };
    let curve: Vec<(f64, f64)> = (0..=240)
        .map(|k| {
            let x = range * k as f64 / 240.0;
            (x, expected(x))
        })
        .collect();
    let top_bar = h
        .used
        .iter()
        .zip(&h.not_used)
        .map(|(a, b)| a + b)
        .max()
        .unwrap_or(0) as f64;
    let top_curve = curve.iter().map(|p| p.1).fold(0.0, f64::max);
    let top = (top_bar.max(top_curve) * 1.12).max(1.0);
    let svg = svg((WIDTH, 340), |root| {
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .margin_right(20)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(0f64..range, 0f64..top)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc(format!("tip-to-pivot distance |r| ({u})"))
            .x_label_formatter(&|v| tick(*v, range))
            .y_desc("poses per bin")
            .y_labels((top.floor() as usize + 1).min(10))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style(text_style(14))
            .axis_desc_style(text_style(15))
            .light_line_style(WHITE)
            .bold_line_style(LIGHT)
            .draw()
            .map_err(fail)?;
        chart
            .draw_series(
                h.used
                    .iter()
                    .enumerate()
                    .filter(|(_, &c)| c > 0)
                    .map(|(k, &c)| {
                        let x0 = k as f64 * h.width;
                        Rectangle::new(
                            [(x0, 0.0), (x0 + h.width, c as f64)],
                            BLUE.mix(0.6).filled(),
                        )
                    }),
            )
            .map_err(fail)?
            .label("poses used")
            .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], BLUE.mix(0.6).filled()));
        if h.not_used.iter().any(|&c| c > 0) {
            chart
                .draw_series(h.not_used.iter().enumerate().filter(|(_, &c)| c > 0).map(
                    |(k, &c)| {
                        let x0 = k as f64 * h.width;
                        let base = h.used[k] as f64;
                        Rectangle::new(
                            [(x0, base), (x0 + h.width, base + c as f64)],
                            RED_.mix(0.7).filled(),
                        )
                    },
                ))
                .map_err(fail)?
                .label("rejected or cut away (stacked)")
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 16, y + 5)], RED_.mix(0.7).filled())
                });
        }
        if let Some(m) = &res.model {
            let label = if m.fitted {
                "expected from the fitted noise model"
            } else if matches!(res.basis, Basis::StoredTip { .. }) {
                "expected from this recording's noise (unchanged tip)"
            } else {
                "expected from the residual variance (isotropic noise)"
            };
            chart
                .draw_series(LineSeries::new(curve.clone(), BLACK.stroke_width(2)))
                .map_err(fail)?
                .label(label)
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(2))
                });
        }
        if let Some(l) = res.limit.filter(|&l| l < range) {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(l, 0.0), (l, top)],
                    8,
                    5,
                    RED_.stroke_width(2),
                ))
                .map_err(fail)?
                .label(format!("{:.1}% limit", LIMIT_LEVEL * 100.0))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RED_.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(GREY)
            .label_font(text_style(13))
            .draw()
            .map_err(fail)?;
        Ok(())
    })?;
    let mut caption = if matches!(res.basis, Basis::StoredTip { .. }) {
        if res.model.is_some() {
            "With an unchanged tip the bars follow the black curve (the distances this recording's noise alone gives); bars beyond it mean the stored tip no longer fits the pivoting.".to_string()
        } else {
            "The distances with the stored tip; the recording gives no noise level to compare them with.".to_string()
        }
    } else if res.model.is_some() {
        "The bars should follow the black curve (the distances the fitted noise would give); a long tail or a second hump means slips or a moving divot.".to_string()
    } else {
        "The distances under the refused plain least-squares fit: one hump is noise, a second hump or a long tail means slips or a second divot.".to_string()
    };
    if h.used_beyond + h.not_used_beyond > 0 {
        let _ = write!(
            caption,
            " Beyond the axis ({range:.3} {u}): {} used and {} rejected or cut away.",
            h.used_beyond, h.not_used_beyond
        );
    }
    Ok(Figure {
        id: "fig-histogram",
        title: if matches!(res.basis, Basis::StoredTip { .. }) {
            "Residual histogram against the stored tip".to_string()
        } else if res.model.is_some() {
            "Residual histogram against the noise model".to_string()
        } else {
            "Residual histogram (plain least squares; refused)".to_string()
        },
        svg,
        caption,
    })
}

/// Equal-area radius of a tilt (degrees).
fn rho(tilt_deg: f64) -> f64 {
    2.0 * (tilt_deg.to_radians() / 2.0).sin()
}

/// Tilt (degrees) of an equal-area radius.
fn tilt_of(rho: f64) -> f64 {
    (2.0 * (rho / 2.0).clamp(-1.0, 1.0).asin()).to_degrees()
}

fn tool_axis_name(v: &[f64; 3]) -> String {
    let names = ["X", "Y", "Z"];
    let k = (0..3)
        .max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()))
        .unwrap_or(0);
    let sign = if v[k] < 0.0 { "-" } else { "+" };
    if v[k].abs() > 0.99 {
        format!("tool {sign}{}", names[k])
    } else {
        format!("tool [{}]", v3(v, 2))
    }
}

/// A shade of blue for a cell holding `count` of at most `max` poses (log scale).
fn density(count: u32, max: u32) -> RGBColor {
    let t = if max > 1 {
        ((count as f64).ln() / (max as f64).ln()).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let t = 0.2 + 0.65 * t;
    let lerp = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * t).round() as u8;
    RGBColor(lerp(222, 8), lerp(235, 48), lerp(247, 107))
}

fn coverage_figure(c: &Coverage, refused: bool) -> Draw<Figure> {
    let view_tilt = [30.0, 45.0, 60.0, 90.0]
        .into_iter()
        .find(|&t| t >= c.max_tilt_deg.max(TILT_TARGET_DEG) + 2.0)
        .unwrap_or(90.0);
    let r_max = rho(view_tilt);
    let view = r_max * 1.22;
    let g = c.grid;
    let h = 2.0 * std::f64::consts::SQRT_2 / g as f64;
    // Merge the fine cells into 15 to 49 across the view, fewer for fewer poses, in odd
    // blocks centred on the middle cell (the mean direction).
    let across = ((c.poses as f64).sqrt() * 1.2).clamp(14.0, 48.0);
    let mut factor = ((2.0 * r_max / h) / across).ceil().max(1.0) as usize;
    if factor.is_multiple_of(2) {
        factor += 1;
    }
    let centre = g / 2;
    let off = (factor / 2 + factor - centre % factor) % factor;
    let coarse = (g + off).div_ceil(factor);
    let mut merged = vec![0u32; coarse * coarse];
    for j in 0..g {
        for i in 0..g {
            merged[((j + off) / factor) * coarse + (i + off) / factor] += c.cells[j * g + i];
        }
    }
    let max = merged.iter().copied().max().unwrap_or(0);
    let needs = c.needs_tilt();
    let axis_name = tool_axis_name(&c.axis);
    let zero_name = tool_axis_name(&c.azimuth_zero);
    let what = match c.axis_kind {
        AxisKind::Tip => format!("the tip direction ({axis_name})"),
        AxisKind::Shaft => format!("the measured shaft ({axis_name})"),
        AxisKind::RotationAxis => format!("{axis_name}, the one axis the tool turned about"),
        _ => format!("{axis_name}, the direction the motion shows worst"),
    };
    let rings: Vec<f64> = [15.0, 30.0, 45.0, 60.0, 90.0]
        .into_iter()
        .filter(|&t| t <= view_tilt)
        .collect();
    let mut keys: Vec<f64> = rings.iter().flat_map(|&t| [-rho(t), rho(t)]).collect();
    keys.push(0.0);
    keys.sort_by(f64::total_cmp);
    let svg = svg((WIDTH, 470), |root| {
        let (left, right) = root.split_horizontally(470);
        let mut chart = ChartBuilder::on(&left)
            .margin(8)
            .caption(format!("Where {} pointed", short(&what)), text_style(15))
            .x_label_area_size(44)
            .y_label_area_size(58)
            .build_cartesian_2d(-view..view, -view..view)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(0)
            .y_labels(0)
            .x_desc(format!("tilt (deg) towards azimuth 180 | 0 ({zero_name})"))
            .y_desc("tilt (deg) towards azimuth 270 | 90")
            .axis_desc_style(text_style(13))
            .draw()
            .map_err(fail)?;
        // Tilt scale along the axes, at the rings (equal-area: not evenly spaced).
        for &k in &keys {
            let label = format!("{:.0}°", tilt_of(k.abs()));
            chart
                .draw_series(std::iter::once(Text::new(
                    label.clone(),
                    (k, -view),
                    text_style(12).pos(Pos::new(HPos::Center, VPos::Bottom)),
                )))
                .map_err(fail)?;
            if k != 0.0 {
                chart
                    .draw_series(std::iter::once(Text::new(
                        label,
                        (-view, k),
                        text_style(12).pos(Pos::new(HPos::Left, VPos::Center)),
                    )))
                    .map_err(fail)?;
            }
        }
        // Sectors still to tilt towards: orange wedges from the target ring outwards.
        let r_in = rho(TILT_TARGET_DEG);
        let wedge = |k: usize| {
            let a0 = k as f64 / SECTORS as f64 * std::f64::consts::TAU;
            let a1 = (k + 1) as f64 / SECTORS as f64 * std::f64::consts::TAU;
            let mut pts = Vec::new();
            for s in 0..=8 {
                let a = a0 + (a1 - a0) * s as f64 / 8.0;
                pts.push((r_max * a.cos(), r_max * a.sin()));
            }
            for s in (0..=8).rev() {
                let a = a0 + (a1 - a0) * s as f64 / 8.0;
                pts.push((r_in * a.cos(), r_in * a.sin()));
            }
            Polygon::new(pts, ORANGE.mix(0.25).filled())
        };
        if !needs.is_empty() {
            chart
                .draw_series(needs.iter().map(|&k| wedge(k)))
                .map_err(fail)?
                .label("to tilt this way")
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 16, y + 5)], ORANGE.mix(0.4).filled())
                });
        }
        // The poses: cells shaded by count.
        let cell = h * factor as f64;
        let origin = -std::f64::consts::SQRT_2 - off as f64 * h;
        let cells: Vec<(usize, usize, u32)> = (0..coarse)
            .flat_map(|j| (0..coarse).map(move |i| (i, j)))
            .map(|(i, j)| (i, j, merged[j * coarse + i]))
            .filter(|&(i, j, n)| {
                let cx = origin + (i as f64 + 0.5) * cell;
                let cy = origin + (j as f64 + 0.5) * cell;
                n > 0 && cx.abs() < view && cy.abs() < view
            })
            .collect();
        chart
            .draw_series(cells.iter().map(|&(i, j, n)| {
                let x0 = (origin + i as f64 * cell).max(-view);
                let y0 = (origin + j as f64 * cell).max(-view);
                let x1 = (origin + (i + 1) as f64 * cell).min(view);
                let y1 = (origin + (j + 1) as f64 * cell).min(view);
                Rectangle::new([(x0, y0), (x1, y1)], density(n, max).filled())
            }))
            .map_err(fail)?
            .label("poses (darker: more)")
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 5), (x + 16, y + 5)], density(max, max).filled())
            });
        // Rings of equal tilt and spokes of azimuth.
        let ring = |t: f64| {
            (0..=120)
                .map(|k| {
                    let a = k as f64 / 120.0 * std::f64::consts::TAU;
                    (rho(t) * a.cos(), rho(t) * a.sin())
                })
                .collect::<Vec<_>>()
        };
        chart
            .draw_series((0..SECTORS).map(|k| {
                let a = k as f64 / SECTORS as f64 * std::f64::consts::TAU;
                PathElement::new(
                    vec![(0.0, 0.0), (r_max * a.cos(), r_max * a.sin())],
                    GREY.mix(0.35),
                )
            }))
            .map_err(fail)?;
        for &t in &rings {
            if t == TILT_TARGET_DEG {
                continue;
            }
            chart
                .draw_series(std::iter::once(PathElement::new(
                    ring(t),
                    GREY.stroke_width(1),
                )))
                .map_err(fail)?;
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                ring(TILT_TARGET_DEG),
                ORANGE.stroke_width(2),
            )))
            .map_err(fail)?
            .label(format!("{TILT_TARGET_DEG:.0}° target tilt"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], ORANGE.stroke_width(2)));
        for (deg, anchor) in [
            (0.0, Pos::new(HPos::Left, VPos::Center)),
            (90.0, Pos::new(HPos::Center, VPos::Bottom)),
            (180.0, Pos::new(HPos::Right, VPos::Center)),
            (270.0, Pos::new(HPos::Center, VPos::Top)),
        ] {
            let a = f64::to_radians(deg);
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("az {deg:.0}"),
                    (r_max * 1.03 * a.cos(), r_max * 1.03 * a.sin()),
                    text_style(12).color(&GREY).pos(anchor),
                )))
                .map_err(fail)?;
        }
        if c.axis_kind == AxisKind::RotationAxis || c.max_tilt_deg < 1.0 {
            chart
                .draw_series(std::iter::once(Circle::new(
                    (0.0, 0.0),
                    8,
                    RED_.stroke_width(2),
                )))
                .map_err(fail)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    "every pose pointed here",
                    (r_max * 0.05, -r_max * 0.08),
                    text_style(14)
                        .color(&RED_)
                        .pos(Pos::new(HPos::Left, VPos::Top)),
                )))
                .map_err(fail)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(GREY)
            .label_font(text_style(12))
            .draw()
            .map_err(fail)?;
        // The spin about the followed direction.
        let top = (c.spin.iter().copied().max().unwrap_or(0) as f64 * 1.12).max(1.0);
        let mut spin = ChartBuilder::on(&right)
            .margin(10)
            .margin_left(24)
            .margin_right(20)
            .caption(format!("Spin about {axis_name}"), text_style(15))
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(-180f64..180f64, 0f64..top)
            .map_err(fail)?;
        spin.configure_mesh()
            .x_desc("spin from the mean orientation (deg)")
            .y_desc("poses per 10 deg")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style(text_style(13))
            .axis_desc_style(text_style(14))
            .light_line_style(WHITE)
            .bold_line_style(LIGHT)
            .x_labels(9)
            .draw()
            .map_err(fail)?;
        let w = 360.0 / SPIN_BINS as f64;
        spin.draw_series(
            c.spin
                .iter()
                .enumerate()
                .filter(|(_, &n)| n > 0)
                .map(|(k, &n)| {
                    let x0 = -180.0 + k as f64 * w;
                    Rectangle::new([(x0, 0.0), (x0 + w, n as f64)], BLUE.mix(0.6).filled())
                }),
        )
        .map_err(fail)?;
        Ok(())
    })?;
    let mut caption = if refused && c.axis_kind == AxisKind::RotationAxis {
        format!("Left: where {what} pointed, on an equal-area map of the hemisphere: it never moved, because the tool only turned about it (right: how far). Tilt the tool 20-40 degrees in every direction about its tip.")
    } else if needs.is_empty() {
        format!("Left: where {what} pointed, on an equal-area map of the hemisphere around its mean direction (rings of equal tilt; equal areas hold equal shares of directions). Good coverage fills a disc out to 20-40 degrees. Right: the spin about it.")
    } else if needs.len() == SECTORS {
        format!("Left: where {what} pointed, on an equal-area map of the hemisphere. No direction reached {TILT_TARGET_DEG:.0} degrees of tilt: tilt further, in every direction (orange). Right: the spin about it.")
    } else {
        format!("Left: where {what} pointed, on an equal-area map of the hemisphere. Orange wedges are directions that did not reach {TILT_TARGET_DEG:.0} degrees of tilt: tilt the tool that way too. Right: the spin about it.")
    };
    if c.beyond_horizon > 0 {
        let _ = write!(
            caption,
            " {} poses were tilted more than 90 degrees (not drawn).",
            c.beyond_horizon
        );
    }
    Ok(Figure {
        id: "fig-coverage",
        title: "Orientation coverage".to_string(),
        svg,
        caption,
    })
}

fn short(what: &str) -> String {
    what.split(" (")
        .next()
        .unwrap_or(what)
        .split(',')
        .next()
        .unwrap_or(what)
        .to_string()
}

/// What the three projections of an ellipsoid mark besides its outline.
struct Marks<'a> {
    /// The ellipsoid's centre (tool frame, relative to the plots' origin).
    centre: Vector3<f64>,
    /// What the axes measure ("offset", "change of the tip").
    quantity: &'a str,
    /// A radius about the origin to draw (a tolerance).
    circle: Option<f64>,
}

/// An ellipsoid (semi-axes and their tool-frame directions) seen along each tool axis:
/// three panels, each the ellipse of its shadow, the origin marked with a cross and
/// the centre with a dot when it is elsewhere.
fn projections(e: &pivotcal_engine::EllipsoidReport, marks: &Marks, u: &str) -> Draw<String> {
    // P = A diag(s^2) A^T; the shadow on a coordinate plane is the ellipse of P's 2x2
    // block.
    let a = Matrix3::from_columns(&[
        Vector3::from(e.axes[0]),
        Vector3::from(e.axes[1]),
        Vector3::from(e.axes[2]),
    ]);
    let s2 = Matrix3::from_diagonal(&Vector3::from(e.semi_axes).map(|s| s * s));
    let p = a * s2 * a.transpose();
    let c = marks.centre;
    let largest = e.semi_axes.iter().copied().fold(0.0, f64::max);
    let extent = (0..3)
        .map(|k| c[k].abs() + largest)
        .fold(largest, f64::max)
        .max(marks.circle.unwrap_or(0.0))
        * 1.25;
    let extent = if extent > 0.0 && extent.is_finite() {
        extent
    } else {
        1.0
    };
    let names = ["X", "Y", "Z"];
    let planes = [(0usize, 1usize, 2usize), (0, 2, 1), (1, 2, 0)];
    svg((WIDTH, 350), |root| {
        let panels = root.split_evenly((1, 3));
        for (panel, &(i, j, k)) in panels.iter().zip(&planes) {
            let block = Matrix2::new(p[(i, i)], p[(i, j)], p[(j, i)], p[(j, j)]);
            let l = block
                .cholesky()
                .map(|c| c.l())
                .unwrap_or_else(Matrix2::zeros);
            let outline: Vec<(f64, f64)> = (0..=120)
                .map(|s| {
                    let t = s as f64 / 120.0 * std::f64::consts::TAU;
                    let v = l * nalgebra::Vector2::new(t.cos(), t.sin());
                    (c[i] + v.x, c[j] + v.y)
                })
                .collect();
            let mut chart = ChartBuilder::on(panel)
                .margin(8)
                .caption(
                    format!("{}-{} (seen along tool {})", names[i], names[j], names[k]),
                    text_style(14),
                )
                .x_label_area_size(44)
                .y_label_area_size(62)
                .build_cartesian_2d(-extent..extent, -extent..extent)
                .map_err(fail)?;
            chart
                .configure_mesh()
                .x_desc(format!("tool {} {} ({u})", names[i], marks.quantity))
                .y_desc(format!("tool {} {} ({u})", names[j], marks.quantity))
                .label_style(text_style(11))
                .axis_desc_style(text_style(13))
                .light_line_style(WHITE)
                .bold_line_style(LIGHT)
                .x_labels(5)
                .y_labels(5)
                .x_label_formatter(&|v| tick(*v, extent))
                .y_label_formatter(&|v| tick(*v, extent))
                .draw()
                .map_err(fail)?;
            if let Some(r) = marks.circle {
                let ring: Vec<(f64, f64)> = (0..=120)
                    .map(|s| {
                        let t = s as f64 / 120.0 * std::f64::consts::TAU;
                        (r * t.cos(), r * t.sin())
                    })
                    .collect();
                chart
                    .draw_series(DashedLineSeries::new(ring, 6, 4, RED_.stroke_width(2)))
                    .map_err(fail)?;
            }
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline.clone(),
                    BLUE.mix(0.18).filled(),
                )))
                .map_err(fail)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    outline,
                    BLUE.stroke_width(2),
                )))
                .map_err(fail)?;
            chart
                .draw_series(std::iter::once(Cross::new(
                    (0.0, 0.0),
                    5,
                    BLACK.stroke_width(2),
                )))
                .map_err(fail)?;
            if c.norm() > 0.0 {
                chart
                    .draw_series(std::iter::once(Circle::new((c[i], c[j]), 4, BLUE.filled())))
                    .map_err(fail)?;
            }
        }
        Ok(())
    })
}

fn ellipsoid_figure(e: &pivotcal_engine::EllipsoidReport, u: &str) -> Draw<Figure> {
    let marks = Marks {
        centre: Vector3::zeros(),
        quantity: "offset",
        circle: None,
    };
    let svg = projections(e, &marks, u)?;
    let caption = format!(
        "The tip's 95% confidence ellipsoid (semi-axes {:.4}, {:.4}, {:.4} {u}) seen along each tool axis, centred on the tip (+). A long thin shape means the tool was not rotated enough across that direction.",
        e.semi_axes[0], e.semi_axes[1], e.semi_axes[2]
    );
    Ok(Figure {
        id: "fig-ellipsoid",
        title: "The tip's 95% ellipsoid".to_string(),
        svg,
        caption,
    })
}

/// A tick label for an axis spanning `range`: enough decimals to tell ticks apart,
/// scientific notation for tiny ranges.
fn tick(v: f64, range: f64) -> String {
    if v.abs() <= range.abs() * 1e-9 {
        return "0".to_string();
    }
    if range.abs() < 1e-3 {
        return format!("{v:.1e}");
    }
    let decimals = (2.0 - range.abs().log10().floor()).clamp(0.0, 6.0) as usize;
    format!("{v:.decimals$}")
}

/// A number of the summary: four decimals, or three significant digits when smaller.
fn num(v: f64) -> String {
    if v == 0.0 || v.abs() >= 1e-3 || !v.is_finite() {
        format!("{v:.4}")
    } else {
        format!("{v:.3e}")
    }
}

fn segments_figure(mp: &pivotcal_engine::MultiPivotReport, data: &ReportData) -> Draw<Figure> {
    let axis = TimeAxis::new(data, data.columns());
    let k = mp.pivots.len().max(1);
    let svg = svg((WIDTH, 120 + 40 * k as u32), |root| {
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .margin_right(20)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(0f64..axis.end(), -0.5f64..(k as f64 - 0.5))
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc(axis.desc())
            .y_desc("divot (pivot index)")
            .y_labels(k)
            .y_label_formatter(&|v| {
                let r = v.round();
                if (v - r).abs() < 1e-6 && r >= 0.0 {
                    format!("pivot {r:.0}")
                } else {
                    String::new()
                }
            })
            .x_label_formatter(&|v| axis.tick(*v))
            .label_style(text_style(13))
            .axis_desc_style(text_style(14))
            .light_line_style(WHITE)
            .bold_line_style(LIGHT)
            .draw()
            .map_err(fail)?;
        chart
            .draw_series(mp.segments.iter().map(|s| {
                let y = s.pivot as f64;
                Rectangle::new(
                    [
                        (axis.index(s.first), y - 0.32),
                        (axis.index(s.last + 1), y + 0.32),
                    ],
                    DIVOT_COLOURS[s.pivot % DIVOT_COLOURS.len()].filled(),
                )
            }))
            .map_err(fail)?;
        Ok(())
    })?;
    Ok(Figure {
        id: "fig-segments",
        title: "Divots along the recording".to_string(),
        svg,
        caption: "Each bar is a stretch of poses resting in one divot, coloured by divot; the gaps are the moves between divots, left out of the fit. A divot split into many short bars means the tip did not rest still.".to_string(),
    })
}

fn layout_figure(mp: &pivotcal_engine::MultiPivotReport, u: &str) -> Draw<Figure> {
    let pts: Vec<Vector3<f64>> = mp.pivots.clone();
    let centre = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
    // The divots' best-fit plane: the two largest principal axes of their spread.
    let mut cov = Matrix3::zeros();
    for p in &pts {
        let d = p - centre;
        cov += d * d.transpose();
    }
    let eig = cov.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let e1 = eig.eigenvectors.column(order[0]).into_owned();
    let e2 = eig.eigenvectors.column(order[1]).into_owned();
    let xy: Vec<(f64, f64)> = pts
        .iter()
        .map(|p| ((p - centre).dot(&e1), (p - centre).dot(&e2)))
        .collect();
    let extent = xy
        .iter()
        .map(|(x, y)| x.abs().max(y.abs()))
        .fold(0.0, f64::max)
        .max(1e-9)
        * 1.35;
    let many = mp.pivots.len() > 4;
    let svg = svg((WIDTH, 480), |root| {
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .margin_left(200)
            .margin_right(220)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(-extent..extent, -extent..extent)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc(format!("along the divots' main axis ({u})"))
            .y_desc(format!("across it, in their plane ({u})"))
            .x_label_formatter(&|v| tick(*v, extent))
            .y_label_formatter(&|v| tick(*v, extent))
            .label_style(text_style(13))
            .axis_desc_style(text_style(14))
            .light_line_style(WHITE)
            .bold_line_style(LIGHT)
            .draw()
            .map_err(fail)?;
        for d in &mp.pivot_distances {
            if many && d.to != d.from + 1 {
                continue;
            }
            let (a, b) = (xy[d.from], xy[d.to]);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![a, b],
                    GREY.stroke_width(2),
                )))
                .map_err(fail)?;
            let mid = ((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0 + extent * 0.04);
            chart
                .draw_series(std::iter::once(Text::new(
                    match d.distance_sd {
                        Some(sd) => format!("{:.3} ± {:.3} {u}", d.distance, 1.96 * sd),
                        None => format!("{:.3} {u}", d.distance),
                    },
                    mid,
                    text_style(14).pos(Pos::new(HPos::Center, VPos::Bottom)),
                )))
                .map_err(fail)?;
        }
        for (k, p) in xy.iter().enumerate() {
            let colour = DIVOT_COLOURS[k % DIVOT_COLOURS.len()];
            chart
                .draw_series(std::iter::once(Circle::new(*p, 7, colour.filled())))
                .map_err(fail)?;
            let poses = mp.pivot_poses.get(k).copied().unwrap_or(0);
            // The largest semi-axis of the pivot's 95% ellipsoid (chi-square, 3 dof).
            let label = match mp.pivot_covariances.get(k) {
                Some(c) if c.iter().all(|x| x.is_finite()) => {
                    let largest = c.symmetric_eigen().eigenvalues.max().max(0.0);
                    format!(
                        "pivot {k} ({poses} poses, ±{:.3} {u})",
                        2.7955 * largest.sqrt()
                    )
                }
                _ => format!("pivot {k} ({poses} poses)"),
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    label,
                    (p.0, p.1 - extent * 0.06),
                    text_style(13).pos(Pos::new(HPos::Center, VPos::Top)),
                )))
                .map_err(fail)?;
        }
        Ok(())
    })?;
    Ok(Figure {
        id: "fig-divots",
        title: "Divot layout".to_string(),
        svg,
        caption: "The measured divots in their best-fit plane, with the distances between them and their 95% intervals (under each pivot: the poses used and the largest semi-axis of its 95% ellipsoid): compare them with the phantom's drawing.".to_string(),
    })
}

fn reference_figure(
    columns: &[pivotcal_engine::report_data::ReferenceColumn],
    data: &ReportData,
    u: &str,
    name: Option<&str>,
) -> Draw<Figure> {
    let axis = TimeAxis::new(data, columns.len());
    let top_d = columns
        .iter()
        .filter(|c| !c.displacement.is_empty())
        .map(|c| c.displacement.max)
        .fold(0.0, f64::max);
    let top_a = columns
        .iter()
        .filter(|c| !c.angle_deg.is_empty())
        .map(|c| c.angle_deg.max)
        .fold(0.0, f64::max);
    let svg = svg((WIDTH, 460), |root| {
        let (upper, lower) = root.split_vertically(230);
        for (area, top, desc, pick) in [
            (
                upper,
                top_d,
                format!("moved from its start ({u})"),
                (|c: &pivotcal_engine::report_data::ReferenceColumn| c.displacement) as fn(&_) -> _,
            ),
            (
                lower,
                top_a,
                "turned from its start (deg)".to_string(),
                |c: &pivotcal_engine::report_data::ReferenceColumn| c.angle_deg,
            ),
        ] {
            let top = if top > 0.0 { top * 1.1 } else { 1.0 };
            let mut chart = ChartBuilder::on(&area)
                .margin(10)
                .margin_right(20)
                .x_label_area_size(44)
                .y_label_area_size(72)
                .build_cartesian_2d(0f64..axis.end(), 0f64..top)
                .map_err(fail)?;
            chart
                .configure_mesh()
                .x_desc(axis.desc())
                .y_desc(desc)
                .y_label_formatter(&|v| tick(*v, top))
                .label_style(text_style(13))
                .axis_desc_style(text_style(14))
                .light_line_style(WHITE)
                .bold_line_style(LIGHT)
                .x_label_formatter(&|v| axis.tick(*v))
                .draw()
                .map_err(fail)?;
            let spans: Vec<(f64, pivotcal_engine::report_data::Span)> = columns
                .iter()
                .enumerate()
                .filter(|(_, c)| !pick(c).is_empty())
                .map(|(k, c)| (axis.column(k).0, pick(c)))
                .collect();
            chart
                .draw_series(spans.iter().filter(|(_, s)| s.max > s.min).map(|(x, s)| {
                    PathElement::new(vec![(*x, s.min), (*x, s.max)], BLUE.stroke_width(2))
                }))
                .map_err(fail)?;
            chart
                .draw_series(LineSeries::new(
                    spans.iter().map(|(x, s)| (*x, 0.5 * (s.min + s.max))),
                    BLUE.stroke_width(2),
                ))
                .map_err(fail)?;
        }
        Ok(())
    })?;
    let name = name.unwrap_or("the reference");
    Ok(Figure {
        id: "fig-reference",
        title: "Reference motion over time".to_string(),
        svg,
        caption: format!("How far {name} (the tracked phantom carrying the divot) moved and turned during the recording, relative to its first pose. The calibration is in its frame, so smooth motion is taken out; a sudden jump means it was bumped or poorly tracked there."),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use pivotcal_engine::report_data::column_of;

    #[test]
    fn equal_area_radius_round_trips() {
        for t in [0.0, 15.0, 30.0, 89.0] {
            assert!((tilt_of(rho(t)) - t).abs() < 1e-9);
        }
        // Equal area: the cap of tilt t has area 2 pi (1 - cos t) = pi rho^2.
        let t = 40f64.to_radians();
        let r = rho(40.0);
        assert!((2.0 * (1.0 - t.cos()) - r * r).abs() < 1e-12);
    }

    #[test]
    fn columns_cover_the_input() {
        assert_eq!(column_of(0, 820, 1_000_000), 0);
        assert_eq!(column_of(999_999, 820, 1_000_000), 819);
    }
}
