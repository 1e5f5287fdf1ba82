//! `pivotcal calibrate`: from a recording to a tip with its uncertainty.

use crate::error::{write_error, CliError, CliResult};
use crate::input::InputArgs;
use crate::output::{calibration_file, human, RunInfo};
use crate::pipeline;
use pivotcal_core::{Calibration, ResidualStats, Solution};
use std::io::Write;
use std::process::ExitCode;

/// Arguments of `pivotcal calibrate`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal calibrate data/sample.csv\n  pivotcal calibrate rec.csv --json --out cal.json --residuals res.csv\n  pivotcal calibrate poses.txt --columns x,y,z,qx,qy,qz,qw\n  cat rec.csv | pivotcal calibrate -\n\nExit codes: 0 ok, 2 bad input, 3 the data cannot give a calibration, 4 a --max-* limit failed."
)]
pub struct Args {
    /// The recording (`-` for stdin; a directory of 4x4 matrix files also works).
    pub input: String,
    #[command(flatten)]
    pub read: InputArgs,
    /// Print one JSON object (CONVENTIONS.md schema) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also save the result as JSON (what `pivotcal digitize --calibration` reads).
    #[arg(long, value_name = "FILE")]
    pub out: Option<String>,
    /// Write one CSV row per pose: index, used, distance, residual x/y/z.
    #[arg(long, value_name = "FILE")]
    pub residuals: Option<String>,
    /// Exit with code 4 if rms_distance exceeds this (input units).
    #[arg(long, value_name = "X")]
    pub max_rms_distance: Option<f64>,
    /// Keep exact consecutive repeats of a pose (dropped by default: trackers resend
    /// their last frame).
    #[arg(long)]
    pub keep_duplicates: bool,
    /// Estimator.
    #[arg(long, default_value = "one-step", value_parser = ["one-step"])]
    pub method: String,
    /// Outlier handling.
    #[arg(long, default_value = "none", value_parser = ["none"])]
    pub robust: String,
}

/// Runs the subcommand.
pub fn run(args: Args) -> CliResult<ExitCode> {
    let recording = args.read.open(&args.input)?;
    let scan = pipeline::scan(&recording, !args.keep_duplicates)?;
    let solution = Solution::from_accumulator(&scan.acc).map_err(|e| {
        CliError::no_calibration(format!(
            "{}: cannot calibrate from {} usable pose(s) of {} read: {e}",
            args.input,
            scan.acc.len(),
            scan.total
        ))
    })?;

    let stats = match &args.residuals {
        Some(path) => write_residuals(path, &recording, &scan, &solution)?,
        None => {
            let parts =
                pipeline::for_each_used(&recording, &scan, ResidualStats::new, |s, _, p| {
                    s.add(&solution.residual(p));
                })?;
            let mut total = ResidualStats::new();
            parts.iter().for_each(|p| total.merge(p));
            total
        }
    };
    let cal = Calibration::new(solution, &stats);

    let info = RunInfo {
        input: format!("{} ({})", args.input, recording.info().description),
        poses_total: scan.total,
        outliers: scan.unused.clone(),
        skipped: scan.skipped.clone(),
        method: &args.method,
        robust: &args.robust,
        units: recording.info().units.clone(),
        warnings: Vec::new(),
    };
    let file = calibration_file(&cal, &info);
    if let Some(path) = &args.out {
        std::fs::write(path, file.to_json() + "\n").map_err(|e| write_error(path, e))?;
    }
    let text = if args.json {
        file.to_json() + "\n"
    } else {
        human(&file)
    };
    std::io::stdout()
        .write_all(text.as_bytes())
        .map_err(|e| write_error("stdout", e))?;
    if let Some(limit) = args.max_rms_distance {
        if file.rms_distance > limit {
            return Err(CliError::limit(format!(
                "rms_distance {:.4} exceeds --max-rms-distance {limit}",
                file.rms_distance
            )));
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn write_residuals(
    path: &str,
    recording: &pivotcal_io::Recording,
    scan: &pipeline::Scan,
    solution: &Solution<pivotcal_core::Tracker>,
) -> CliResult<ResidualStats> {
    let f = std::fs::File::create(path).map_err(|e| write_error(path, e))?;
    let mut w = std::io::BufWriter::new(f);
    writeln!(w, "index,used,distance,rx,ry,rz").map_err(|e| write_error(path, e))?;
    let mut stats = ResidualStats::new();
    pipeline::for_each_record(recording, scan, |i, rec, used| {
        let line = match (&rec.pose, used) {
            (_, Some(p)) => {
                let r = solution.residual(p);
                let d = stats.add(&r);
                format!("{i},1,{d},{},{},{}", r.x, r.y, r.z)
            }
            (Ok(p), None) => {
                let r = solution.residual(p);
                format!("{i},0,{},{},{},{}", r.norm(), r.x, r.y, r.z)
            }
            (Err(_), None) => format!("{i},0,,,,"),
        };
        writeln!(w, "{line}").map_err(|e| write_error(path, e))
    })?;
    w.flush().map_err(|e| write_error(path, e))?;
    Ok(stats)
}
