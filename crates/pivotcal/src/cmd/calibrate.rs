//! `pivotcal calibrate`: from a recording to a tip with its uncertainty.

use crate::error::{write_error, CliError, CliResult};
use crate::input::InputArgs;
use crate::output::{calibration_file, human, save, RunInfo};
use crate::pipeline::{self, Select};
use pivotcal_core::robust::{self, AutoPass, MEstimator, RobustConfig};
use pivotcal_core::sphere::{sphere_fit, SphereMethod};
use pivotcal_core::{
    Calibration, CalibrationError, NoiseModel, Pose, Reference, ResidualStats, Solution, Tool,
    Tracker,
};
use std::io::Write;
use std::process::ExitCode;

/// Arguments of `pivotcal calibrate`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal calibrate data/sample.csv\n  pivotcal calibrate rec.csv --json --out cal.json --residuals res.csv\n  pivotcal calibrate poses.txt --columns x,y,z,qx,qy,qz,qw\n  cat rec.csv | pivotcal calibrate -\n  pivotcal calibrate phantom.igs.mha --tool Stylus --reference Reference --out StylusTipToStylus.xml\n\nLive from a tracker (options: pivotcal calibrate --live SOURCE --help):\n  pivotcal calibrate --live igtl://localhost:18944/StylusToTracker --until-ci 0.5 --out cal.json --record rec.csv\n  pivotcal calibrate --live vrpn://Tracker0@localhost\n\nExit codes: 0 ok, 2 bad input, 3 the data cannot give a calibration, 4 a --max-* limit failed."
)]
pub struct Args {
    /// The recording (`-` for stdin; a directory of 4x4 matrix files also works).
    pub input: String,
    #[command(flatten)]
    pub read: InputArgs,
    /// Print one JSON object (CONVENTIONS.md schema) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also save the result: by extension `.json` (what `pivotcal digitize
    /// --calibration` reads), `.xml` (PLUS device-set StylusTipToStylus), `.tfm` (ITK /
    /// 3D Slicer linear transform), `.txt` (4x4 tool-to-tip matrix, scikit-surgery/NifTK).
    #[arg(long, value_name = "FILE")]
    pub out: Option<String>,
    /// Format of --out regardless of its extension: json, plus-xml, tfm, txt.
    #[arg(long, value_name = "FORMAT", requires = "out")]
    pub out_format: Option<String>,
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
    /// Estimator: one-step (the report's least squares), weighted (by the translation
    /// and rotation noise), two-step or sphere (published comparison methods).
    #[arg(long, default_value = "one-step", value_parser = ["one-step", "weighted", "two-step", "sphere"])]
    pub method: String,
    /// Outlier handling: auto (clean data: every pose, the plain answer; slips found:
    /// RANSAC), none, ransac, irls (Tukey), sigma3 (PLUS's rule). Applies to one-step.
    #[arg(long, default_value = "auto", value_parser = ["auto", "none", "ransac", "irls", "sigma3"])]
    pub robust: String,
    /// Seed of the robust methods' random pose sets (same seed, same answer).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Tip-to-pivot distance beyond which a pose is an outlier (input units); derived
    /// from the data when not given.
    #[arg(long, value_name = "X")]
    pub threshold: Option<f64>,
    /// Rotation noise (degrees) for --method weighted; estimated when not given.
    #[arg(long, value_name = "DEG", requires = "trans_noise")]
    pub rot_noise: Option<f64>,
    /// Translation noise (input units) for --method weighted; estimated when not given.
    #[arg(long, value_name = "X", requires = "rot_noise")]
    pub trans_noise: Option<f64>,
}

/// Runs the subcommand: in the tracker frame, or with `--reference` in that tool's frame
/// (the pivot is then in reference coordinates and the JSON says `"frame": "Reference"`).
pub fn run(args: Args) -> CliResult<ExitCode> {
    if args.read.reference.is_some() {
        run_in::<Reference>(args)
    } else {
        run_in::<Tracker>(args)
    }
}

fn run_in<W: Select>(args: Args) -> CliResult<ExitCode> {
    let recording = args.read.open(&args.input)?;
    let scan = pipeline::scan::<W>(&recording, !args.keep_duplicates)?;
    let solution = Solution::from_accumulator(&scan.acc).map_err(|e| {
        CliError::no_calibration(format!(
            "{}: cannot calibrate from {} usable pose(s) of {} read: {e}",
            args.input,
            scan.acc.len(),
            scan.total
        ))
    })?;

    let (cal, rejected) = if args.method == "one-step" && args.robust == "none" {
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
        (Calibration::new(solution, &stats), Vec::new())
    } else {
        let (cal, rejected) = estimate(&args, &recording, &scan, solution.clone())?;
        if let Some(path) = &args.residuals {
            let at = Solution {
                tip: cal.tip,
                pivot: cal.pivot,
                ..solution
            };
            write_residuals(path, &recording, &scan, &at)?;
        }
        (cal, rejected)
    };
    let mut outliers = scan.unused.clone();
    outliers.extend(&rejected);
    outliers.sort_unstable();

    let info = RunInfo {
        input: format!("{} ({})", args.input, recording.info().description),
        poses_total: scan.total,
        outliers,
        skipped: scan.skipped.clone(),
        method: &args.method,
        robust: &args.robust,
        units: recording.info().units.clone(),
        warnings: Vec::new(),
    };
    let mut file = calibration_file(&cal, &info);
    if let Some(name) = &args.read.reference {
        // Files pair the two tools by frame: both poses come from the same row (frame),
        // so no time gap is ever bridged.
        eprintln!(
            "pivotcal: tool poses paired with the {name:?} pose of the same frame (row); largest time gap used 0 s"
        );
        file.extra.insert(
            "reference_pairing".into(),
            serde_json::json!({"reference": name, "rule": "same frame (row) of the file", "largest_gap_s": 0.0}),
        );
    }
    if let Some(path) = &args.out {
        save(path, args.out_format.as_deref(), &file)?;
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

fn write_residuals<W: Select>(
    path: &str,
    recording: &pivotcal_io::Recording,
    scan: &pipeline::Scan<W>,
    solution: &Solution<W>,
) -> CliResult<ResidualStats> {
    let f = std::fs::File::create(path).map_err(|e| write_error(path, e))?;
    let mut w = std::io::BufWriter::new(f);
    writeln!(w, "index,used,distance,rx,ry,rz").map_err(|e| write_error(path, e))?;
    let mut stats = ResidualStats::new();
    pipeline::for_each_record(recording, scan, |i, rec, used| {
        let line = match (&W::select(rec), used) {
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

/// The used poses in memory with their global input indices.
type Loaded<W> = (Vec<usize>, Vec<Pose<Tool, W>>);

/// The estimators beyond the seed's: `--robust auto` streams (pass 2 in O(1) memory)
/// and loads the poses only when slips are suspected; the others load them. Returns the
/// calibration and the global indices of the poses it rejected.
fn estimate<W: Select>(
    args: &Args,
    recording: &pivotcal_io::Recording,
    scan: &pipeline::Scan<W>,
    solution: Solution<W>,
) -> CliResult<(Calibration<W>, Vec<usize>)> {
    let refuse = |e: CalibrationError| {
        CliError::no_calibration(format!("{}: cannot calibrate: {e}", args.input))
    };
    let config = RobustConfig {
        seed: args.seed,
        threshold: args.threshold,
        ..RobustConfig::default()
    };
    let load = || -> CliResult<Loaded<W>> {
        let parts = pipeline::for_each_used(recording, scan, Vec::new, |v, i, p| v.push((i, *p)))?;
        Ok(parts.into_iter().flatten().unzip())
    };
    if args.method == "one-step" && args.robust == "auto" {
        let parts = pipeline::for_each_used(
            recording,
            scan,
            || AutoPass::new(solution.clone()),
            |s, _, p| {
                s.add(p);
            },
        )?;
        let mut parts = parts.into_iter();
        let mut pass = parts
            .next()
            .unwrap_or_else(|| AutoPass::new(solution.clone()));
        parts.for_each(|p| pass.merge(&p));
        if !pass.needs_poses() {
            return Ok((pass.finish().calibration, Vec::new()));
        }
        let (index, poses) = load()?;
        let fit = pass.refine(&poses, &config).map_err(refuse)?;
        let rejected = fit.outliers.iter().map(|&k| index[k]).collect();
        return Ok((fit.calibration, rejected));
    }
    let (index, poses) = load()?;
    let fit = match (args.method.as_str(), args.robust.as_str()) {
        ("weighted", _) => {
            let noise = match (args.trans_noise, args.rot_noise) {
                (Some(t), Some(r)) => Some(NoiseModel::from_degrees(t, r)),
                _ => None,
            };
            let w = pivotcal_core::weighted(&poses, noise).map_err(refuse)?;
            return Ok((w.calibration, Vec::new()));
        }
        ("two-step", _) => {
            return Ok((
                sphere_fit(&poses, SphereMethod::TwoStep).map_err(refuse)?,
                Vec::new(),
            ))
        }
        ("sphere", _) => {
            return Ok((
                sphere_fit(&poses, SphereMethod::Geometric).map_err(refuse)?,
                Vec::new(),
            ))
        }
        (_, "ransac") => robust::ransac(&poses, &config),
        (_, "irls") => robust::irls(&poses, MEstimator::Tukey, &config),
        (_, "sigma3") => robust::sigma3(&poses),
        _ => robust::auto(&poses, &config),
    }
    .map_err(refuse)?;
    let rejected = fit.outliers.iter().map(|&k| index[k]).collect();
    Ok((fit.calibration, rejected))
}
