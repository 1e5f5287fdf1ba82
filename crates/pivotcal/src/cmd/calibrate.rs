//! `pivotcal calibrate`: from a recording to a tip with its uncertainty.

use crate::error::{write_error, CliError, CliResult};
use crate::input::InputArgs;
use crate::output::{calibration_file, emit, RunInfo};
use crate::pipeline::{self, Select};
use nalgebra::{Matrix3, Matrix6, Vector3};
use pivotcal_core::robust::{self, AutoPass, MEstimator, RobustConfig};
use pivotcal_core::segment;
use pivotcal_core::sphere::{sphere_fit, SphereMethod};
use pivotcal_core::spin;
use pivotcal_core::{
    Calibration, CalibrationError, NoiseModel, Pose, Reference, ResidualStats, Solution, Tool,
    Tracker,
};
use serde_json::json;
use std::io::Write;
use std::process::ExitCode;

/// Arguments of `pivotcal calibrate`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal calibrate data/sample.csv\n  pivotcal calibrate rec.csv --json --out cal.json --residuals res.csv\n  pivotcal calibrate poses.txt --columns x,y,z,qx,qy,qz,qw\n  cat rec.csv | pivotcal calibrate -\n  pivotcal calibrate phantom.igs.mha --tool Stylus --reference Reference --out StylusTipToStylus.xml\n  pivotcal calibrate rec.csv --trim --spin spin.csv --json\n  pivotcal calibrate phantom_divots.csv --multi-pivot\n\nLive from a tracker (options: pivotcal calibrate --live SOURCE --help):\n  pivotcal calibrate --live igtl://localhost:18944/StylusToTracker --until-ci 0.5 --out cal.json --record rec.csv\n  pivotcal calibrate --live vrpn://Tracker0@localhost\n\nExit codes: 0 ok, 2 bad input, 3 the data cannot give a calibration, 4 a --max-* limit failed."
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
    /// and rotation noise), corrected (one-step without the bias rotation noise gives
    /// narrow cones; outliers as --robust says), two-step or sphere (published
    /// comparison methods).
    #[arg(long, default_value = "one-step", value_parser = ["one-step", "weighted", "corrected", "two-step", "sphere"])]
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
    /// The tip visits several divots in one recording: find the stretches resting in
    /// each, solve one tip with one pivot per divot, and report the distances between
    /// the pivots (JSON `pivots`, `pivot_distances`, `segments`; `pivot` is the first).
    #[arg(long)]
    pub multi_pivot: bool,
    /// A second recording spinning the tool about its shaft (tip in the divot, shaft
    /// held still): adds the shaft direction with its error (JSON `shaft`,
    /// `shaft_sd_deg`) and puts Z of `tip_transform` along it (else along the tip).
    #[arg(long, value_name = "FILE")]
    pub spin: Option<String>,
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

    let mut extra = serde_json::Map::new();
    let mut notes = Vec::new();
    let (cal, rejected) = if args.multi_pivot || args.trim {
        messy(&args, &recording, &scan, &mut extra, &mut notes)?
    } else if args.method == "one-step" && args.robust == "none" {
        let stats = match &args.residuals {
            Some(path) => write_residuals(path, &recording, &scan, &solution, &[], |_| None)?,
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
            write_residuals(path, &recording, &scan, &at, &rejected, |_| None)?;
        }
        (cal, rejected)
    };
    tip_frame(&args, &cal, &mut extra)?;
    let mut outliers = scan.unused.clone();
    outliers.extend(&rejected);
    outliers.sort_unstable();
    outliers.dedup();

    let info = RunInfo {
        input: format!("{} ({})", args.input, recording.info().description),
        poses_total: scan.total,
        outliers,
        skipped: scan.skipped.clone(),
        method: if args.multi_pivot {
            "multi-pivot"
        } else {
            &args.method
        },
        robust: if args.multi_pivot {
            "none"
        } else {
            &args.robust
        },
        units: recording.info().units.clone(),
        warnings: notes,
    };
    let mut file = calibration_file(&cal, &info);
    file.extra.extend(extra);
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
    emit(
        &file,
        args.out.as_deref(),
        args.out_format.as_deref(),
        args.json,
        args.max_rms_distance,
    )
}

/// Writes the `--residuals` CSV: `used` is 0 for poses not read as usable and for the
/// `rejected` global indices (ascending: robust outliers, trimmed poses). `pivot_of`
/// gives a pose's own pivot (multi-pivot), else the solution's is used.
fn write_residuals<W: Select>(
    path: &str,
    recording: &pivotcal_io::Recording,
    scan: &pipeline::Scan<W>,
    solution: &Solution<W>,
    rejected: &[usize],
    pivot_of: impl Fn(&Pose<Tool, W>) -> Option<Vector3<f64>>,
) -> CliResult<ResidualStats> {
    let f = std::fs::File::create(path).map_err(|e| write_error(path, e))?;
    let mut w = std::io::BufWriter::new(f);
    writeln!(w, "index,used,distance,rx,ry,rz").map_err(|e| write_error(path, e))?;
    let mut stats = ResidualStats::new();
    let residual = |p: &Pose<Tool, W>| match pivot_of(p) {
        Some(c) => p.rotation() * solution.tip.coords + p.translation() - c,
        None => solution.residual(p),
    };
    pipeline::for_each_record(recording, scan, |i, rec, used| {
        let used = used.filter(|_| rejected.binary_search(&i).is_err());
        let line = match (&W::select(rec), used) {
            (_, Some(p)) => {
                let r = residual(p);
                let d = stats.add(&r);
                format!("{i},1,{d},{},{},{}", r.x, r.y, r.z)
            }
            (Ok(p), None) => {
                let r = residual(p);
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
    let (cal, local) = fit_loaded(args, &poses, &config).map_err(refuse)?;
    Ok((cal, local.iter().map(|&k| index[k]).collect()))
}

/// The chosen `--method` / `--robust` on poses in memory; returns the calibration and
/// the indices (into `poses`) of the poses it rejected.
fn fit_loaded<W: Select>(
    args: &Args,
    poses: &[Pose<Tool, W>],
    config: &RobustConfig,
) -> Result<(Calibration<W>, Vec<usize>), CalibrationError> {
    let noise = match (args.trans_noise, args.rot_noise) {
        (Some(t), Some(r)) => Some(NoiseModel::from_degrees(t, r)),
        _ => None,
    };
    let fit = match (args.method.as_str(), args.robust.as_str()) {
        ("weighted", _) => {
            return Ok((
                pivotcal_core::weighted(poses, noise)?.calibration,
                Vec::new(),
            ));
        }
        ("two-step", _) => return Ok((sphere_fit(poses, SphereMethod::TwoStep)?, Vec::new())),
        ("sphere", _) => return Ok((sphere_fit(poses, SphereMethod::Geometric)?, Vec::new())),
        (_, "ransac") => robust::ransac(poses, config),
        (_, "irls") => robust::irls(poses, MEstimator::Tukey, config),
        (_, "sigma3") => robust::sigma3(poses),
        (_, "none") => robust::plain(poses).and_then(|mut f| {
            // The seed's covariance, as in the streaming `--robust none` path.
            let c = Calibration::from_poses(poses)?;
            f.calibration.tip_covariance = c.tip_covariance;
            f.calibration.pivot_covariance = c.pivot_covariance;
            f.calibration.pivot_tip_covariance = c.pivot_tip_covariance;
            Ok(f)
        }),
        _ => robust::auto(poses, config),
    }?;
    if args.method == "corrected" {
        let kept: Vec<Pose<Tool, W>> = (0..poses.len())
            .filter(|i| fit.outliers.binary_search(i).is_err())
            .map(|i| poses[i])
            .collect();
        let mut cal = pivotcal_core::corrected(&kept, noise)?;
        cal.warnings.extend(
            fit.calibration
                .warnings
                .iter()
                .filter(|w| w.contains("rejected"))
                .cloned(),
        );
        return Ok((cal, fit.outliers));
    }
    Ok((fit.calibration, fit.outliers))
}

/// `--trim` and `--multi-pivot`: the recording in memory, cut into the stretches where
/// the tip rests in a divot. Returns the calibration and the global indices not used
/// (motion cut away, robust outliers), and fills the JSON extras and notes.
fn messy<W: Select>(
    args: &Args,
    recording: &pivotcal_io::Recording,
    scan: &pipeline::Scan<W>,
    extra: &mut serde_json::Map<String, serde_json::Value>,
    notes: &mut Vec<String>,
) -> CliResult<(Calibration<W>, Vec<usize>)> {
    let refuse = |e: CalibrationError| {
        CliError::no_calibration(format!("{}: cannot calibrate: {e}", args.input))
    };
    let parts = pipeline::for_each_used(recording, scan, Vec::new, |v, i, p| v.push((i, *p)))?;
    let (index, poses): Loaded<W> = parts.into_iter().flatten().unzip();
    if args.trim {
        let t = segment::trim(&poses).map_err(refuse)?;
        let config = RobustConfig {
            seed: args.seed,
            threshold: args.threshold,
            ..RobustConfig::default()
        };
        let (cal, local) = fit_loaded(args, &poses[t.first..=t.last], &config).map_err(refuse)?;
        let mut rejected: Vec<usize> = index[..t.first].to_vec();
        rejected.extend(local.iter().map(|&k| index[t.first + k]));
        rejected.extend(&index[t.last + 1..]);
        rejected.sort_unstable();
        extra.insert(
            "trimmed".into(),
            json!({"before": t.before, "after": t.after, "first_kept": index[t.first], "last_kept": index[t.last]}),
        );
        notes.push(format!(
            "trimmed {} pose(s) of motion before the pivoting and {} after it (kept poses {}-{})",
            t.before, t.after, index[t.first], index[t.last]
        ));
        if let Some(path) = &args.residuals {
            let at = solution_at(&cal);
            write_residuals(path, recording, scan, &at, &rejected, |_| None)?;
        }
        return Ok((cal, rejected));
    }
    let mp = segment::multi_pivot(&poses).map_err(refuse)?;
    let k = mp.pivots.len();
    // One tip, one pivot per divot: the divots' centred sums add up, so the tip's
    // covariance is sigma^2 (sum_k S_RR^k)^-1 and pivot k's is sigma^2 / n_k I +
    // Rbar_k cov(tip) Rbar_k^T (the centred and mean parts are uncorrelated).
    let mut accs: Vec<pivotcal_core::Accumulator<W>> = vec![pivotcal_core::Accumulator::new(); k];
    let mut stats = ResidualStats::new();
    let mut pivot_of = vec![usize::MAX; poses.len()];
    for seg in &mp.segments {
        for i in seg.first..=seg.last {
            accs[seg.pivot].add(&poses[i]);
            pivot_of[i] = seg.pivot;
            let p = &poses[i];
            stats.add(&(p.rotation() * mp.tip + p.translation() - mp.pivots[seg.pivot]));
        }
    }
    let s_rr: Matrix3<f64> = accs.iter().map(|a| a.s_rr()).sum();
    let used: usize = accs.iter().map(|a| a.len() as usize).sum();
    let p_tip = s_rr.try_inverse().ok_or_else(|| {
        refuse(CalibrationError::Singular(
            "the rotation sums have no inverse".into(),
        ))
    })?;
    let dof = (3 * used).saturating_sub(3 + 3 * k);
    let sigma2 = if dof > 0 {
        stats.sum_squares() / dof as f64
    } else {
        f64::NAN
    };
    let r0 = *accs[0].mean_rotation();
    let mut unscaled = Matrix6::zeros();
    unscaled
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Matrix3::identity() / accs[0].len() as f64 + r0 * p_tip * r0.transpose()));
    unscaled
        .fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(r0 * p_tip));
    unscaled
        .fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(p_tip * r0.transpose()));
    unscaled.fixed_view_mut::<3, 3>(3, 3).copy_from(&p_tip);
    let sol = Solution {
        tip: pivotcal_core::Point::from_vector(mp.tip),
        pivot: pivotcal_core::Point::from_vector(mp.pivots[0]),
        unscaled_covariance: unscaled,
        poses: used,
        sum_squares: stats.sum_squares(),
        motion: mp.motion.clone(),
    };
    let mut cal = Calibration::new(sol, &stats);
    let cov = unscaled * sigma2;
    cal.tip_covariance = cov.fixed_view::<3, 3>(3, 3).into_owned();
    cal.pivot_covariance = cov.fixed_view::<3, 3>(0, 0).into_owned();
    cal.pivot_tip_covariance = cov.fixed_view::<3, 3>(0, 3).into_owned();
    cal.residual_variance = sigma2;
    cal.dof = dof;
    let rejected: Vec<usize> = mp.trimmed.iter().map(|&i| index[i]).collect();
    let v3 = |v: &Vector3<f64>| json!([v.x, v.y, v.z]);
    extra.insert(
        "pivots".into(),
        mp.pivots.iter().map(v3).collect::<Vec<_>>().into(),
    );
    extra.insert("pivot_poses".into(), json!(mp.pivot_poses));
    extra.insert(
        "pivot_distances".into(),
        mp.distances
            .iter()
            .map(|&(i, j, d)| json!({"from": i, "to": j, "distance": d}))
            .collect::<Vec<_>>()
            .into(),
    );
    extra.insert(
        "segments".into(),
        mp.segments
            .iter()
            .map(|s| json!({"first": index[s.first], "last": index[s.last], "pivot": s.pivot}))
            .collect::<Vec<_>>()
            .into(),
    );
    notes.push(format!(
        "{k} divot(s) in {} segment(s); {} pose(s) of motion between or around them not used",
        mp.segments.len(),
        rejected.len()
    ));
    if let Some(path) = &args.residuals {
        let at = solution_at(&cal);
        let centres = mp.pivots.clone();
        let tip = mp.tip;
        // A pose's own divot; for the motion between divots, the nearest one.
        write_residuals(path, recording, scan, &at, &rejected, |p| {
            let q = p.rotation() * tip + p.translation();
            centres
                .iter()
                .min_by(|a, b| (*a - q).norm().total_cmp(&(*b - q).norm()))
                .copied()
        })?;
    }
    Ok((cal, rejected))
}

/// A solution at a calibration's tip and pivot (for the residuals file).
fn solution_at<W: Select>(cal: &Calibration<W>) -> Solution<W> {
    Solution {
        tip: cal.tip,
        pivot: cal.pivot,
        unscaled_covariance: Matrix6::zeros(),
        poses: cal.poses_used,
        sum_squares: 0.0,
        motion: cal.motion.clone(),
    }
}

/// `tip_transform` (tool-to-tip frame, 4x4 row-major: tip-frame coordinates to tool
/// coordinates, origin at the tip, Z along the shaft) and, with `--spin`, `shaft`.
fn tip_frame<W: Select>(
    args: &Args,
    cal: &Calibration<W>,
    extra: &mut serde_json::Map<String, serde_json::Value>,
) -> CliResult<()> {
    let tip = cal.tip.coords;
    let shaft = match &args.spin {
        Some(path) => {
            let rec = args.read.open(path)?;
            let scan = pipeline::scan::<W>(&rec, !args.keep_duplicates)?;
            let parts = pipeline::for_each_used(&rec, &scan, Vec::new, |v, _, p| v.push(*p))?;
            let poses: Vec<Pose<Tool, W>> = parts.into_iter().flatten().collect();
            let s = spin::shaft(&poses, Some(&tip)).map_err(|e| {
                CliError::no_calibration(format!(
                    "{path}: cannot find the shaft: {e}. Spin the tool about its shaft, tip in the divot, shaft held still"
                ))
            })?;
            let d = s.direction;
            extra.insert("shaft".into(), json!([d.x, d.y, d.z]));
            extra.insert(
                "shaft_covariance".into(),
                serde_json::to_value(pivotcal_io::calfile::matrix_json(&s.covariance))
                    .expect("plain numbers"),
            );
            extra.insert("shaft_sd_deg".into(), json!(s.sd_deg));
            extra.insert("shaft_spin_deg".into(), json!(s.spin_deg));
            let angle = d.angle(&tip).to_degrees();
            extra.insert("shaft_to_tip_deg".into(), json!(angle));
            Some(d)
        }
        None => None,
    };
    if let Some(t) = spin::tip_transform(&tip, shaft.as_ref()) {
        let r = t.rotation();
        let o = t.translation();
        let rows: Vec<serde_json::Value> = (0..3)
            .map(|i| json!([r[(i, 0)], r[(i, 1)], r[(i, 2)], o[i]]))
            .chain(std::iter::once(json!([0.0, 0.0, 0.0, 1.0])))
            .collect();
        extra.insert("tip_transform".into(), rows.into());
    }
    Ok(())
}
