//! The pivotcal report: one self-contained HTML page a person reads at a glance. A
//! summary (tip, pivot or pivots, ellipsoid, the four error figures, a one-line
//! verdict, the warnings, the input and the method) above figures drawn with `plotters`
//! as inline SVG: no script, no style sheet, image or font from elsewhere, so it opens
//! offline and travels as one file. The figures' data come from the engine's bounded
//! extra pass ([`pivotcal_engine::ReportData`], made with [`layout`]), so the page is
//! the same size for any number of poses.
//!
//! [`render_calibration`] draws the page of a finished calibration, [`render`] also
//! that of a refused one, [`verify::render_verify`] the page of a check of a stored
//! calibration. Nothing here reads or writes a file: the caller puts the page where
//! it belongs.
//!
//! ```no_run
//! use pivotcal_engine::{calibrate_with_data, Options, Poses};
//! # let poses = pivotcal_core::Simulation::default().generate::<pivotcal_core::Tracker>().poses;
//! let source = Poses::new("sim", &poses);
//! let out = calibrate_with_data(&source, &Options::default(), &pivotcal_report::layout());
//! let (report, data) = (out.result.unwrap(), out.data.unwrap().unwrap());
//! let html = pivotcal_report::render_calibration(&pivotcal_report::Context::of(&report), &report, &data)
//!     .unwrap();
//! std::fs::write("page.html", html).unwrap();
//! ```
#![deny(missing_docs)]

pub mod civil;
mod figures;
mod labels;
mod page;
mod summary;
mod svg;
pub mod text;
mod time_axis;
pub mod verify;

use pivotcal_core::Warning;
use pivotcal_engine::{Layout, Report, ReportData};

/// How finely the figures' data are binned for this page: one column per pixel column
/// of the plots over time. Pass it to the engine's `calibrate_with_data`.
pub fn layout() -> Layout {
    Layout {
        columns: svg::PLOT_COLUMNS,
        ..Layout::default()
    }
}

/// Why a page could not be drawn (the drawing library's message).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Error(String);

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

/// What the page says about where the poses came from.
#[derive(Clone)]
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
    /// A warning in the words of the caller (a command adds the flag that fixes it).
    pub warning_text: fn(&Warning) -> String,
    /// How the caller gives the tracker's accuracy, in its words, for the line on what
    /// the ellipsoid covers ("give --tracker-accuracy MM" for the command).
    pub accuracy_advice: &'a str,
}

impl<'a> Context<'a> {
    /// What a finished calibration itself says about its input: its name, unit and
    /// method, no tool or reference named, the warnings in the library's words.
    pub fn of(report: &'a Report) -> Self {
        Context {
            input: report.input.as_deref().unwrap_or("poses"),
            description: String::new(),
            tool: None,
            reference: None,
            units: report.units.as_deref(),
            method: format!(
                "{} (robust step: {})",
                report.method.name(),
                report.robust.name()
            ),
            live: report.live.is_some(),
            warning_text: plain_warning,
            accuracy_advice: "give the tracker's stated accuracy",
        }
    }
}

/// A warning in the library's words, naming no command's flags.
pub fn plain_warning(w: &Warning) -> String {
    w.to_string()
}

/// The outcome the page shows.
pub enum Shown<'a> {
    /// A calibration.
    Calibrated(&'a Report),
    /// A refusal: its reason in a few words, and the message the caller prints.
    Refused {
        /// The reason, short ([`short_reason`]).
        reason: String,
        /// The whole message.
        message: &'a str,
    },
}

/// The page of a finished calibration: the same page as a command's `--report`, from
/// the calibration and the data the engine binned for it with [`layout`].
pub fn render_calibration(
    ctx: &Context,
    report: &Report,
    data: &ReportData,
) -> Result<String, Error> {
    render(ctx, &Shown::Calibrated(report), data)
}

/// The page of a calibration or of a refusal.
pub fn render(ctx: &Context, shown: &Shown, data: &ReportData) -> Result<String, Error> {
    let u = ctx.units.unwrap_or("input units");
    let report = match shown {
        Shown::Calibrated(r) => Some(*r),
        Shown::Refused { .. } => None,
    };
    let figures = figures::of_calibration(report, data, u, ctx.reference).map_err(Error)?;
    let mut h = String::new();
    summary::summary(&mut h, ctx, shown, data);
    Ok(page::page(
        &format!("pivotcal report: {}", ctx.input),
        "Pivot calibration report",
        &h,
        &figures,
    ))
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
