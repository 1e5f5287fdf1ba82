//! The page of `verify --report FILE.html`: what a person checking a stored calibration
//! needs. The summary (the stored tip, the verdict with the change, its interval and
//! the tolerance, the directions the recording saw, the stored calibration file, the
//! recording and its counts), then the calibration page's own figures drawn against the
//! stored tip: the residual of each pose over time and their histogram against the
//! recording's noise, the orientation coverage, the change's confidence region where
//! every direction was observed, and a moving reference's motion.

use crate::figures::{coverage, histogram, reference, region, residuals};
use crate::page::{duration, esc, list, n3, num, page, row, v3};
use crate::Error;
use pivotcal_core::verify::Verdict;
use pivotcal_engine::{ReportData, VerifyReport};
use std::fmt::Write as _;

/// What the page says about the stored calibration and the recording.
pub struct VerifyContext<'a> {
    /// The stored calibration file as named.
    pub calibration: &'a str,
    /// Its tip (tool frame).
    pub stored_tip: [f64; 3],
    /// Whether it holds the tip's uncertainty.
    pub stored_uncertainty: bool,
    /// The check recording as named.
    pub input: &'a str,
    /// How it was read (format, layout, tool picked).
    pub description: String,
    /// The tool asked for, if any.
    pub tool: Option<&'a str>,
    /// The moving reference, if any.
    pub reference: Option<&'a str>,
    /// Length unit where the recording or the calibration states it.
    pub units: Option<&'a str>,
    /// Whether the check is against the stored pivot.
    pub same_divot: bool,
    /// The tolerance asked for.
    pub tolerance: Option<f64>,
}

/// The outcome the page shows.
pub enum Checked<'a> {
    /// A check.
    Done(&'a VerifyReport),
    /// A refusal: its reason in a few words, and the message the command prints.
    Refused {
        /// The reason, short.
        reason: String,
        /// The whole message.
        message: &'a str,
    },
}

/// The page.
pub fn render_verify(
    ctx: &VerifyContext,
    shown: &Checked,
    data: &ReportData,
) -> Result<String, Error> {
    figures(ctx, shown, data).map_err(Error).map(|figures| {
        let mut h = String::new();
        summary(&mut h, ctx, shown, data);
        page(
            &format!("pivotcal verify: {}", ctx.input),
            "Calibration check report",
            &h,
            &figures,
        )
    })
}

fn figures(
    ctx: &VerifyContext,
    shown: &Checked,
    data: &ReportData,
) -> crate::svg::Draw<Vec<crate::page::Figure>> {
    let u = ctx.units.unwrap_or("input units");
    let mut figures = Vec::new();
    if let Some(res) = &data.residuals {
        figures.push(residuals::figure(res, data, u)?);
        figures.push(histogram::figure(res, u)?);
    }
    figures.push(coverage::figure(&data.coverage, false)?);
    if let Checked::Done(r) = shown {
        if let Some(e) = &r.region {
            figures.push(region::figure(e, r, u)?);
        }
    }
    if let Some(columns) = &data.reference {
        figures.push(reference::figure(columns, data, u, ctx.reference)?);
    }
    Ok(figures)
}

/// A length with the unit.
fn len(v: f64, unit: &str) -> String {
    format!("{}{unit}", num(v))
}

/// A number of the verdict line: four significant digits, a plain 0.
fn short(v: f64) -> String {
    if v == 0.0 {
        "0".to_string()
    } else {
        crate::text::sig(v)
    }
}

/// The one-line verdict and its class; `unit` is empty when the unit is not known.
fn verdict(shown: &Checked, unit: &str) -> (&'static str, String) {
    let r = match shown {
        Checked::Refused { reason, .. } => return ("refused", format!("Refused: {reason}")),
        Checked::Done(r) => r,
    };
    let moved = match r.interval {
        [Some(lo), Some(hi)] => format!(
            "the tip moved {}{unit} ({:.0}% interval {} to {}{unit})",
            short(r.distance),
            r.level * 100.0,
            short(lo),
            short(hi)
        ),
        _ => format!("the tip moved {}{unit}", short(r.distance)),
    };
    // The tolerance as it was given.
    let tol = r.tolerance.map(|t| format!("{t}{unit}"));
    match (r.check.verdict, tol) {
        (Verdict::Unchanged, Some(t)) => (
            "good",
            format!("Unchanged: {moved}, within the tolerance {t}"),
        ),
        (Verdict::Changed, Some(t)) => (
            "changed",
            format!("Changed: {moved}, beyond the tolerance {t}: recalibrate"),
        ),
        (Verdict::Changed, None) => (
            "changed",
            format!("Changed: {moved}; give --tolerance to judge it"),
        ),
        (Verdict::NoChangeDetected, _) => (
            "good",
            format!("No change detected: {moved}; no tolerance was given to judge it"),
        ),
        _ => {
            let why = r
                .reasons
                .first()
                .cloned()
                .unwrap_or_else(|| "the recording cannot tell".to_string());
            ("check", format!("Cannot tell: {why}"))
        }
    }
}

fn summary(h: &mut String, ctx: &VerifyContext, shown: &Checked, data: &ReportData) {
    let unit = ctx
        .units
        .map(|u| format!(" {u}"))
        .unwrap_or_else(|| " (input units)".to_string());
    let (class, line) = verdict(
        shown,
        &ctx.units.map(|u| format!(" {u}")).unwrap_or_default(),
    );
    let _ = writeln!(
        h,
        "<p class=\"verdict {class}\" id=\"verdict\">{}</p>",
        esc(&line)
    );
    let _ = writeln!(h, "<table class=\"summary\">");
    row(
        h,
        "Stored calibration",
        &format!("<span id=\"calibration\">{}</span>", esc(ctx.calibration)),
    );
    row(
        h,
        "Stored tip (tool frame)",
        &format!(
            "<span class=\"num\" id=\"stored-tip\">{}</span>{} ({})",
            n3(&ctx.stored_tip),
            esc(&unit),
            match (ctx.stored_uncertainty, matches!(shown, Checked::Done(_))) {
                (true, true) => "its uncertainty is included in the interval",
                (true, false) => "the file holds its uncertainty",
                (false, true) => "the file holds no uncertainty: taken as exact",
                (false, false) => "the file holds no uncertainty",
            }
        ),
    );
    match shown {
        Checked::Done(r) => {
            change_rows(h, ctx, r, &unit);
            direction_rows(h, r, &unit);
            row(
                h,
                if r.check.verdict == Verdict::CannotTell {
                    "Why it cannot tell"
                } else {
                    "Notes"
                },
                &list(&r.reasons),
            );
            row(
                h,
                "Recording's noise",
                &format!(
                    "sd {} per coordinate ({} degrees of freedom)",
                    esc(&len(r.noise_sd, &unit)),
                    r.dof
                ),
            );
            row(h, "Warnings", &list(&r.warnings));
        }
        Checked::Refused { message, .. } => {
            row(h, "Change of the tip", "none: the check was refused");
            row(h, "Why", &esc(message));
        }
    }
    input_rows(h, ctx, shown, data, &unit);
    let _ = writeln!(h, "</table>");
}

/// The change of the tip, what its interval covers and the tip now.
fn change_rows(h: &mut String, ctx: &VerifyContext, r: &VerifyReport, unit: &str) {
    let mut change = format!(
        "<span class=\"num\" id=\"distance\">{}</span>{}, by <span class=\"num\" id=\"change\">{}</span> (tool frame",
        num(r.distance),
        esc(unit),
        n3(&r.change)
    );
    if r.observed.len() < 3 && r.mode != "same-divot" {
        change += ", in the observed directions only";
    }
    change += ")";
    if let [Some(lo), Some(hi)] = r.interval {
        let _ = write!(
            change,
            "; {:.0}% interval <span class=\"num\" id=\"interval\">{} {}</span>{}",
            r.level * 100.0,
            num(lo),
            num(hi),
            esc(unit)
        );
    }
    row(h, "Change of the tip", &change);
    let covers = match r.tracker_accuracy {
        Some(a) => format!(
            "the interval includes the tracker's stated accuracy ({a}{} RMS, {}) for both recordings",
            ctx.units.map(|u| format!(" {u}")).unwrap_or_default(),
            r.tracker_kind.unwrap_or("optical")
        ),
        None => "the interval covers the recordings' noise only (not the tracker's systematic error: give --tracker-accuracy MM)".to_string(),
    };
    row(h, "What it covers", &esc(&covers));
    row(
        h,
        "Tip now (tool frame)",
        &format!(
            "<span class=\"num\" id=\"tip-now\">{}</span>{}",
            n3(&r.tip),
            esc(unit)
        ),
    );
}

/// The directions the recording observed a change along, and those it did not.
fn direction_rows(h: &mut String, r: &VerifyReport, unit: &str) {
    let mut seen = String::new();
    if r.mode == "same-divot" {
        seen += "every direction: the measured point is compared with the stored pivot (the same divot, not moved since the calibration)";
    } else if r.observed.is_empty() {
        seen += "none: the tool did not turn enough to see a change";
    }
    if r.mode != "same-divot" {
        for o in &r.observed {
            let _ = write!(
                seen,
                "[{}] turned {:.1} deg RMS; sd of the change along it {}<br>",
                v3(&o.direction, 3),
                o.rotation_deg,
                esc(&len(o.sd, unit))
            );
        }
    }
    row(h, "Observed directions", &seen);
    if !r.unobserved.is_empty() {
        let list: String = r
            .unobserved
            .iter()
            .map(|o| {
                format!(
                    "[{}] turned {:.2} deg RMS: a change along it cannot be seen<br>",
                    v3(&o.direction, 3),
                    o.rotation_deg
                )
            })
            .collect();
        row(h, "Not observed", &list);
    }
}

/// The tolerance, the recording and how it was read, the poses and the check.
fn input_rows(h: &mut String, ctx: &VerifyContext, shown: &Checked, data: &ReportData, unit: &str) {
    row(
        h,
        "Tolerance",
        &match ctx.tolerance {
            Some(t) => esc(&format!("{t}{unit}")),
            None => "none given".to_string(),
        },
    );
    row(h, "Recording", &esc(ctx.input));
    row(h, "Format", &esc(&ctx.description));
    row(
        h,
        "Tool",
        &esc(ctx.tool.unwrap_or("not named (the file's one tool)")),
    );
    row(h, "Reference", &esc(ctx.reference.unwrap_or("none")));
    let mut poses = format!("{} read", data.total);
    match shown {
        Checked::Done(r) => {
            let _ = write!(poses, ", {} used", r.poses_used);
        }
        Checked::Refused { .. } => {
            let _ = write!(poses, ", {} usable", data.usable);
        }
    }
    let skipped: usize = data.skipped.values().sum();
    let _ = write!(poses, ", {skipped} skipped");
    for (reason, n) in &data.skipped {
        let _ = write!(poses, " ({n} {reason})");
    }
    row(h, "Poses", &esc(&poses));
    row(h, "Duration", &duration(data));
    row(
        h,
        "Check",
        &esc(&format!(
            "{}, at 95% confidence",
            if ctx.same_divot {
                "against the stored pivot (the same divot)"
            } else {
                "by the rotation of the poses (the divot unknown)"
            }
        )),
    );
    row(
        h,
        "pivotcal version",
        esc(env!("CARGO_PKG_VERSION")).as_str(),
    );
}
