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
    #[arg(long, value_name = "SOURCE", help = super::source_help("Calibrate from a live source instead of a file (a list of devices or sensors calibrates each tool on its own, with its own stop)"))]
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
    /// Serve a page that follows the run in a browser (the coverage map, the residuals
    /// over time, the radius against the target, where to tilt next) and shows the
    /// report once it ends, until Ctrl-C: on 127.0.0.1 at a free port (printed), or at
    /// HOST:PORT. It needs nothing from the network.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = crate::web::DEFAULT_ADDR)]
    pub view: Option<String>,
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
            (self.view.is_some(), "--view"),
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
) -> CliResult<(Vec<LiveTool>, LiveReport)> {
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
    let many = session.spec().tools().len() > 1;
    if session.has_reference() {
        session.say("calibrating in the reference frame (inverse(Reference) * Tool)");
    }
    match (session.has_reference(), many) {
        (true, false) => collect_in::<Reference>(live, source, session, options).map(one),
        (false, false) => collect_in::<Tracker>(live, source, session, options).map(one),
        (true, true) => collect_many::<Reference>(live, source, session, options),
        (false, true) => collect_many::<Tracker>(live, source, session, options),
    }
}

/// One tool's part of a live run.
pub struct LiveTool {
    /// Its device, where the source names several (`None`: the source's one tool).
    pub device: Option<String>,
    /// Its poses and how its run ended.
    pub outcome: LiveOutcome,
}

fn one((outcome, report): (LiveOutcome, LiveReport)) -> (Vec<LiveTool>, LiveReport) {
    (
        vec![LiveTool {
            device: None,
            outcome,
        }],
        report,
    )
}

/// One tool of a run of several: its calibration, and its `--record` file.
struct ToolState<W: LiveFrame> {
    device: String,
    cal: LiveCalibration<W>,
    record: Option<PoseCsv>,
}

/// A run of several tools of one source (`igtl://host/A,B`, `vrpn://T@host?sensor=0,1`):
/// each tool calibrated on its own with its own stop rule, its poses recorded to its
/// own file (`--record rec.csv`: `rec.<tool>.csv`); the run ends when every tool has
/// stopped (or on Ctrl-C, or when the source ends).
fn collect_many<W: LiveFrame>(
    live: &LiveCalibrate,
    name: &str,
    mut session: LiveSession,
    options: &Options,
) -> CliResult<(Vec<LiveTool>, LiveReport)> {
    let mut tools = tool_states::<W>(live, name, &session, options)?;
    let mut view = crate::view::Shown::default();
    let mut last_draw = Instant::now() - REDRAW;
    while let Some(event) = session.next() {
        let (device, p) = match &event {
            LiveEvent::Pose(p) => (&p.device, p),
            LiveEvent::Skipped { device, reason } => {
                if let Some(t) = tools.iter_mut().find(|t| t.device == *device) {
                    if t.cal.stopped().is_none() {
                        t.cal.push_unusable(reason.clone());
                    }
                }
                continue;
            }
            _ => continue,
        };
        let Some(t) = tools.iter_mut().find(|t| t.device == *device) else {
            continue;
        };
        if t.cal.stopped().is_some() {
            // Done: its calibration is of the poses up to its stop, as its file holds.
            continue;
        }
        let reference = p.reference.as_ref().map(|r| (&r.pose, r.gap));
        let step = t.cal.push(p.time, session.elapsed(), &p.pose, reference);
        if let (Some(rec), Some(pose)) = (&mut t.record, &step.recorded) {
            rec.write_recorded(p.time, pose)?;
        }
        let (device, used) = (t.device.clone(), t.cal.len());
        if let Some(Note::Rejected { new, total }) = step.note {
            view.note(
                &session,
                format!("{device}: the tip slipped: {new} poses rejected ({total} in all)"),
            );
        }
        if let Some(stop) = &step.stop {
            announce(&session, stop, used);
            session.say(&format!(
                "{device}: done at {used} poses ({})",
                stop_words(stop)
            ));
            if tools.iter().all(|t| t.cal.stopped().is_some()) {
                session.stop();
                break;
            }
        }
        session.progress(tools.iter().map(|t| t.cal.len()).min().unwrap_or(0));
        if last_draw.elapsed() >= REDRAW {
            last_draw = Instant::now();
            draw_many(&view, &mut session, &tools, live.poses);
        }
    }
    finish_many(live, name, session, tools)
}

/// Each tool's calibration and `--record` file, for a run of several.
fn tool_states<W: LiveFrame>(
    live: &LiveCalibrate,
    name: &str,
    session: &LiveSession,
    options: &Options,
) -> CliResult<Vec<ToolState<W>>> {
    let pairing = match (session.spec().reference(), session.spec().max_gap()) {
        (Some(r), Some(max_gap_s)) => Some(LivePairing {
            reference: r.to_string(),
            max_gap_s,
        }),
        _ => None,
    };
    let mut tools = Vec::new();
    for device in session.spec().tools() {
        let record = live
            .record
            .as_deref()
            .map(|r| PoseCsv::create(&crate::cmd::tools::per_tool(r, &device)))
            .transpose()?;
        let cal = LiveCalibration::<W>::new(name, options.clone(), live.rule(), pairing.clone());
        tools.push(ToolState {
            device,
            cal,
            record,
        });
    }
    if let Some(r) = &live.record {
        let files: Vec<String> = tools
            .iter()
            .map(|t| crate::cmd::tools::per_tool(r, &t.device))
            .collect();
        session.say(&format!(
            "recording each tool to its own file: {}",
            files.join(", ")
        ));
    }
    Ok(tools)
}

/// Redraws the terminal view and the browser view of a run of several tools.
fn draw_many<W: LiveFrame>(
    view: &crate::view::Shown,
    session: &mut LiveSession,
    tools: &[ToolState<W>],
    poses: Option<u64>,
) {
    let shown: Vec<crate::view::ToolShown<'_>> = tools
        .iter()
        .map(|t| crate::view::ToolShown {
            device: &t.device,
            status: t.cal.status(),
            stopped: t.cal.stopped().map(stop_words),
        })
        .collect();
    view.draw_many(session, &shown, poses);
    let web: Vec<crate::web::Tool<'_>> = shown
        .iter()
        .map(|t| crate::web::Tool {
            name: t.device,
            status: &t.status,
            stopped: t.stopped.clone(),
        })
        .collect();
    crate::web::update(&web, session.elapsed());
}

/// Why a tool's run stopped, in a few words.
fn stop_words(stop: &StopReason) -> String {
    let sig = crate::output::sig;
    match stop {
        StopReason::Poses { poses } => format!("{poses} poses"),
        StopReason::Seconds { seconds } => format!("{seconds} s"),
        StopReason::Radius { radius, target } => {
            format!("95% radius {} below {target}", sig(*radius))
        }
        StopReason::BelowAccuracy { floor, .. } => {
            format!("the tracker's accuracy floor {}", sig(*floor))
        }
        _ => "stopped".into(),
    }
}

/// The end of a run of several tools: a summary line per tool, and the failure when
/// the source did not deliver what was asked.
fn finish_many<W: LiveFrame>(
    live: &LiveCalibrate,
    name: &str,
    mut session: LiveSession,
    tools: Vec<ToolState<W>>,
) -> CliResult<(Vec<LiveTool>, LiveReport)> {
    let summary = session.finish();
    let total: u64 = tools.iter().map(|t| t.cal.len()).sum();
    for t in &tools {
        eprintln!(
            "pivotcal: {}: {} poses {}",
            t.device,
            t.cal.len(),
            crate::view::plain(&t.cal.status())
        );
    }
    eprintln!("pivotcal: {total} pose(s) received{summary}");
    let outcomes: Vec<LiveTool> = tools
        .into_iter()
        .map(|t| LiveTool {
            device: Some(t.device),
            outcome: t.cal.finish(),
        })
        .collect();
    let all_reached = outcomes.iter().all(|t| t.outcome.reached());
    if let Some(e) = session
        .failure(total, live.target())
        .filter(|_| !all_reached)
    {
        let kept = live
            .record
            .as_deref()
            .map(|_| "; every pose received is in the --record files".to_string())
            .unwrap_or_default();
        return Err(CliError::input(format!("{e}{kept}")));
    }
    if total == 0 {
        return Err(CliError::input(format!(
            "{name}: no pose received{}",
            session
                .last_problem()
                .map(|p| format!(" ({p})"))
                .unwrap_or_default()
        )));
    }
    Ok((outcomes, session.live_report()))
}

/// How often the view is redrawn: a few times a second, as fast as the eye reads it
/// and no faster, so that a 1 kHz tracker's run spends its time on the poses (the
/// stop rule is checked on every pose, not at this rate).
const REDRAW: Duration = Duration::from_millis(250);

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
            let status = cal.status();
            view.draw(&mut session, &status, live.poses);
            let tool = crate::web::Tool {
                name: "",
                status: &status,
                stopped: None,
            };
            crate::web::update(&[tool], session.elapsed());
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
