//! `pivotcal calibrate --live SOURCE`: calibrate while the user pivots. The loop is
//! source -> [`LiveCalibration`] (the engine's: the accumulation, the stop rule) ->
//! the view (`crate::view`); `calibrate` turns what it collected into the output, as
//! for a file.

use crate::error::{CliError, CliResult};
use crate::input::InputArgs;
use crate::session::{refuse_file_options, LiveArgs, LiveSession, PoseCsv};
use pivotcal_core::{Reference, Tracker};
use pivotcal_engine::{
    LiveCalibration, LiveFrame, LiveOutcome, LivePairing, LiveReport, Note, Options, StopReason,
    StopRule,
};
use pivotcal_live::LiveEvent;
use std::time::{Duration, Instant};

/// The live options of `calibrate`.
#[derive(clap::Args, Debug, Clone)]
#[command(next_help_heading = "Live (with --live SOURCE)")]
pub struct LiveCalibrate {
    /// Calibrate from a live source instead of a file:
    /// igtl://HOST[:PORT][/DEVICE][?reference=DEVICE] or vrpn://TRACKER@HOST[:PORT]
    /// (vrpn+tcp:// for TCP only, ?sensor=N).
    #[arg(long, value_name = "SOURCE")]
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

impl LiveCalibrate {
    /// The first live-only option given, if any.
    pub fn first_given(&self) -> Option<&'static str> {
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

    fn rule(&self) -> StopRule {
        StopRule {
            until_ci: self.until_ci,
            min_coverage_deg: self.min_coverage,
            poses: self.poses,
            seconds: self.seconds,
        }
    }

    /// What the run was asked to reach, for the message when the source gives up.
    fn target(&self) -> Option<String> {
        match (self.poses, self.until_ci, self.seconds) {
            (Some(n), _, _) => Some(format!("the {n} asked for (--poses)")),
            (None, Some(ci), _) => Some(format!("what --until-ci {ci} needs")),
            (None, None, Some(s)) => Some(format!("{s} s (--seconds)")),
            _ => None,
        }
    }
}

/// Runs the live part of `calibrate --live`: every pose received, and how the run
/// ended, for the calibration to finish as on a file.
pub fn collect(
    live: &LiveCalibrate,
    read: &InputArgs,
    source: &str,
    options: &mut Options,
) -> CliResult<(LiveOutcome, LiveReport)> {
    refuse_file_options(read)?;
    if let Some(ci) = live.until_ci {
        if !(ci.is_finite() && ci > 0.0) {
            return Err(CliError::input(format!(
                "--until-ci {ci}: must be a positive number"
            )));
        }
    }
    let mut session = LiveSession::open(
        source,
        &live.conn,
        live.seconds,
        live.poses,
        read.reference.as_deref(),
    )?;
    session.set_invert(read.invert);
    if let (Some(ci), Some(a)) = (live.until_ci, options.tracker_accuracy) {
        session.say(&format!(
            "--until-ci {ci} with --tracker-accuracy {a}: the 95% radius includes the tracker's systematic error, which more poses do not shrink; if {ci} is below what it allows for the motion, the run stops and says so"
        ));
    }
    if let Some(name) = session.spec().reference() {
        options.reference = Some(name.to_string());
    }
    if session.has_reference() {
        session.say("calibrating in the reference frame (inverse(Reference) * Tool)");
        collect_in::<Reference>(live, source, session, options)
    } else {
        collect_in::<Tracker>(live, source, session, options)
    }
}

/// How often the view is redrawn: no faster than the eye reads it.
const REDRAW: Duration = Duration::from_millis(100);

fn collect_in<W: LiveFrame>(
    live: &LiveCalibrate,
    name: &str,
    mut session: LiveSession,
    options: &Options,
) -> CliResult<(LiveOutcome, LiveReport)> {
    let mut record = live.record.as_deref().map(PoseCsv::create).transpose()?;
    let pairing = match (session.spec().reference(), session.spec().max_gap()) {
        (Some(r), Some(max_gap_s)) => Some(LivePairing {
            reference: r.to_string(),
            max_gap_s,
        }),
        _ => None,
    };
    let mut cal = LiveCalibration::<W>::new(name, options.clone(), live.rule(), pairing);
    let mut view = crate::view::Shown::default();
    let mut last_draw = Instant::now() - REDRAW;
    while let Some(event) = session.next() {
        let p = match &event {
            LiveEvent::Pose(p) => p,
            LiveEvent::Skipped { reason, .. } => {
                cal.push_unusable(reason.clone());
                continue;
            }
            _ => continue,
        };
        let reference = p.reference.as_ref().map(|r| (&r.pose, r.gap));
        let step = cal.push(p.time, session.elapsed(), &p.pose, reference);
        if let (Some(rec), Some(pose)) = (&mut record, &step.recorded) {
            rec.write_recorded(p.time, pose)?;
        }
        session.progress(cal.len());
        if let Some(Note::Rejected { new, total }) = step.note {
            view.note(
                &session,
                format!("the tip slipped: {new} poses rejected ({total} in all)"),
            );
        }
        if let Some(stop) = &step.stop {
            announce(&session, stop, cal.len());
            session.stop();
            break;
        }
        if last_draw.elapsed() >= REDRAW {
            last_draw = Instant::now();
            view.draw(&mut session, &cal.status(), live.poses);
        }
    }
    finish(live, name, session, cal, options)
}

/// Says why the run stopped, when the user should hear it.
fn announce(session: &LiveSession, stop: &StopReason, used: u64) {
    if let StopReason::BelowAccuracy {
        radius,
        floor,
        target,
        accuracy,
    } = stop
    {
        let sig = crate::output::sig;
        session.say(&format!(
            "--until-ci {target} cannot be reached: the tracker's accuracy (--tracker-accuracy {accuracy}) alone gives this motion a 95% radius of {}, which more poses do not shrink; stopping at {used} poses with the radius at {} (tilt the tool wider to lower the floor, or ask for --until-ci {} or more)",
            sig(*floor),
            sig(*radius),
            sig(radius * 1.05)
        ));
    }
}

/// The end of the run: the summary lines, and the failure when the source did not
/// deliver what was asked.
fn finish<W: LiveFrame>(
    live: &LiveCalibrate,
    name: &str,
    mut session: LiveSession,
    cal: LiveCalibration<W>,
    options: &Options,
) -> CliResult<(LiveOutcome, LiveReport)> {
    let summary = session.finish();
    let used = cal.len();
    if used > 0 {
        eprintln!(
            "pivotcal: while pivoting: {used} poses {}",
            crate::view::plain(&cal.status())
        );
    }
    eprintln!("pivotcal: {used} pose(s) received{summary}");
    let outcome = cal.finish();
    if let Some(e) = session
        .failure(used, live.target())
        .filter(|_| !outcome.reached())
    {
        if used >= 3 {
            // What arrived is worth seeing, but not saving as the calibration asked for.
            match pivotcal_engine::calibrate(&outcome.poses, options) {
                Ok(report) => print!("{}", crate::output::human(&report)),
                Err(e) => eprintln!("pivotcal: {}", CliError::from(e)),
            }
            let kept = live
                .record
                .as_deref()
                .map(|r| format!("; every pose received is in {r}"))
                .unwrap_or_default();
            return Err(CliError::input(format!(
                "{e}; the calibration above is of the poses received and was not saved{kept}"
            )));
        }
        return Err(e);
    }
    if used == 0 {
        return Err(CliError::input(format!(
            "{name}: no pose received{}",
            session
                .last_problem()
                .map(|p| format!(" ({p})"))
                .unwrap_or_default()
        )));
    }
    Ok((outcome, session.live_report()))
}
