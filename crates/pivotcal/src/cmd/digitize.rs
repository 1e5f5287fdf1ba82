//! `pivotcal digitize`: the calibrated tool as a measuring device, on a file or live.

use crate::cmd::live::{self, LiveArgs};
use crate::error::{write_error, CliError, CliResult};
use crate::input::InputArgs;
use crate::output::mean_report;
use nalgebra::Vector3;
use pivotcal_engine::{frame_name, FileSource, MeanPoint};
use pivotcal_io::calfile::CalibrationFile;
use std::io::Write;
use std::process::ExitCode;

/// Arguments of `pivotcal digitize`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal digitize --calibration cal.json points.csv > tips.csv\n  pivotcal digitize --calibration cal.json --mean hold.csv\n  pivotcal digitize --calibration cal.json --reference Reference phantom.mha\n\nLive from a tracker:\n  pivotcal digitize --live igtl://localhost:18944/StylusToTracker --calibration cal.json\n  pivotcal digitize --live vrpn://Tracker0@localhost --calibration cal.json --mean --seconds 2"
)]
pub struct Args {
    /// The calibration written by `pivotcal calibrate --out`.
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
    /// Measure from a live source instead of a file:
    /// igtl://HOST[:PORT][/DEVICE][?reference=DEVICE] or vrpn://TRACKER@HOST[:PORT].
    #[arg(long, value_name = "SOURCE")]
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

/// Reads a calibration file, naming it in every error.
pub fn load_calibration(path: &str) -> CliResult<CalibrationFile> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::input(format!("{path}: cannot read calibration: {e}")))?;
    let cal =
        CalibrationFile::from_json(&text).map_err(|e| CliError::input(format!("{path}: {e}")))?;
    if cal.tip.iter().any(|v| !v.is_finite()) {
        return Err(CliError::input(format!("{path}: the tip is not finite")));
    }
    Ok(cal)
}

/// Runs the subcommand: in the tracker frame, or with `--reference` in that tool's frame
/// (so a point measured twice while the phantom moves comes out the same).
pub fn run(args: Args) -> CliResult<ExitCode> {
    if args.live.live.is_none()
        && (args.live.seconds.is_some() || args.live.poses.is_some() || args.live.conn.any())
    {
        return Err(CliError::input(
            "--seconds, --poses, --max-reconnects and --connect-timeout apply to a live source (--live SOURCE), not to a file",
        ));
    }
    let cal = load_calibration(&args.calibration)?;
    if let Some(source) = args.live.live.clone() {
        return live::digitize(&args, &source, &cal);
    }
    let input = args.input.as_deref().unwrap_or("-");
    let in_reference = args.read.reference.is_some();
    let source = FileSource::open(input, &args.read.read_options())?;
    let frame = frame_name(in_reference);
    eprintln!("pivotcal: tip positions in the {frame} frame");
    let has_time = source.recording().info().has_time;
    let out_name = args.out.clone().unwrap_or_else(|| "stdout".into());
    let sink: Box<dyn Write> = match &args.out {
        Some(p) => Box::new(std::fs::File::create(p).map_err(|e| write_error(p, e))?),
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
            skipped += 1;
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
        w.write_all(mean_report(&mean, frame, cal.units.as_deref()).as_bytes())
            .map_err(werr)?;
    }
    w.flush().map_err(werr)?;
    Ok(ExitCode::SUCCESS)
}
