//! `pivotcal digitize`: the calibrated tool as a measuring device, on a file or live.

use crate::error::{write_error, CliError, CliResult};
use crate::input::InputArgs;
use crate::outfile::OutFile;
use crate::output::mean_report;
use crate::session::{refuse_file_options, LiveArgs, LiveSession};
use nalgebra::Vector3;
use pivotcal_core::Tool;
use pivotcal_engine::{frame_name, FileSource, MeanPoint};
use pivotcal_io::calfile::{read_calibration, CalFileError, StoredCalibration};
use pivotcal_live::LiveEvent;
use std::io::Write;
use std::process::ExitCode;

/// Arguments of `pivotcal digitize`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal digitize --calibration cal.json points.csv > tips.csv\n  pivotcal digitize --calibration cal.json --mean hold.csv\n  pivotcal digitize --calibration cal.json --reference Reference phantom.mha\n\nLive from a tracker:\n  pivotcal digitize --live igtl://localhost:18944/StylusToTracker --calibration cal.json\n  pivotcal digitize --live vrpn://Tracker0@localhost --calibration cal.json --mean --seconds 2"
)]
pub struct Args {
    /// The calibration written by `pivotcal calibrate --out`: .json, .xml (PLUS), .txt
    /// (4x4 TipToTool) or .tfm (ITK / 3D Slicer).
    #[arg(long, value_name = "FILE")]
    pub calibration: String,
    /// The recording of poses (`-` for stdin).
    #[arg(required_unless_present = "live", conflicts_with = "live")]
    pub input: Option<String>,
    #[command(flatten)]
    pub read: InputArgs,
    /// Print the mean tip position with its spread instead of one row per pose (hold
    /// the tip on one point to measure it).
    #[arg(long)]
    pub mean: bool,
    /// Write the CSV here instead of stdout.
    #[arg(long, value_name = "FILE", conflicts_with = "live")]
    pub out: Option<String>,
    #[command(flatten)]
    pub live: LiveDigitize,
}

/// The live options of `digitize`.
#[derive(clap::Args, Debug)]
#[command(next_help_heading = "Live (with --live SOURCE)")]
pub struct LiveDigitize {
    #[arg(long, value_name = "SOURCE", help = super::source_help("Measure from a live source instead of a file"))]
    pub live: Option<String>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
    /// Stop after this many poses.
    #[arg(long, value_name = "N")]
    pub poses: Option<u64>,
    #[command(flatten)]
    pub conn: LiveArgs,
}

/// Reads a calibration back from any file `pivotcal calibrate --out` writes (`.json`,
/// `.xml`, `.txt`, `.tfm`), naming it in every error.
pub fn load_calibration(path: &str) -> CliResult<StoredCalibration> {
    read_calibration(path).map_err(|e| match e {
        CalFileError::UnknownKind { .. } => {
            CliError::input(format!("{e}, as `pivotcal calibrate --out` writes them"))
        }
        other => CliError::input(other.to_string()),
    })
}

/// How many times the calibration's residual a `--mean` hold may spread before a
/// warning says the calibration is probably not this tool's.
const HOLD_SPREAD_RATIO: f64 = 5.0;

/// A warning when the calibration and the poses state different length units.
pub fn units_warning(cal: &StoredCalibration, poses: Option<&str>) -> Option<String> {
    match (cal.units.as_deref(), poses) {
        (Some(c), Some(p)) if !c.eq_ignore_ascii_case(p) => Some(format!(
            "the calibration is in {c} but the poses are in {p}: the tip positions mix the two units (calibrate from poses in {p}, or convert one of them)"
        )),
        _ => None,
    }
}

/// A warning when a `--mean` hold spreads many times the calibration's own residual:
/// held on one point with the right calibration, the positions scatter by about the
/// tracker's noise, which is what the calibration's residual measured.
pub fn hold_warning(cal: &StoredCalibration, mean: &MeanPoint) -> Option<String> {
    let (name, residual) = match (cal.rms_distance, cal.mean_distance) {
        (Some(r), _) => ("rms_distance", r),
        (None, Some(m)) => ("mean_distance", m),
        _ => return None,
    };
    let spread = mean.rms_from_mean();
    let ratio = spread / residual;
    (mean.len() >= 3 && residual > 0.0 && ratio > HOLD_SPREAD_RATIO).then(|| {
        format!(
            "the held tip positions spread {} (rms distance from their mean), {ratio:.0} times the calibration's {name} ({}): if the tip stayed on one point, this calibration is not this tool's (another tool, sensor or tip), or the tip slipped",
            crate::output::sig(spread),
            crate::output::sig(residual)
        )
    })
}

/// Runs the subcommand: in the tracker frame, or with `--reference` in that tool's frame
/// (so a point measured twice while the phantom moves comes out the same).
pub fn run(args: Args) -> CliResult<ExitCode> {
    if args.live.live.is_none()
        && (args.live.seconds.is_some() || args.live.poses.is_some() || args.live.conn.any())
    {
        return Err(CliError::input(
            "--seconds, --poses, --max-reconnects, --connect-timeout and --wait apply to a live source (--live SOURCE), not to a file",
        ));
    }
    let cal = load_calibration(&args.calibration)?;
    if let Some(source) = args.live.live.clone() {
        return run_live(&args, &source, &cal);
    }
    let input = args.input.as_deref().unwrap_or("-");
    let in_reference = args.read.reference.is_some();
    let source = FileSource::open(input, &args.read.read_options())?;
    let units = source.recording().info().units.clone();
    if let Some(w) = units_warning(&cal, units.as_deref()) {
        eprintln!("pivotcal: warning: {w}");
    }
    let frame = frame_name(in_reference);
    match units.as_deref().or(cal.units.as_deref()) {
        Some(u) => eprintln!("pivotcal: tip positions in the {frame} frame, {u}"),
        None => eprintln!("pivotcal: tip positions in the {frame} frame"),
    }
    let has_time = source.recording().info().has_time;
    let out_name = args.out.clone().unwrap_or_else(|| "stdout".into());
    // `--out` is put in place only when every point is written.
    let mut file = args.out.as_deref().map(OutFile::create).transpose()?;
    let sink: Box<dyn Write + '_> = match &mut file {
        Some(f) => Box::new(f),
        None => Box::new(std::io::stdout().lock()),
    };
    let mut w = std::io::BufWriter::new(sink);
    let werr = |e| write_error(&out_name, e);
    if !args.mean {
        if has_time {
            writeln!(w, "time,x,y,z").map_err(werr)?;
        } else {
            writeln!(w, "x,y,z").map_err(werr)?;
        }
    }
    let mut mean = MeanPoint::default();
    let mut skipped = 0usize;
    let tip = Vector3::from(cal.tip);
    pivotcal_engine::tip_positions::<CliError>(&source, &tip, in_reference, |rec, p| {
        let Some(p) = p else {
            if let Err(pivotcal_core::SkipReason::CutShort { line }) = &rec.pose {
                eprintln!(
                    "pivotcal: warning: {}",
                    pivotcal_core::Warning::CutShort { line: *line }
                );
            } else {
                skipped += 1;
            }
            return Ok(());
        };
        if args.mean {
            mean.add(&p);
        } else if let (true, Some(t)) = (has_time, rec.time) {
            writeln!(w, "{t},{},{},{}", p.x, p.y, p.z).map_err(werr)?;
        } else if has_time {
            writeln!(w, ",{},{},{}", p.x, p.y, p.z).map_err(werr)?;
        } else {
            writeln!(w, "{},{},{}", p.x, p.y, p.z).map_err(werr)?;
        }
        Ok(())
    })?;
    if skipped > 0 {
        eprintln!("pivotcal: {skipped} pose(s) not valid in the input were skipped");
    }
    if args.mean {
        if mean.is_empty() {
            return Err(CliError::input(format!(
                "{input}: no valid pose to average"
            )));
        }
        w.write_all(
            mean_report(&mean, frame, units.as_deref().or(cal.units.as_deref())).as_bytes(),
        )
        .map_err(werr)?;
        if let Some(warning) = hold_warning(&cal, &mean) {
            eprintln!("pivotcal: warning: {warning}");
        }
    }
    w.flush().map_err(werr)?;
    drop(w);
    if let Some(f) = file {
        f.commit()?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `digitize --live SOURCE`: one tip position per pose, or their mean.
fn run_live(
    args: &Args,
    source: &str,
    cal: &pivotcal_io::calfile::StoredCalibration,
) -> CliResult<ExitCode> {
    refuse_file_options(&args.read)?;
    let tip = pivotcal_core::Point::<Tool>::new(cal.tip[0], cal.tip[1], cal.tip[2]);
    let mut session = LiveSession::open(
        source,
        &args.live.conn,
        args.live.seconds,
        args.live.poses,
        args.read.reference.as_deref(),
    )?;
    session.set_invert(args.read.invert);
    let want = pivotcal_engine::frame_name(session.has_reference());
    if let Some(frame) = cal.frame.as_deref().filter(|f| *f != want) {
        session.say(&format!(
            "warning: the calibration's pivot is in the {frame} frame, the points are measured in the {want} frame"
        ));
    }
    let mut out = std::io::stdout().lock();
    let werr = |e| write_error("stdout", e);
    if !args.mean {
        writeln!(out, "time,x,y,z").map_err(werr)?;
        out.flush().map_err(werr)?;
    }
    let mut n = 0u64;
    let mut mean = pivotcal_engine::MeanPoint::default();
    while let Some(event) = session.next() {
        let LiveEvent::Pose(p) = &event else { continue };
        let point = match p.in_reference() {
            Some(r) => r.transform_point(&tip).coords,
            None if session.has_reference() => continue,
            None => p.pose.transform_point(&tip).coords,
        };
        n += 1;
        session.progress(n);
        let last = args.live.poses.is_some_and(|k| n >= k);
        if args.mean {
            mean.add(&point);
        } else {
            writeln!(out, "{},{},{},{}", p.time, point.x, point.y, point.z).map_err(werr)?;
            out.flush().map_err(werr)?;
        }
        if last {
            session.stop();
            break;
        }
    }
    let summary = session.finish();
    eprintln!("pivotcal: {n} pose(s) received{summary}");
    let target = match (args.live.poses, args.live.seconds) {
        (Some(k), _) => Some(format!("the {k} asked for (--poses)")),
        (None, Some(s)) => Some(format!("{s} s (--seconds)")),
        _ => None,
    };
    if let Some(e) = session.failure(n, target) {
        return Err(e);
    }
    if n == 0 {
        return Err(CliError::input(format!(
            "{source}: no pose received{}",
            session
                .last_problem()
                .map(|p| format!(" ({p})"))
                .unwrap_or_default()
        )));
    }
    if args.mean {
        out.write_all(crate::output::mean_report(&mean, want, cal.units.as_deref()).as_bytes())
            .map_err(werr)?;
        if let Some(warning) = hold_warning(cal, &mean) {
            eprintln!("pivotcal: warning: {warning}");
        }
    }
    Ok(ExitCode::SUCCESS)
}
