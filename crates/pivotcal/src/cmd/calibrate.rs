//! `pivotcal calibrate`: from a recording (or a live source) to a tip with its
//! uncertainty. The calibration itself is the engine's; this module turns arguments into
//! options and the report into output.

use crate::cmd::live::{self, LiveCalibrate};
use crate::cmd::tools;
use crate::error::{write_error, CliError, CliResult};
use crate::input::InputArgs;
use crate::outfile::OutFile;
use crate::output::{emit, Shape};
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use pivotcal_core::NoiseModel;
use pivotcal_engine::{
    Duplicates, FileSource, Input, Limits, Method, Options, PairingRule, PoseSource, Report, Robust,
};
use pivotcal_io::export::{OutFormat, TipAxes};
use pivotcal_io::ReadError;
use std::io::Write;
use std::process::ExitCode;

/// Arguments of `pivotcal calibrate`.
#[derive(clap::Args, Debug, Clone)]
#[command(
    after_help = "Examples:\n  pivotcal calibrate data/sample.csv\n  pivotcal calibrate rec.csv --json --out cal.json --residuals res.csv\n  pivotcal calibrate rec.csv --report report.html\n  pivotcal calibrate poses.txt --columns x,y,z,qx,qy,qz,qw\n  cat rec.csv | pivotcal calibrate -\n  pivotcal calibrate phantom.igs.mha --tool Stylus --reference Reference --out StylusTipToStylus.xml\n  pivotcal calibrate rec.csv --trim --spin spin.csv --json\n  pivotcal calibrate phantom_divots.csv --multi-pivot\n\nLive from a tracker:\n  pivotcal calibrate --live igtl://localhost:18944/StylusToTracker --until-ci 0.5 --out cal.json --record rec.csv\n  pivotcal calibrate --live igtl://localhost/StylusToTracker --reference ReferenceToTracker\n  pivotcal calibrate --live vrpn://Tracker0@localhost\n\nLive, the display shows the poses collected, a map of the tilts covered and where to tilt the top of the tool next (right/left = the tracker's +x/-x, up/down = +y/-y, towards/away = +z/-z), the current tip with its 95% radius and the residuals; the run stops by itself once the 95% radius is below --until-ci and the coverage is sufficient, or on Ctrl-C, and the answer is the same calibration as on a file of the poses received (the --record file).\n\n--out FILE: .json, .xml (PLUS), .tfm (ITK / 3D Slicer) or .txt (4x4), each holding TipToTool (StylusTipToStylus: tip-frame coordinates to tool coordinates, translation = the tip; --tip-axes picks its rotation).\n\nThe JSON keys, frames, figure names and exit codes are described in docs/conventions.md and docs/calibration.schema.json.\n\nExit codes: 0 ok, 2 bad input, 3 the data cannot give a calibration, 4 a --max-* limit failed."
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
    /// The kind of tracker the accuracy belongs to: optical (markers fitted per frame:
    /// Polaris, OptiTrack, Vicon) or electromagnetic (em: a sensor reporting its own
    /// pose: Aurora, Polhemus). It sets how fast the model's error changes across the
    /// volume; used only with --tracker-accuracy.
    #[arg(
        long,
        value_name = "KIND",
        default_value = "optical",
        requires = "tracker_accuracy"
    )]
    pub tracker_kind: pivotcal_core::accuracy::TrackerKind,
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
            tracker_kind: self.tracker_kind,
            limits: Limits {
                max_rms_distance: self.max_rms_distance,
            },
            tip_axes: self.tip_axes,
        })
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
        let spec = args
            .live
            .live
            .as_deref()
            .map(str::parse::<pivotcal_live::SourceSpec>);
        if let Some(Ok(spec)) = spec.filter(|s| s.as_ref().is_ok_and(|s| s.tools().len() > 1)) {
            return Err(CliError::input(format!(
                "--send sends one calibration, and {spec} names {} tools: calibrate with --out and send each with `pivotcal send`",
                spec.tools().len()
            )));
        }
    }
    if let Some(source) = args.live.live.clone() {
        if let Some(addr) = &args.live.view {
            crate::web::check_addr(addr).map_err(CliError::input)?;
            crate::web::start(addr);
        }
        let result = calibrate_live(&args, &source, &mut options);
        crate::web::linger();
        return result;
    }
    let input = args.input.clone().unwrap_or_else(|| "-".to_string());
    if tools::is_all(args.read.tool.as_deref()) {
        return calibrate_all(&args, &input);
    }
    let source = match FileSource::open(&input, &args.read.read_options()) {
        Err(pivotcal_engine::Error::Read(ReadError::SeveralTools { tools, .. })) => {
            let chosen = tools::choose_one(&input, &args.read, tools)?;
            let mut args = args;
            args.read.tool = Some(chosen);
            let source = FileSource::open(&input, &args.read.read_options())?;
            return calibrate_file(&args, &source, Shape::Alone);
        }
        other => other?,
    };
    calibrate_file(&args, &source, Shape::Alone)
}

/// Calibrates a file's tool (the one `--tool` names, if any) with the options of `args`.
fn calibrate_file(args: &Args, source: &FileSource, shape: Shape<'_>) -> CliResult<ExitCode> {
    let options = args.options()?;
    let tool = args.read.tool.clone();
    calibrate_source(args, source, &options, |r| r.tool = tool, shape)
}

/// The live run and its results.
fn calibrate_live(args: &Args, source: &str, options: &mut Options) -> CliResult<ExitCode> {
    let (tools, stream) = live::collect(&args.live, &args.read, source, options)?;

    if let [live::LiveTool {
        device: None,
        outcome,
    }] = tools.as_slice()
    {
        return calibrate_source(
            args,
            &outcome.poses,
            options,
            |report| outcome.amend(report, Some(stream)),
            Shape::Alone,
        );
    }
    calibrate_live_tools(args, &tools, options, &stream)
}

/// A live run of several tools: each calibrated on its own, one result each (as
/// `--tool all` gives them on a file).
fn calibrate_live_tools(
    args: &Args,
    tools: &[live::LiveTool],
    options: &Options,
    stream: &pivotcal_engine::LiveReport,
) -> CliResult<ExitCode> {
    let printed = std::cell::Cell::new(0);
    let mut worst = 0u8;
    for t in tools {
        let name = t.device.clone().unwrap_or_default();
        let mut a = args.clone();
        let rename = |p: &Option<String>| p.as_deref().map(|p| tools::per_tool(p, &name));
        (a.out, a.residuals, a.report) = (rename(&a.out), rename(&a.residuals), rename(&a.report));
        let shape = Shape::Element {
            printed: &printed,
            tool: &name,
        };
        let result = if t.outcome.poses.is_empty() {
            Err(CliError::input(format!(
                "{name}: no pose received (is the name right?)"
            )))
        } else {
            calibrate_source(
                &a,
                &t.outcome.poses,
                options,
                |report| {
                    t.outcome.amend(report, Some(stream.clone()));
                    report.tool = Some(name.clone());
                },
                shape,
            )
        };
        report_tool(&a, &name, result, &mut worst);
    }
    crate::output::end_array(args.json, printed.get())?;
    Ok(ExitCode::from(worst))
}

/// Says what one tool of several wrote, or its error (keeping the worst exit code).
fn report_tool(a: &Args, name: &str, result: CliResult<ExitCode>, worst: &mut u8) {
    match result {
        Ok(_) => {
            let files: Vec<&str> = [&a.out, &a.residuals, &a.report]
                .into_iter()
                .filter_map(|p| p.as_deref())
                .collect();
            if !files.is_empty() && !name.is_empty() {
                eprintln!("pivotcal: tool {name}: written {}", files.join(", "));
            }
        }
        Err(e) => {
            if name.is_empty() {
                eprintln!("pivotcal: error: {e}");
            } else {
                eprintln!("pivotcal: error: tool {name}: {e}");
            }
            *worst = (*worst).max(e.code);
        }
    }
}

/// `--tool all`: each tool of the file that turns, calibrated on its own, one result
/// each (an element of a JSON array, a block of the table, files named per tool). The
/// exit code is the worst of the tools'; a tool that fails does not stop the others.
fn calibrate_all(args: &Args, input: &str) -> CliResult<ExitCode> {
    let tools = tools::all_tools(input, &args.read)?;
    let printed = std::cell::Cell::new(0);
    let mut worst = 0u8;
    let single = [String::new()];
    let names: &[String] = if tools.is_empty() { &single } else { &tools };
    for name in names {
        let mut a = args.clone();
        let label = if name.is_empty() {
            input
        } else {
            name.as_str()
        };
        a.read.tool = (!name.is_empty()).then(|| name.clone());
        let rename = |p: &Option<String>| p.as_deref().map(|p| tools::per_tool(p, label));
        if !name.is_empty() {
            (a.out, a.residuals, a.report) =
                (rename(&a.out), rename(&a.residuals), rename(&a.report));
        }
        let shape = Shape::Element {
            printed: &printed,
            tool: label,
        };
        let result = FileSource::open(input, &a.read.read_options())
            .map_err(CliError::from)
            .and_then(|source| calibrate_file(&a, &source, shape));
        let shown = if name.is_empty() { "" } else { label };
        report_tool(&a, shown, result, &mut worst);
    }
    crate::output::end_array(args.json, printed.get())?;
    Ok(ExitCode::from(worst))
}

/// Calibrates `source` and finishes; `amend` adds what the caller knows to the result
/// (a live run's warnings). With `--report` the page is written first, and also for a
/// refused calibration.
pub fn calibrate_source(
    args: &Args,
    source: &dyn PoseSource,
    options: &Options,
    amend: impl FnOnce(&mut Report),
    shape: Shape<'_>,
) -> CliResult<ExitCode> {
    let path = args.report.as_deref();
    if path.is_none() && !crate::web::active() {
        let mut report = pivotcal_engine::calibrate(source, options)?;
        amend(&mut report);
        return finish(args, source, &report, options, shape);
    }
    let named = path.unwrap_or("--view");
    let out = pivotcal_engine::calibrate_with_data(source, options, &pivotcal_report::layout());
    let ctx = report_context(args, source, options);
    match out.result {
        Ok(mut report) => {
            amend(&mut report);
            let data = out
                .data
                .transpose()?
                .ok_or_else(|| CliError::input(format!("{named}: no data for the report")))?;
            let shown = pivotcal_report::Shown::Calibrated(&report);
            publish(path, report.tool.as_deref(), &ctx, shown, &data)?;
            if let Some(path) = path {
                eprintln!("pivotcal: report written to {path}");
            }
            finish(args, source, &report, options, shape)
        }
        Err(e) => {
            let reason = match (&e, e.calibration_error()) {
                (pivotcal_engine::Error::NoShaft { .. }, Some(c)) => {
                    format!(
                        "no shaft from the spin recording: {}",
                        pivotcal_report::short_reason(c)
                    )
                }
                (_, Some(c)) => pivotcal_report::short_reason(c),
                _ => String::new(),
            };
            let err = CliError::from(e);
            match out.data {
                Some(Ok(data)) if err.code == 3 => {
                    let shown = pivotcal_report::Shown::Refused {
                        reason,
                        message: &err.message,
                    };
                    publish(path, args.read.tool.as_deref(), &ctx, shown, &data)?;
                    if let Some(path) = path {
                        eprintln!(
                            "pivotcal: report written to {path} (the calibration was refused)"
                        );
                    }
                }
                Some(Err(e)) => eprintln!("pivotcal: no report written: {e}"),
                _ => eprintln!("pivotcal: no report written (no pose could be looked at)"),
            }
            Err(err)
        }
    }
}

/// The report page: written to `--report` when given, and shown by the browser view
/// (`--view`) once the run ends. The one place a calibration's page is drawn.
fn publish(
    path: Option<&str>,
    tool: Option<&str>,
    ctx: &pivotcal_report::Context<'_>,
    shown: pivotcal_report::Shown<'_>,
    data: &pivotcal_engine::ReportData,
) -> CliResult<()> {
    if let (Some(path), false) = (path, crate::web::active()) {
        return crate::outfile::write_page(path, pivotcal_report::render(ctx, &shown, data));
    }
    let html = pivotcal_report::render(ctx, &shown, data).map_err(|e| {
        CliError::input(format!(
            "{}: cannot draw the report: {e}",
            path.unwrap_or("--view")
        ))
    })?;
    if let Some(path) = path {
        crate::outfile::write_whole(path, html.as_bytes())?;
    }
    crate::web::finish(tool, html);
    Ok(())
}

/// What the report says about the input.
fn report_context<'a>(
    args: &'a Args,
    source: &'a dyn PoseSource,
    options: &'a Options,
) -> pivotcal_report::Context<'a> {
    let method = if options.multi_pivot {
        "multi-pivot (robust step: none)".to_string()
    } else {
        format!(
            "{} (robust step: {})",
            options.method.name(),
            options.robust.name()
        )
    };
    pivotcal_report::Context {
        input: source.name(),
        description: source.description(),
        tool: args.read.tool.as_deref(),
        reference: options.reference.as_deref(),
        units: source.units(),
        method,
        live: args.live.live.is_some(),
        warning_text: crate::error::warning_text,
        accuracy_advice: crate::output::ACCURACY_ADVICE,
    }
}

/// The end of a calibration, from a file or live: the pairing note, the residuals file,
/// then the output.
pub fn finish(
    args: &Args,
    source: &dyn PoseSource,
    report: &Report,
    options: &Options,
    shape: Shape<'_>,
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
        shape,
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
