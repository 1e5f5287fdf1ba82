//! `pivotcal verify --calibration cal.json REC`: is the stored calibration still good?
//! A short pivoting recording (or a hold in one divot) against the stored tip: how far
//! the tip has moved, its 95% interval, and a verdict against `--tolerance`. The check
//! is the engine's (`pivotcal_engine::verify`); this module words it.

use crate::cmd::digitize::{load_calibration, units_warning};
use crate::error::{CliError, CliResult};
use crate::input::InputArgs;
use crate::output::sig;
use pivotcal_core::verify::{Request, Verdict};
use pivotcal_engine::{frame_name, Duplicates, FileSource, PoseSource, VerifyReport};
use pivotcal_io::calfile::StoredCalibration;
use std::fmt::Write as _;
use std::io::Write;
use std::process::ExitCode;

/// Arguments of `pivotcal verify`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal verify --calibration cal.json check.csv --tolerance 0.5\n  pivotcal verify --calibration StylusTipToStylus.xml check.mha --tool Stylus --tolerance 0.5\n  pivotcal verify --calibration cal.json hold.csv --same-divot --tolerance 0.5 --json\n  pivotcal verify --calibration cal.json check.csv --tolerance 0.5 --report check.html\n\nRecord a few seconds pivoting in a divot (tilt the tool 20-40 degrees about its tip), or hold the tip in the divot the calibration was made in (--same-divot). The verdict: unchanged (the whole 95% interval is within the tolerance), changed (the whole interval is beyond it: exit 4), or cannot tell (and why). Without --same-divot a recording can only see a change along the directions it turned: a still hold sees none, a hold wobbling about one axis the two across it.\n\nExit codes: 0 ok (unchanged, cannot tell, no tolerance given), 2 bad input, 3 the recording cannot be checked, 4 changed beyond --tolerance."
)]
pub struct Args {
    /// The stored calibration: what `pivotcal calibrate --out` wrote (.json, .xml,
    /// .txt, .tfm; only the .json holds the tip's uncertainty and the pivot).
    #[arg(long, value_name = "FILE")]
    pub calibration: String,
    /// The check recording (`-` for stdin).
    pub input: String,
    #[command(flatten)]
    pub read: InputArgs,
    /// The largest change of the tip that still counts as unchanged (input units).
    #[arg(long, value_name = "MM")]
    pub tolerance: Option<f64>,
    /// The recording is in the divot the calibration was made in, which has not moved
    /// in the pivot's frame (a divot on the tracked reference, with --reference; or a
    /// fixed divot and tracker): the measured point is compared with the stored pivot,
    /// so even a still hold tells the whole change. Needs a .json calibration.
    #[arg(long)]
    pub same_divot: bool,
    /// The tracker's stated accuracy: RMS position error over its volume, in the
    /// input's units, as its maker states it (e.g. 0.25 for an optical tracker in mm).
    /// Both recordings' systematic error (the stored calibration's, unless its file
    /// says it includes it, and the check's) is added to the change's uncertainty, so
    /// two recordings of an unchanged tool within the tracker's accuracy are not called
    /// changed; without it only the recordings' noise is.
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
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also write a self-contained HTML page: the verdict, the stored tip, the change
    /// and its interval, and figures of the recording against the stored tip. Written
    /// when the tip changed (exit 4) and when the check is refused (exit 3) too.
    #[arg(long, value_name = "FILE.html")]
    pub report: Option<String>,
}

/// Runs the subcommand.
pub fn run(args: Args) -> CliResult<ExitCode> {
    check_numbers(&args)?;
    let cal = load_calibration(&args.calibration)?;
    let in_reference = args.read.reference.is_some();
    if args.same_divot {
        check_same_divot(&args, &cal, in_reference)?;
    }
    let source = FileSource::open(&args.input, &args.read.read_options())?;
    let units = source.recording().info().units.clone();
    if let Some(w) = units_warning(&cal, units.as_deref()) {
        eprintln!("pivotcal: warning: {w}");
    }
    let stored =
        pivotcal_engine::stored(cal.tip, cal.tip_covariance, cal.pivot, cal.pivot_covariance);
    let request = request_of(&args, &cal);
    let report = match &args.report {
        None => {
            pivotcal_engine::verify(&source, &stored, &request, in_reference, Duplicates::Drop)?
        }
        Some(path) => {
            let out = pivotcal_engine::verify_with_data(
                &source,
                &stored,
                &request,
                in_reference,
                Duplicates::Drop,
                &pivotcal_report::layout(),
            );
            let ctx = pivotcal_report::verify::VerifyContext {
                calibration: &args.calibration,
                stored_tip: cal.tip,
                stored_uncertainty: cal.tip_covariance.is_some(),
                input: source.name(),
                description: source.description(),
                tool: args.read.tool.as_deref(),
                reference: args.read.reference.as_deref(),
                units: units.as_deref().or(cal.units.as_deref()),
                same_divot: args.same_divot,
                tolerance: args.tolerance,
            };
            write_page(path, &ctx, out)?
        }
    };
    let text = if args.json {
        report.to_json() + "\n"
    } else {
        human(&report, &args, units.as_deref().or(cal.units.as_deref()))
    };
    std::io::stdout()
        .write_all(text.as_bytes())
        .map_err(|e| crate::error::write_error("stdout", e))?;
    if report.check.verdict == Verdict::Changed {
        if let Some(t) = args.tolerance {
            return Err(CliError::limit(format!(
                "the tip has moved by {} (95% interval {} to {}), more than --tolerance {t}: recalibrate",
                sig(report.distance),
                sig(report.check.interval.0),
                sig(report.check.interval.1)
            )));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `--tolerance` and `--tracker-accuracy` refused before anything is read.
fn check_numbers(args: &Args) -> CliResult<()> {
    if let Some(t) = args.tolerance {
        if !(t.is_finite() && t >= 0.0) {
            return Err(CliError::input(format!(
                "--tolerance {t}: must be a non-negative number"
            )));
        }
    }
    if let Some(a) = args.tracker_accuracy {
        if !(a.is_finite() && a > 0.0) {
            return Err(CliError::input(format!(
                "--tracker-accuracy {a}: must be a positive number (the tracker's RMS accuracy, input units)"
            )));
        }
    }
    Ok(())
}

/// `--same-divot` needs the stored pivot, in the frame the recording is read in.
fn check_same_divot(args: &Args, cal: &StoredCalibration, in_reference: bool) -> CliResult<()> {
    let frame = frame_name(in_reference);
    if cal.pivot.is_none() {
        return Err(CliError::input(format!(
            "--same-divot compares with the stored pivot, which {} does not hold; use the .json calibration",
            args.calibration
        )));
    }
    if let Some(f) = cal.frame.as_deref().filter(|f| *f != frame) {
        return Err(CliError::input(format!(
            "--same-divot: the stored pivot is in the {f} frame, the recording is read in the {frame} frame{}",
            if in_reference {
                "; leave out --reference"
            } else {
                "; give --reference NAME"
            }
        )));
    }
    Ok(())
}

/// The check the arguments ask for, against what the stored calibration includes.
fn request_of(args: &Args, cal: &StoredCalibration) -> Request {
    Request {
        tolerance: args.tolerance,
        same_divot: args.same_divot,
        tracker_accuracy: args
            .tracker_accuracy
            .map(|rms| pivotcal_core::accuracy::Accuracy {
                rms,
                kind: args.tracker_kind,
            }),
        stored_includes_accuracy: cal.tracker_accuracy.is_some(),
        ..Request::default()
    }
}

/// Writes the page of a check (also of a refused one, showing why) and passes the
/// check on.
fn write_page(
    path: &str,
    ctx: &pivotcal_report::verify::VerifyContext,
    out: pivotcal_engine::VerifyOutcome,
) -> CliResult<VerifyReport> {
    use pivotcal_report::verify::{render_verify, Checked};
    match out.result {
        Ok(report) => {
            let data = out
                .data
                .transpose()?
                .ok_or_else(|| CliError::input(format!("{path}: no data for the report")))?;
            crate::outfile::write_page(path, render_verify(ctx, &Checked::Done(&report), &data))?;
            eprintln!("pivotcal: report written to {path}");
            Ok(report)
        }
        Err(e) => {
            let reason = match &e {
                pivotcal_engine::Error::NoCheck { source, .. } => source.to_string(),
                _ => String::new(),
            };
            let err = CliError::from(e);
            match out.data {
                Some(Ok(data)) if err.code == 3 => {
                    let shown = Checked::Refused {
                        reason,
                        message: &err.message,
                    };
                    crate::outfile::write_page(path, render_verify(ctx, &shown, &data))?;
                    eprintln!("pivotcal: report written to {path} (the check was refused)");
                }
                Some(Err(e)) => eprintln!("pivotcal: no report written: {e}"),
                _ => eprintln!("pivotcal: no report written (no pose could be looked at)"),
            }
            Err(err)
        }
    }
}

fn human(r: &VerifyReport, args: &Args, units: Option<&str>) -> String {
    let u = units.map(|u| format!(" {u}")).unwrap_or_default();
    let d = crate::output::decimals(r.stored_tip.iter().fold(0.0f64, |m, v| m.max(v.abs())), 7);
    let mut s = String::new();
    let _ = writeln!(s, "input            {}", r.input);
    let _ = writeln!(
        s,
        "calibration      {} (tip {:.d$} {:.d$} {:.d$}{u}; {})",
        args.calibration,
        r.stored_tip[0],
        r.stored_tip[1],
        r.stored_tip[2],
        if r.stored_uncertainty {
            "its uncertainty included"
        } else {
            "the file holds no uncertainty: taken as exact"
        }
    );
    let _ = writeln!(
        s,
        "poses            {} used of {} read",
        r.poses_used, r.poses_total
    );
    observed_lines(&mut s, r, &u);
    if !r.observed.is_empty() {
        let _ = writeln!(
            s,
            "tip moved        {}{u}, by [{} {} {}] (tool frame){}",
            sig(r.distance),
            sig(r.change[0]),
            sig(r.change[1]),
            sig(r.change[2]),
            if r.observed.len() < 3 && r.mode != "same-divot" {
                " in the observed directions"
            } else {
                ""
            }
        );
        if let [Some(lo), Some(hi)] = r.interval {
            let _ = writeln!(
                s,
                "{:.0}% interval     {} to {}{u}",
                r.level * 100.0,
                sig(lo),
                sig(hi)
            );
        }
    }
    let _ = writeln!(
        s,
        "uncertainty      {}",
        match r.tracker_accuracy {
            Some(a) => format!(
                "includes the tracker's stated accuracy ({a}{u} RMS, {}) for both recordings",
                r.tracker_kind.unwrap_or("optical")
            ),
            None => "covers the recordings' noise only (not the tracker's systematic error: give --tracker-accuracy MM)".to_string(),
        }
    );
    if let Some(t) = r.tolerance {
        let _ = writeln!(s, "tolerance        {t}{u}");
    }
    let verdict = verdict_words(r, &u);
    let _ = writeln!(s, "verdict          {verdict}");
    for w in &r.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    let label = if r.check.verdict == Verdict::CannotTell {
        "because"
    } else {
        "note   "
    };
    for reason in &r.reasons {
        let _ = writeln!(s, "  {label}        {reason}");
    }
    if r.check.verdict == Verdict::CannotTell && !r.unobserved.is_empty() && !args.same_divot {
        let _ = writeln!(
            s,
            "  to tell        pivot the tool 20-40 deg about its tip in the divot, or, in the divot the calibration was made in, use --same-divot"
        );
    }
    s
}

/// The lines on what the check could see: the stored pivot read against, or the
/// tool-frame directions the tool turned about enough (and those it did not).
fn observed_lines(s: &mut String, r: &VerifyReport, u: &str) {
    if r.mode == "same-divot" {
        let _ = writeln!(
            s,
            "read against     the stored pivot (the same divot, not moved since the calibration)"
        );
    } else {
        match r.observed.len() {
            3 => {
                let turns: Vec<String> = r
                    .observed
                    .iter()
                    .map(|o| format!("{:.1}", o.rotation_deg))
                    .collect();
                let _ = writeln!(
                    s,
                    "observed         every tool-frame direction (turned {} deg RMS)",
                    turns.join("/")
                );
            }
            0 => {
                let _ = writeln!(
                    s,
                    "observed         no direction: the tool did not turn enough to see a change"
                );
            }
            _ => {
                for o in &r.observed {
                    let _ = writeln!(
                        s,
                        "observed         [{:.3} {:.3} {:.3}] (turned {:.1} deg RMS; sd of the change along it {}{u})",
                        o.direction[0],
                        o.direction[1],
                        o.direction[2],
                        o.rotation_deg,
                        sig(o.sd)
                    );
                }
                for o in &r.unobserved {
                    let _ = writeln!(
                        s,
                        "not observed     [{:.3} {:.3} {:.3}] (turned {:.2} deg RMS): a change along it cannot be seen",
                        o.direction[0], o.direction[1], o.direction[2], o.rotation_deg
                    );
                }
            }
        }
    }
}

/// The verdict in words, at the check's confidence level.
fn verdict_words(r: &VerifyReport, u: &str) -> String {
    let level = format!("{:.0}%", r.level * 100.0);
    match r.check.verdict {
        Verdict::Unchanged => format!(
            "unchanged: the tip is within the tolerance in every direction, with {level} confidence"
        ),
        Verdict::Changed if r.tolerance.is_some() => format!(
            "changed: the tip has moved more than the tolerance, with {level} confidence; recalibrate"
        ),
        Verdict::Changed => {
            format!("changed: the tip has moved, with {level} confidence (give --tolerance to judge it)")
        }
        Verdict::NoChangeDetected => format!(
            "no change detected: the tip is within {}{u} of the calibration ({level}); give --tolerance to judge that",
            r.interval[1].map(sig).unwrap_or_else(|| "?".into())
        ),
        _ => "cannot tell".to_string(),
    }
}
