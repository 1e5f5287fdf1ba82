//! The summary of a calibration's page: the verdict in one line, then a table of the
//! tip, the pivot (or every pivot and the distances between them), the ellipsoid, the
//! error figures, the warnings, the input and the method.

use crate::page::{duration, esc, list, n3, num, row, v3};
use crate::svg::divot_colour;
use crate::text::{covers_line, pivot_radius95};
use crate::{Context, Shown};
use pivotcal_engine::{LimitFailure, MultiPivotReport, Report, ReportData};
use std::fmt::Write as _;

/// The verdict and the summary table.
pub(crate) fn summary(h: &mut String, ctx: &Context, shown: &Shown, data: &ReportData) {
    let unit = ctx
        .units
        .map(|u| format!(" {u}"))
        .unwrap_or_else(|| " (input units)".to_string());
    let (class, verdict) = verdict(ctx, shown, &unit);
    let _ = writeln!(
        h,
        "<p class=\"verdict {class}\" id=\"verdict\">{}</p>",
        esc(&verdict)
    );
    let _ = writeln!(h, "<table class=\"summary\">");
    match shown {
        Shown::Calibrated(r) => calibrated_rows(h, ctx, r, &unit),
        Shown::Refused { message, .. } => {
            row(h, "Tip", "none: the calibration was refused");
            row(h, "Why", &esc(message));
        }
    }
    input_rows(h, ctx, shown, data);
    let _ = writeln!(h, "</table>");
}

/// The rows of a calibration: the tip, the pivots, the ellipsoid, the error figures,
/// the motion and the warnings.
fn calibrated_rows(h: &mut String, ctx: &Context, r: &Report, unit: &str) {
    let tip = [r.tip.x, r.tip.y, r.tip.z];
    row(
        h,
        "Tip (tool frame)",
        &format!(
            "<span class=\"num\" id=\"tip\">{}</span>{}",
            n3(&tip),
            esc(unit)
        ),
    );
    match &r.multi_pivot {
        Some(mp) => {
            row(
                h,
                &format!("Pivots ({:?} frame)", r.frame),
                &pivots(mp, unit),
            );
            if mp.pivots.len() >= 2 {
                let name = format!("Distances between pivots ({})", unit.trim());
                row(h, &name, &distances(mp));
            }
        }
        None => row(
            h,
            &format!("Pivot ({:?} frame)", r.frame),
            &format!(
                "<span class=\"num\" id=\"pivot\">{}</span>{}",
                v3(&[r.pivot.x, r.pivot.y, r.pivot.z], 4),
                esc(unit)
            ),
        ),
    }
    ellipsoid_row(h, r, unit);
    if let Some(line) = covers_line(r, ctx.accuracy_advice) {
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
        esc(unit)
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
                esc(unit),
                num(n.rot_sd_deg)
            ),
        );
    }
    let warnings: Vec<String> = r.warnings.iter().map(ctx.warning_text).collect();
    row(h, "Warnings", &list(&warnings));
}

/// Every pivot: its coordinates, its poses and the largest semi-axis of its 95%
/// ellipsoid, the swatch its divot has in the figures.
fn pivots(mp: &MultiPivotReport, unit: &str) -> String {
    let mut s = String::from(
        "<table class=\"grid\" id=\"pivots\"><tr><th>pivot</th><th>x</th><th>y</th><th>z</th><th>poses</th><th>95% radius</th></tr>",
    );
    for (k, p) in mp.pivots.iter().enumerate() {
        let RGBColour(r, g, b) = RGBColour::of(k);
        let radius = mp
            .pivot_covariances
            .get(k)
            .and_then(pivot_radius95)
            .map_or_else(
                || "-".to_string(),
                |v| format!("<span class=\"num\">{}</span>", num(v)),
            );
        let _ = write!(
            s,
            "<tr><th><span class=\"swatch\" style=\"background:rgb({r},{g},{b})\"></span>{k}</th><td class=\"num\">{:.4}</td><td class=\"num\">{:.4}</td><td class=\"num\">{:.4}</td><td>{}</td><td>{radius}</td></tr>",
            p.x,
            p.y,
            p.z,
            mp.pivot_poses.get(k).copied().unwrap_or(0)
        );
    }
    let _ = write!(
        s,
        "</table>coordinates{}; 95% radius: the largest semi-axis of the pivot's 95% ellipsoid",
        esc(unit)
    );
    s
}

/// The distances between the pivots, a matrix labelled by pivot: the upper triangle
/// holds each distance above its 95% interval.
fn distances(mp: &MultiPivotReport) -> String {
    let n = mp.pivots.len();
    let mut s = String::from("<table class=\"grid\" id=\"distances\"><tr><th></th>");
    for to in 1..n {
        let _ = write!(s, "<th>{to}</th>");
    }
    s += "</tr>";
    for from in 0..n - 1 {
        let _ = write!(s, "<tr><th>{from}</th>");
        for to in 1..n {
            let d = mp
                .pivot_distances
                .iter()
                .find(|d| d.from == from && d.to == to);
            match d {
                Some(d) => {
                    let _ = write!(s, "<td><span class=\"num\">{:.4}</span>", d.distance);
                    if let Some(sd) = d.distance_sd {
                        let _ = write!(s, "<br>± <span class=\"num\">{:.4}</span>", 1.96 * sd);
                    }
                    s += "</td>";
                }
                None if to <= from => s += "<td class=\"self\"></td>",
                None => s += "<td>-</td>",
            }
        }
        s += "</tr>";
    }
    s += "</table>";
    if mp.pivot_distances.iter().any(|d| d.distance_sd.is_some()) {
        s += "row to column; under each distance its 95% interval (± 1.96 sd)";
    }
    s
}

/// An sRGB colour of the figures, for the page's style.
struct RGBColour(u8, u8, u8);

impl RGBColour {
    /// Divot `k`'s.
    fn of(k: usize) -> Self {
        let c = divot_colour(k);
        RGBColour(c.0, c.1, c.2)
    }
}

fn ellipsoid_row(h: &mut String, r: &Report, unit: &str) {
    match &r.tip_ellipsoid {
        Some(e) => {
            let mut s = format!(
                "semi-axes <span class=\"num\" id=\"semi-axes\">{}</span>{}; directions (tool frame):",
                n3(&e.semi_axes),
                esc(unit)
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
}

/// The input, how it was read, the poses, the duration and the method.
fn input_rows(h: &mut String, ctx: &Context, shown: &Shown, data: &ReportData) {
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
}

/// The one-line verdict and its class.
fn verdict(ctx: &Context, shown: &Shown, unit: &str) -> (&'static str, String) {
    let r = match shown {
        Shown::Refused { reason, .. } => return ("refused", format!("Refused: {reason}")),
        Shown::Calibrated(r) => r,
    };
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
            format!("Check the warnings: {}{more}", (ctx.warning_text)(first)),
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
