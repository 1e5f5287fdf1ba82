//! `pivotcal calibrate`: from a recording (or a live source) to a tip with its
//! uncertainty. The calibration itself is the engine's; this module turns arguments into
//! options and the report into output.

use crate::cmd::live::{self, LiveArgs};
use crate::error::{write_error, CliError, CliResult};
use crate::input::InputArgs;
use crate::outfile::OutFile;
use crate::output::emit;
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use pivotcal_core::NoiseModel;
use pivotcal_engine::{
    Duplicates, FileSource, Input, Limits, Method, Options, PairingRule, PoseSource, Report, Robust,
};
use pivotcal_io::export::{OutFormat, TipAxes};
use std::io::Write;
use std::process::ExitCode;

/// Arguments of `pivotcal calibrate`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal calibrate data/sample.csv\n  pivotcal calibrate rec.csv --json --out cal.json --residuals res.csv\n  pivotcal calibrate rec.csv --report report.html\n  pivotcal calibrate poses.txt --columns x,y,z,qx,qy,qz,qw\n  cat rec.csv | pivotcal calibrate -\n  pivotcal calibrate phantom.igs.mha --tool Stylus --reference Reference --out StylusTipToStylus.xml\n  pivotcal calibrate rec.csv --trim --spin spin.csv --json\n  pivotcal calibrate phantom_divots.csv --multi-pivot\n\nLive from a tracker:\n  pivotcal calibrate --live igtl://localhost:18944/StylusToTracker --until-ci 0.5 --out cal.json --record rec.csv\n  pivotcal calibrate --live igtl://localhost/StylusToTracker --reference ReferenceToTracker\n  pivotcal calibrate --live vrpn://Tracker0@localhost\n\nLive, the display shows the poses collected, the orientation coverage, the current tip with its 95% radius and the error figures; the run stops by itself once the 95% radius is below --until-ci and the coverage is sufficient, or on Ctrl-C, and the answer is the same calibration as on a file of the poses received (the --record file).\n\n--out FILE: .json, .xml (PLUS), .tfm (ITK / 3D Slicer) or .txt (4x4), each holding TipToTool (StylusTipToStylus: tip-frame coordinates to tool coordinates, translation = the tip; --tip-axes picks its rotation).\n\nThe JSON keys, frames, figure names and exit codes are described in docs/conventions.md and docs/calibration.schema.json.\n\nExit codes: 0 ok, 2 bad input, 3 the data cannot give a calibration, 4 a --max-* limit failed."
)]
pub struct Args {
    /// The recording (`-` for stdin; a directory of 4x4 matrix files also works).
    #[arg(required_unless_present = "live", conflicts_with = "live")]
    pub input: Option<String>,
    #[command(flatten)]
    pub read: InputArgs,
    /// Print one JSON object (docs/conventions.md) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also save the result: by extension `.json` (the JSON object), `.xml` (PLUS
    /// device-set StylusTipToStylus), `.tfm` (ITK / 3D Slicer linear transform), `.txt`
    /// (the 4x4 TipToTool matrix, scikit-surgery/NifTK); `pivotcal digitize
    /// --calibration` reads all four. Another extension needs --out-format.
    #[arg(long, value_name = "FILE")]
    pub out: Option<String>,
    /// Format of --out regardless of its extension: json, plus-xml, tfm, txt.
    #[arg(long, value_name = "FORMAT", requires = "out", value_parser = parse_out_format)]
    pub out_format: Option<OutFormat>,
    /// The rotation of the tip frame in TipToTool (the transform of `tip_transform` and
    /// of every --out file): identity (the tool's axes), or shaft (Z along the shaft:
    /// the --spin shaft, else the direction from the tool origin to the tip).
    #[arg(long, value_name = "AXES", default_value = "identity", value_parser = parse_tip_axes)]
    pub tip_axes: TipAxes,
    /// Write one CSV row per pose: index, used, distance, residual x/y/z.
    #[arg(long, value_name = "FILE")]
    pub residuals: Option<String>,
    /// Write a self-contained HTML page (summary and figures: residuals over time and
    /// their histogram, orientation coverage, the tip's ellipsoid, divots, the
    /// reference's motion); also written, showing why, when the calibration is refused.
    #[arg(long, value_name = "FILE.html")]
    pub report: Option<String>,
    /// Exit with code 4 if rms_distance exceeds this (input units).
    #[arg(long, value_name = "X")]
    pub max_rms_distance: Option<f64>,
    /// The tracker's stated accuracy: RMS position error over its volume, in the
    /// input's units, as its maker states it (e.g. 0.25 for an optical tracker in mm).
    /// Its systematic error, which no single recording shows, is added to the tip's and
    /// the pivot's covariance; without it they cover this recording's noise only. Live,
    /// --until-ci stops on that covariance, and a target below what the accuracy allows
    /// for the motion stops the run with a warning rather than record for ever.
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub tracker_accuracy: Option<f64>,
    /// Keep exact consecutive repeats of a pose (dropped by default: trackers resend
    /// their last frame).
    #[arg(long)]
    pub keep_duplicates: bool,
    /// Estimator: one-step is the report's least squares, corrected removes the bias
    /// rotation noise gives narrow cones (outliers as --robust says), two-step and
    /// sphere are published comparison methods.
    #[arg(long, value_name = "METHOD", default_value_t = Method::OneStep, value_parser = method_parser())]
    pub method: Method,
    /// Outlier handling; applies to one-step and corrected.
    #[arg(long, value_name = "ROBUST", default_value_t = Robust::Auto, value_parser = robust_parser())]
    pub robust: Robust,
    /// Seed of the robust methods' random pose sets (same seed, same answer).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Tip-to-pivot distance beyond which a pose is an outlier (input units), for
    /// --robust auto, ransac and irls; derived from the data when not given.
    #[arg(long, value_name = "X")]
    pub threshold: Option<f64>,
    /// Rotation noise (degrees) for --method weighted or corrected; estimated when not
    /// given.
    #[arg(long, value_name = "DEG", requires = "trans_noise")]
    pub rot_noise: Option<f64>,
    /// Translation noise (input units) for --method weighted or corrected; estimated when
    /// not given.
    #[arg(long, value_name = "X", requires = "rot_noise")]
    pub trans_noise: Option<f64>,
    /// Cut the motion before and after the pivoting (picking the tool up, putting it in
    /// the divot, taking it out) and calibrate on the rest; the cut poses are listed in
    /// `outliers` and reported (JSON `trimmed`).
    #[arg(long, conflicts_with = "multi_pivot")]
    pub trim: bool,
    /// The tip visits several divots in one recording (a phantom registration): find
    /// the stretches where the tip stays put while the tool rotates (a tool held still
    /// is motion, not a divot), solve one tip with one pivot per divot, and report the
    /// distances between the pivots with their standard deviations (JSON `pivots`,
    /// `pivot_covariances`, `pivot_distances`, `segments`; `pivot` is the first).
    #[arg(long)]
    pub multi_pivot: bool,
    /// A second recording spinning the tool about its shaft (tip in the divot, shaft
    /// held still): adds the shaft direction with its error (JSON `shaft`,
    /// `shaft_sd_deg`) and puts Z of `tip_transform` along it (else along the tip).
    #[arg(long, value_name = "FILE")]
    pub spin: Option<String>,
    #[command(flatten)]
    pub live: LiveCalibrate,
}

/// The live options of `calibrate`.
#[derive(clap::Args, Debug)]
#[command(next_help_heading = "Live (with --live SOURCE)")]
pub struct LiveCalibrate {
    #[arg(long, value_name = "SOURCE", help = super::source_help("Calibrate from a live source instead of a file"))]
    pub live: Option<String>,
    /// Stop once the tip's 95% confidence radius (largest semi-axis) is below this
    /// (input units) and the coverage is sufficient.
    #[arg(long, value_name = "X")]
    pub until_ci: Option<f64>,
    /// Coverage needed to stop: RMS rotation (degrees) seen by the worst-covered
    /// tool-frame direction [default: 3].
    #[arg(long, value_name = "DEG")]
    pub min_coverage: Option<f64>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
    /// Stop after this many poses.
    #[arg(long, value_name = "N")]
    pub poses: Option<u64>,
    /// Save every pose received as a CSV, line by line as it arrives, to re-run the
    /// calibration offline.
    #[arg(long, value_name = "FILE")]
    pub record: Option<String>,
    /// When the calibration finishes, send it to 3D Slicer / PLUS as an OpenIGTLink
    /// TRANSFORM (TipToTool, the tip as translation) named NAME [default:
    /// StylusTipToStylus], on its own connection to the igtl:// source's server, or to
    /// igtl://HOST[:PORT]/NAME.
    #[arg(long, value_name = "NAME", num_args = 0..=1, default_missing_value = "StylusTipToStylus", requires = "live")]
    pub send: Option<String>,
    #[command(flatten)]
    pub conn: LiveArgs,
}

fn parse_out_format(s: &str) -> Result<OutFormat, String> {
    s.parse()
}

fn parse_tip_axes(s: &str) -> Result<TipAxes, String> {
    s.parse()
}

impl Args {
    /// The engine's options.
    pub fn options(&self) -> CliResult<Options> {
        let noise = match (self.trans_noise, self.rot_noise) {
            (Some(t), Some(r)) => Some(NoiseModel::from_degrees(t, r)),
            _ => None,
        };
        let spin = self.spin.as_ref().map(|path| Input::File {
            path: path.clone(),
            read: self.read.read_options(),
        });
        Ok(Options {
            method: self.method,
            robust: self.robust,
            trim: self.trim,
            multi_pivot: self.multi_pivot,
            reference: self.read.reference.clone(),
            spin,
            duplicates: if self.keep_duplicates {
                Duplicates::Keep
            } else {
                Duplicates::Drop
            },
            threshold: self.threshold,
            seed: self.seed,
            noise,
            tracker_accuracy: self.tracker_accuracy,
            limits: Limits {
                max_rms_distance: self.max_rms_distance,
            },
            tip_axes: self.tip_axes,
        })
    }
}

impl LiveCalibrate {
    /// The first live-only option given, if any.
    fn first_given(&self) -> Option<&'static str> {
        [
            (self.until_ci.is_some(), "--until-ci"),
            (self.min_coverage.is_some(), "--min-coverage"),
            (self.seconds.is_some(), "--seconds"),
            (self.poses.is_some(), "--poses"),
            (self.record.is_some(), "--record"),
            (self.conn.max_reconnects.is_some(), "--max-reconnects"),
            (self.conn.connect_timeout.is_some(), "--connect-timeout"),
            (self.conn.wait.is_some(), "--wait"),
        ]
        .into_iter()
        .find_map(|(given, name)| given.then_some(name))
    }
}

/// Runs the subcommand on a file, or live with `--live`.
pub fn run(args: Args) -> CliResult<ExitCode> {
    crate::error::set_read_context(&args.read);
    if args.live.live.is_none() {
        if let Some(name) = args.live.first_given() {
            return Err(CliError::input(format!(
                "{name} applies to a live source (--live SOURCE), not to a file"
            )));
        }
    }
    if let Some(out) = &args.out {
        crate::output::out_format(out, args.out_format)?;
    }
    let mut options = args.options()?;
    // Checked before a live run starts, not after the recording.
    options.check()?;
    if let Some(send) = &args.live.send {
        crate::cmd::send::destination(args.live.live.as_deref(), send)?;
    }
    if let Some(source) = args.live.live.clone() {
        return live::calibrate(&args, &source, &mut options);
    }
    let input = args.input.as_deref().unwrap_or("-");
    let source = FileSource::open(input, &args.read.read_options())?;
    calibrate_source(&args, &source, &options, |_| {})
}

/// Calibrates `source` and finishes; `amend` adds what the caller knows to the result
/// (a live run's warnings). With `--report` the page is written first, and also for a
/// refused calibration.
pub fn calibrate_source(
    args: &Args,
    source: &dyn PoseSource,
    options: &Options,
    amend: impl FnOnce(&mut Report),
) -> CliResult<ExitCode> {
    let Some(path) = &args.report else {
        let mut report = pivotcal_engine::calibrate(source, options)?;
        amend(&mut report);
        return finish(args, source, &report, options);
    };
    let out = pivotcal_engine::calibrate_with_data(source, options, &crate::report::layout());
    let ctx = report_context(args, source, options);
    match out.result {
        Ok(mut report) => {
            amend(&mut report);
            let data = out
                .data
                .transpose()?
                .ok_or_else(|| CliError::input(format!("{path}: no data for the report")))?;
            crate::report::write(path, &ctx, crate::report::Shown::Calibrated(&report), &data)?;
            eprintln!("pivotcal: report written to {path}");
            finish(args, source, &report, options)
        }
        Err(e) => {
            let reason = match (&e, e.calibration_error()) {
                (pivotcal_engine::Error::NoShaft { .. }, Some(c)) => {
                    format!(
                        "no shaft from the spin recording: {}",
                        crate::report::short_reason(c)
                    )
                }
                (_, Some(c)) => crate::report::short_reason(c),
                _ => String::new(),
            };
            let err = CliError::from(e);
            match out.data {
                Some(Ok(data)) if err.code == 3 => {
                    let shown = crate::report::Shown::Refused {
                        reason,
                        message: &err.message,
                    };
                    crate::report::write(path, &ctx, shown, &data)?;
                    eprintln!("pivotcal: report written to {path} (the calibration was refused)");
                }
                Some(Err(e)) => eprintln!("pivotcal: no report written: {e}"),
                _ => eprintln!("pivotcal: no report written (no pose could be looked at)"),
            }
            Err(err)
        }
    }
}

/// What the report says about the input.
fn report_context<'a>(
    args: &'a Args,
    source: &'a dyn PoseSource,
    options: &'a Options,
) -> crate::report::Context<'a> {
    let method = if options.multi_pivot {
        "multi-pivot (robust step: none)".to_string()
    } else {
        format!(
            "{} (robust step: {})",
            options.method.name(),
            options.robust.name()
        )
    };
    crate::report::Context {
        input: source.name(),
        description: source.description(),
        tool: args.read.tool.as_deref(),
        reference: options.reference.as_deref(),
        units: source.units(),
        method,
        live: args.live.live.is_some(),
    }
}

/// The end of a calibration, from a file or live: the pairing note, the residuals file,
/// then the output.
pub fn finish(
    args: &Args,
    source: &dyn PoseSource,
    report: &Report,
    options: &Options,
) -> CliResult<ExitCode> {
    if let Some(p) = &report.reference_pairing {
        match p.rule {
            PairingRule::SameRow => eprintln!(
                "pivotcal: tool poses paired with the {:?} pose of the same frame (row); largest time gap used 0 s",
                p.reference
            ),
            _ => eprintln!(
                "pivotcal: each pose paired with the {:?} pose at its time (the same time's, or the two around it interpolated) no more than {} s away; largest gap used {:.4} s",
                p.reference,
                p.max_gap_s.unwrap_or(f64::NAN),
                p.largest_gap_s
            ),
        }
    }
    let mut written = Vec::new();
    if let Some(path) = &args.residuals {
        written.push(write_residuals(path, source, report, options.duplicates)?);
    }
    let code = emit(
        report,
        args.out.as_deref(),
        args.out_format,
        args.json,
        written,
    )?;
    if let Some(send) = &args.live.send {
        crate::cmd::send::after_calibration(args.live.live.as_deref(), send, report)?;
    }
    Ok(code)
}

/// Writes the `--residuals` CSV (put in place by [`OutFile::commit`]): `used` is 0 for
/// records not used (skipped, rejected, trimmed); the distance and vector are given for
/// every record holding a pose.
fn write_residuals(
    path: &str,
    source: &dyn PoseSource,
    report: &Report,
    duplicates: Duplicates,
) -> CliResult<OutFile> {
    let mut w = std::io::BufWriter::new(OutFile::create(path)?);
    writeln!(w, "index,used,distance,rx,ry,rz").map_err(|e| write_error(path, e))?;
    pivotcal_engine::residuals::<CliError>(source, report, duplicates, |r| {
        let used = u8::from(r.used);
        let line = match r.vector {
            Some(v) => format!("{},{used},{},{},{},{}", r.index, v.norm(), v.x, v.y, v.z),
            None => format!("{},0,,,,", r.index),
        };
        writeln!(w, "{line}").map_err(|e| write_error(path, e))
    })?;
    w.into_inner()
        .map_err(|e| write_error(path, e.into_error()))
}

/// `--method` values: the engine's estimators, each with its line for `--help`.
fn method_parser() -> impl TypedValueParser<Value = Method> {
    let values = Method::ALL
        .iter()
        .map(|m| PossibleValue::new(m.name()).help(m.summary()));
    PossibleValuesParser::new(values).try_map(|name| name.parse::<Method>())
}

/// `--robust` values: the engine's outlier handlings, each with its line for `--help`.
fn robust_parser() -> impl TypedValueParser<Value = Robust> {
    let values = Robust::ALL
        .iter()
        .map(|r| PossibleValue::new(r.name()).help(r.summary()));
    PossibleValuesParser::new(values).try_map(|name| name.parse::<Robust>())
}
