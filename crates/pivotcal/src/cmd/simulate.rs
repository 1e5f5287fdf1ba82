//! `pivotcal simulate`: a recording with a known answer.

use super::worded;
use crate::error::{write_error, CliError, CliResult};
use crate::outfile::OutFile;
use pivotcal_core::{PhantomRegistration, ReferenceMotion, Simulation, Tracker};
use std::io::Write;
use std::process::ExitCode;

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<_, _>>()?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(format!("expected three finite numbers x,y,z, got {s:?}"));
    }
    Ok([v[0], v[1], v[2]])
}

/// Arguments of `pivotcal simulate`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal simulate --poses 500 --out rec.csv --truth truth.json\n  pivotcal simulate --cone 10 --rot-noise 0.1 --outliers 0.3 --seed 7 | pivotcal calibrate -\n\nOutput: CSV time,x,y,z,qw,qx,qy,qz (tool-to-tracker poses, mm)."
)]
pub struct Args {
    /// Number of poses.
    #[arg(long, default_value_t = 500)]
    pub poses: usize,
    /// Half-angle of the cone swept by the shaft (degrees).
    #[arg(long, default_value_t = 30.0)]
    pub cone: f64,
    /// Spin about the shaft: uniform in [-SPIN, SPIN] degrees.
    #[arg(long, default_value_t = 180.0)]
    pub spin: f64,
    /// Translation noise, standard deviation per coordinate (mm).
    #[arg(long, default_value_t = 0.2)]
    pub noise: f64,
    /// Rotation noise, standard deviation per axis (degrees).
    #[arg(long, default_value_t = 0.02)]
    pub rot_noise: f64,
    /// Fraction of poses where the tip slipped out of the divot (2-20 mm).
    #[arg(long, default_value_t = 0.0)]
    pub outliers: f64,
    /// Random seed (same seed, same recording).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// True tip in the tool frame, x,y,z.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub tip: Option<[f64; 3]>,
    /// True pivot in the tracker frame, x,y,z.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub pivot: Option<[f64; 3]>,
    /// Sample rate for the time column (Hz).
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// Write the recording here instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<String>,
    /// Write the true tip and pivot (and slipped pose indices) as JSON.
    #[arg(long, value_name = "FILE")]
    pub truth: Option<String>,
    /// Put the divot on a moving tracked reference that drifts MM and DEG over the
    /// recording: writes `stylus_*` and `reference_*` column groups (calibrate them with
    /// `--reference reference`); the truth's pivot is then in the reference frame.
    #[arg(long, value_name = "MM,DEG", value_parser = parse_motion)]
    pub reference_motion: Option<(f64, f64)>,
    /// Jitter of the reported reference poses: translation standard deviation per
    /// coordinate (mm) and, optionally, rotation per axis (degrees; default 0.01).
    #[arg(long, value_name = "MM[,DEG]", value_parser = parse_jitter, requires = "reference_motion")]
    pub reference_jitter: Option<(f64, f64)>,
    /// A phantom registration instead of one divot: the stylus visits N divots in turn,
    /// swept to and fro in each, carried between them, and held still before the first
    /// and after the last (--poses does not apply: the length follows from --dwell,
    /// --transit and --stationary). The truth lists the divots and their distances.
    #[arg(long, value_name = "N", conflicts_with_all = ["poses", "cone", "spin", "outliers"])]
    pub divots: Option<usize>,
    /// With --divots: distance from each divot to the next, mm (no two closer than MIN).
    #[arg(long, value_name = "MIN[,MAX]", value_parser = parse_range, requires = "divots")]
    pub divot_spacing: Option<(f64, f64)>,
    /// With --divots: frames resting in each divot.
    #[arg(long, value_name = "MIN[,MAX]", value_parser = parse_count_range, requires = "divots")]
    pub dwell: Option<(usize, usize)>,
    /// With --divots: angle the shaft is swept through in each divot, end to end (degrees).
    #[arg(long, value_name = "MIN[,MAX]", value_parser = parse_range, requires = "divots")]
    pub sweep: Option<(f64, f64)>,
    /// With --divots: frames carrying the tip from one divot to the next.
    #[arg(long, value_name = "MIN[,MAX]", value_parser = parse_count_range, requires = "divots")]
    pub transit: Option<(usize, usize)>,
    /// With --divots: frames with the stylus held still, out of any divot, at each end.
    #[arg(long, value_name = "N", requires = "divots")]
    pub stationary: Option<usize>,
}

/// `A` or `A,B` (finite, non-negative, A <= B).
fn parse_range(s: &str) -> Result<(f64, f64), String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<_, _>>()?;
    let (a, b) = match v.as_slice() {
        [a] => (*a, *a),
        [a, b] => (*a, *b),
        _ => return Err(format!("expected MIN or MIN,MAX, got {s:?}")),
    };
    if !(a.is_finite() && b.is_finite() && a >= 0.0 && a <= b) {
        return Err(format!("expected non-negative MIN <= MAX, got {s:?}"));
    }
    Ok((a, b))
}

/// `A` or `A,B` whole numbers, A <= B.
fn parse_count_range(s: &str) -> Result<(usize, usize), String> {
    let v: Vec<usize> = s
        .split(',')
        .map(|p| p.trim().parse::<usize>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [a] => Ok((*a, *a)),
        [a, b] if a <= b => Ok((*a, *b)),
        _ => Err(format!("expected MIN or MIN,MAX frames, got {s:?}")),
    }
}

/// `MM` or `MM,DEG`.
fn parse_jitter(s: &str) -> Result<(f64, f64), String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<_, _>>()?;
    let (mm, deg) = match v.as_slice() {
        [mm] => (*mm, ReferenceMotion::default().rot_noise_deg),
        [mm, deg] => (*mm, *deg),
        _ => return Err(format!("expected MM or MM,DEG, got {s:?}")),
    };
    if !(mm.is_finite() && deg.is_finite() && mm >= 0.0 && deg >= 0.0) {
        return Err(format!("expected non-negative MM[,DEG], got {s:?}"));
    }
    Ok((mm, deg))
}

fn parse_motion(s: &str) -> Result<(f64, f64), String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [mm, deg] if mm.is_finite() && deg.is_finite() => Ok((*mm, *deg)),
        _ => Err(format!("expected MM,DEG (e.g. 100,20), got {s:?}")),
    }
}

/// `x,y,z,qw,qx,qy,qz` of a pose, scalar part non-negative (q and -q are the same
/// rotation).
fn pose_fields<A: pivotcal_core::Frame, B: pivotcal_core::Frame>(
    pose: &pivotcal_core::Pose<A, B>,
) -> String {
    let q = pose.quaternion();
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    let t = pose.translation();
    format!(
        "{:.4},{:.4},{:.4},{:.9},{:.9},{:.9},{:.9}",
        t.x,
        t.y,
        t.z,
        s * q.w,
        s * q.i,
        s * q.j,
        s * q.k
    )
}

/// Runs the subcommand.
pub fn run(args: Args) -> CliResult<ExitCode> {
    let bad = |what: &str| CliError::input(format!("simulate: {what}"));
    if !(args.rate.is_finite() && args.rate > 0.0) {
        return Err(bad("--rate must be positive"));
    }
    if let Some(divots) = args.divots {
        return phantom(&args, divots);
    }
    let defaults = Simulation::default();
    let sim = Simulation {
        poses: args.poses,
        cone_deg: args.cone,
        spin_deg: args.spin,
        noise: args.noise,
        rot_noise_deg: args.rot_noise,
        outlier_fraction: args.outliers,
        seed: args.seed,
        tip: args.tip.unwrap_or(defaults.tip),
        pivot: args.pivot.unwrap_or(defaults.pivot),
        ..defaults
    };
    sim.check().map_err(worded)?;
    let motion = checked_motion(&args)?;
    let mut file = args.out.as_deref().map(OutFile::create).transpose()?;
    let (tip, pivot, slipped_flags, frame) = match motion {
        None => {
            let rec = sim.generate::<Tracker>();
            write_recording(&args, &mut file, |w| tool_rows(w, args.rate, &rec.poses))?;
            (
                rec.tip.to_array(),
                rec.pivot.to_array(),
                rec.slipped,
                "Tracker",
            )
        }
        Some(motion) => {
            let rec = sim.generate_with_reference(&motion);
            let slipped = sim.generate::<Tracker>().slipped;
            write_recording(&args, &mut file, |w| {
                paired_rows(w, args.rate, &rec.tool, &rec.reference)
            })?;
            (
                rec.tip.to_array(),
                rec.pivot.to_array(),
                slipped,
                "Reference",
            )
        }
    };
    let truth_file = write_truth(args.truth.as_deref(), || {
        let slipped: Vec<usize> = slipped_flags
            .iter()
            .enumerate()
            .filter_map(|(i, &s)| s.then_some(i))
            .collect();
        serde_json::json!({
            "tip": tip,
            "pivot": pivot,
            "frame": frame,
            "slipped": slipped,
            "units": "mm",
            "simulation": {
                "poses": sim.poses, "cone_deg": sim.cone_deg, "spin_deg": sim.spin_deg,
                "noise": sim.noise, "rot_noise_deg": sim.rot_noise_deg,
                "outlier_fraction": sim.outlier_fraction, "seed": sim.seed
            }
        })
    })?;
    commit_both(file, truth_file)?;
    Ok(ExitCode::SUCCESS)
}

/// `--reference-motion` (with its `--reference-jitter`), checked.
fn checked_motion(args: &Args) -> CliResult<Option<ReferenceMotion>> {
    let motion = args
        .reference_motion
        .map(|(mm, deg)| reference_motion(mm, deg, args.reference_jitter));
    if let Some(m) = &motion {
        m.check().map_err(worded)?;
    }
    Ok(motion)
}

/// The buffered writer of the recording: `--out`'s file, else stdout.
type Sink<'a> = std::io::BufWriter<Box<dyn Write + 'a>>;

/// Writes the recording's `rows` to `--out` (still to be committed) or stdout, any
/// error worded with the file's name.
fn write_recording(
    args: &Args,
    file: &mut Option<OutFile>,
    rows: impl FnOnce(&mut Sink<'_>) -> std::io::Result<()>,
) -> CliResult<()> {
    let out_name = args.out.clone().unwrap_or_else(|| "stdout".into());
    let werr = |e| write_error(&out_name, e);
    let sink: Box<dyn Write + '_> = match file {
        Some(f) => Box::new(f),
        None => Box::new(std::io::stdout().lock()),
    };
    let mut w = std::io::BufWriter::with_capacity(1 << 16, sink);
    rows(&mut w).map_err(werr)?;
    w.flush().map_err(werr)?;
    Ok(())
}

/// The CSV of a tool alone: `time,x,y,z,qw,qx,qy,qz`.
fn tool_rows<A: pivotcal_core::Frame, B: pivotcal_core::Frame>(
    w: &mut Sink<'_>,
    rate: f64,
    poses: &[pivotcal_core::Pose<A, B>],
) -> std::io::Result<()> {
    writeln!(w, "time,x,y,z,qw,qx,qy,qz")?;
    for (i, pose) in poses.iter().enumerate() {
        writeln!(w, "{:.4},{}", i as f64 / rate, pose_fields(pose))?;
    }
    Ok(())
}

/// The CSV of the stylus with the reference on each row: `stylus_*` and
/// `reference_*` column groups.
fn paired_rows<A, B, C, D>(
    w: &mut Sink<'_>,
    rate: f64,
    tool: &[pivotcal_core::Pose<A, B>],
    reference: &[pivotcal_core::Pose<C, D>],
) -> std::io::Result<()>
where
    A: pivotcal_core::Frame,
    B: pivotcal_core::Frame,
    C: pivotcal_core::Frame,
    D: pivotcal_core::Frame,
{
    writeln!(
        w,
        "time,stylus_x,stylus_y,stylus_z,stylus_qw,stylus_qx,stylus_qy,stylus_qz,reference_x,reference_y,reference_z,reference_qw,reference_qx,reference_qy,reference_qz"
    )?;
    for (i, (tool, r)) in tool.iter().zip(reference).enumerate() {
        writeln!(
            w,
            "{:.4},{},{}",
            i as f64 / rate,
            pose_fields(tool),
            pose_fields(r)
        )?;
    }
    Ok(())
}

/// Writes `--truth` (when asked for) as pretty JSON, not yet committed.
fn write_truth(
    path: Option<&str>,
    truth: impl FnOnce() -> serde_json::Value,
) -> CliResult<Option<OutFile>> {
    let Some(path) = path else {
        return Ok(None);
    };
    let truth = truth();
    let mut f = OutFile::create(path)?;
    let text = serde_json::to_string_pretty(&truth).expect("json") + "\n";
    f.write_all(text.as_bytes())
        .map_err(|e| write_error(path, e))?;
    Ok(Some(f))
}

/// Both files are put in place once both are written.
fn commit_both(file: Option<OutFile>, truth_file: Option<OutFile>) -> CliResult<()> {
    if let Some(f) = file {
        f.commit()?;
    }
    if let Some(f) = truth_file {
        f.commit()?;
    }
    Ok(())
}

/// The reference's motion: drift of `mm` and `deg` over the recording, jitter as given
/// (else the default's).
fn reference_motion(mm: f64, deg: f64, jitter: Option<(f64, f64)>) -> ReferenceMotion {
    let d = ReferenceMotion::default();
    let (noise, rot_noise_deg) = jitter.unwrap_or((d.noise, d.rot_noise_deg));
    ReferenceMotion {
        translation: mm,
        rotation_deg: deg,
        noise,
        rot_noise_deg,
    }
}

/// `--divots N`: a phantom registration and its truth.
fn phantom(args: &Args, divots: usize) -> CliResult<ExitCode> {
    let d = PhantomRegistration::default();
    let sim = PhantomRegistration {
        divots,
        spacing: args.divot_spacing.unwrap_or(d.spacing),
        dwell: args.dwell.unwrap_or(d.dwell),
        sweep_deg: args.sweep.unwrap_or(d.sweep_deg),
        transit: args.transit.unwrap_or(d.transit),
        stationary: args.stationary.unwrap_or(d.stationary),
        tip: args.tip.unwrap_or(d.tip),
        first_divot: args.pivot.unwrap_or(d.first_divot),
        noise: args.noise,
        rot_noise_deg: args.rot_noise,
        seed: args.seed,
    };
    sim.check().map_err(worded)?;
    let motion = checked_motion(args)?;
    let rec = sim.generate(motion.as_ref());
    let mut file = args.out.as_deref().map(OutFile::create).transpose()?;
    write_recording(args, &mut file, |w| match &rec.reference {
        None => tool_rows(w, args.rate, &rec.tool),
        Some(reference) => paired_rows(w, args.rate, &rec.tool, reference),
    })?;
    let truth_file = write_truth(args.truth.as_deref(), || {
        phantom_truth(&sim, &rec, motion.as_ref())
    })?;
    commit_both(file, truth_file)?;
    Ok(ExitCode::SUCCESS)
}

/// The truth of a phantom registration: the tip, the divots with their distances, the
/// frames resting in each, and the simulation's parameters.
fn phantom_truth(
    sim: &PhantomRegistration,
    rec: &pivotcal_core::PhantomRecording,
    motion: Option<&ReferenceMotion>,
) -> serde_json::Value {
    let pivots: Vec<[f64; 3]> = rec.pivots.iter().map(|p| [p.x, p.y, p.z]).collect();
    let mut distances = Vec::new();
    for i in 0..pivots.len() {
        for j in i + 1..pivots.len() {
            distances.push(serde_json::json!({
                "from": i, "to": j, "distance": (rec.pivots[i] - rec.pivots[j]).norm()
            }));
        }
    }
    let visits: Vec<serde_json::Value> = rec
        .visits
        .iter()
        .enumerate()
        .map(|(k, (first, last))| serde_json::json!({"first": first, "last": last, "pivot": k}))
        .collect();
    serde_json::json!({
        "tip": rec.tip.to_array(),
        "pivot": pivots[0],
        "pivots": pivots,
        "pivot_distances": distances,
        "segments": visits,
        "frame": if rec.reference.is_some() { "Reference" } else { "Tracker" },
        "poses": rec.tool.len(),
        "units": "mm",
        "simulation": {
            "divots": sim.divots, "spacing": [sim.spacing.0, sim.spacing.1],
            "dwell": [sim.dwell.0, sim.dwell.1],
            "sweep_deg": [sim.sweep_deg.0, sim.sweep_deg.1],
            "transit": [sim.transit.0, sim.transit.1], "stationary": sim.stationary,
            "noise": sim.noise, "rot_noise_deg": sim.rot_noise_deg, "seed": sim.seed,
            "reference_motion": motion.map(|m| serde_json::json!({
                "translation": m.translation, "rotation_deg": m.rotation_deg,
                "jitter": m.noise, "jitter_rot_deg": m.rot_noise_deg
            }))
        }
    })
}
