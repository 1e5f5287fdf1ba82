//! `pivotcal digitize`: the calibrated tool as a measuring device.

use crate::error::{write_error, CliError, CliResult};
use crate::input::InputArgs;
use crate::output::MeanPoint;
use crate::pipeline::Select;
use pivotcal_core::{Point, Reference, Tool, Tracker};
use pivotcal_io::calfile::CalibrationFile;
use std::io::Write;
use std::process::ExitCode;

/// Arguments of `pivotcal digitize`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal digitize --calibration cal.json points.csv > tips.csv\n  pivotcal digitize --calibration cal.json --mean hold.csv\n  pivotcal digitize --calibration cal.json --reference Reference phantom.mha\n\nLive from a tracker (options: pivotcal digitize --live SOURCE --help):\n  pivotcal digitize --live igtl://localhost:18944/StylusToTracker --calibration cal.json\n  pivotcal digitize --live vrpn://Tracker0@localhost --calibration cal.json --mean --seconds 2"
)]
pub struct Args {
    /// The calibration written by `pivotcal calibrate --out`.
    #[arg(long, value_name = "FILE")]
    pub calibration: String,
    /// The recording of poses (`-` for stdin).
    pub input: String,
    #[command(flatten)]
    pub read: InputArgs,
    /// Print the mean tip position with its spread instead of one row per pose (hold
    /// the tip on one point to measure it).
    #[arg(long)]
    pub mean: bool,
    /// Write the CSV here instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<String>,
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
    let cal = load_calibration(&args.calibration)?;
    if args.read.reference.is_some() {
        digitize_in::<Reference>(&args, &cal)
    } else {
        digitize_in::<Tracker>(&args, &cal)
    }
}

fn digitize_in<W: Select>(args: &Args, cal: &CalibrationFile) -> CliResult<ExitCode> {
    let tip = Point::<Tool>::new(cal.tip[0], cal.tip[1], cal.tip[2]);
    let recording = args.read.open(&args.input)?;
    eprintln!("pivotcal: tip positions in the {} frame", W::NAME);
    let has_time = recording.info().has_time;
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
    for rec in recording.records()? {
        let rec = rec?;
        let Ok(pose) = W::select(&rec) else {
            skipped += 1;
            continue;
        };
        let p = pose.transform_point(&tip).coords;
        if args.mean {
            mean.add(&p);
        } else if let (true, Some(t)) = (has_time, rec.time) {
            writeln!(w, "{t},{},{},{}", p.x, p.y, p.z).map_err(werr)?;
        } else if has_time {
            writeln!(w, ",{},{},{}", p.x, p.y, p.z).map_err(werr)?;
        } else {
            writeln!(w, "{},{},{}", p.x, p.y, p.z).map_err(werr)?;
        }
    }
    if skipped > 0 {
        eprintln!("pivotcal: {skipped} pose(s) not valid in the input were skipped");
    }
    if args.mean {
        if mean.len() == 0 {
            return Err(CliError::input(format!(
                "{}: no valid pose to average",
                args.input
            )));
        }
        w.write_all(mean.report(W::NAME, cal.units.as_deref()).as_bytes())
            .map_err(werr)?;
    }
    w.flush().map_err(werr)?;
    Ok(ExitCode::SUCCESS)
}
