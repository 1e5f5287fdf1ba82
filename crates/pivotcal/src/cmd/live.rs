//! Live subcommands and their shared plumbing: `pivotcal calibrate --live SOURCE`
//! (calibrate while the user pivots, with a live display of the estimate, its 95%
//! radius and the orientation coverage) and `pivotcal digitize --live SOURCE` (the
//! wand as a measuring device). `pivotcal record` (in `record.rs`) uses the same
//! session: Ctrl-C handling, a time limit, a progress line on stderr, and
//! connection news in plain words.
//!
//! `calibrate` and `digitize` on files keep their own arguments; an invocation with
//! `--live` is parsed here instead (see [`live_invocation`]), so the file commands need
//! no optional input.

use crate::cmd::digitize::load_calibration;
use crate::error::{write_error, CliError, CliResult};
use crate::output::{calibration_file, RunInfo};
use clap::Parser;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pivotcal_core::{
    motion, Accumulator, Calibration, Frame, Point, Pose, Reference, ResidualStats, Solution, Tool,
    Tracker,
};
use pivotcal_live::{LiveEvent, LivePose, LiveSource, ReconnectPolicy, SourceSpec};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::Write;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Connection options shared by the live subcommands.
#[derive(clap::Args, Debug, Clone)]
pub struct LiveArgs {
    /// Give up after this many failed reconnection attempts in a row (0: never
    /// reconnect). With the default, about 25 s without a server.
    #[arg(long, value_name = "N", default_value_t = 15)]
    pub max_reconnects: u32,
    /// Seconds allowed for one connection attempt.
    #[arg(long, value_name = "S", default_value_t = 3.0)]
    pub connect_timeout: f64,
    /// Pair each tool pose with the latest pose of this OpenIGTLink device (a moving
    /// reference) and work in its frame; the same as `?reference=NAME` in the source.
    #[arg(long, value_name = "NAME")]
    pub reference: Option<String>,
}

/// A live source with its stop flag, Ctrl-C handler, time limit and progress line.
pub struct LiveSession {
    source: LiveSource,
    stop: Arc<AtomicBool>,
    interrupted: Arc<AtomicBool>,
    bar: ProgressBar,
    has_reference: bool,
    connections: u32,
    last_problem: Option<String>,
    /// Messages for the tool that held no usable pose, by reason.
    pub skipped: BTreeMap<String, usize>,
    /// Arrival index of each pose or skipped message (for `outliers`).
    pub index: usize,
    /// Arrival indices of skipped messages.
    pub skipped_indices: Vec<usize>,
    gave_up: bool,
    started: Instant,
    last_status: Instant,
}

impl LiveSession {
    /// Opens `source` (not yet connected), installs Ctrl-C, and arms the time limit.
    pub fn open(
        source: &str,
        args: &LiveArgs,
        seconds: Option<f64>,
        poses: Option<u64>,
    ) -> CliResult<Self> {
        let spec: SourceSpec = source
            .parse()
            .map_err(|e: pivotcal_live::SourceError| CliError::input(e.to_string()))?;
        if !(args.connect_timeout.is_finite() && args.connect_timeout > 0.0) {
            return Err(CliError::input(format!(
                "--connect-timeout {}: must be a positive number of seconds",
                args.connect_timeout
            )));
        }
        if let Some(s) = seconds {
            if !(s.is_finite() && s > 0.0) {
                return Err(CliError::input(format!(
                    "--seconds {s}: must be a positive number"
                )));
            }
        }
        let has_reference = spec.reference().is_some();
        let policy = ReconnectPolicy {
            max_attempts: Some(args.max_reconnects),
            connect_timeout: Duration::from_secs_f64(args.connect_timeout),
            ..ReconnectPolicy::default()
        };
        let source = LiveSource::new(spec, policy);
        let stop = source.stop_flag();
        let interrupted = Arc::new(AtomicBool::new(false));
        {
            let stop = stop.clone();
            let interrupted = interrupted.clone();
            // A second session in one process keeps the first handler; both set flags.
            let _ = ctrlc::set_handler(move || {
                interrupted.store(true, Ordering::SeqCst);
                stop.store(true, Ordering::SeqCst);
            });
        }
        if let Some(s) = seconds {
            let stop = stop.clone();
            let deadline = Instant::now() + Duration::from_secs_f64(s);
            std::thread::spawn(move || {
                while Instant::now() < deadline && !stop.load(Ordering::SeqCst) {
                    std::thread::sleep(Duration::from_millis(20));
                }
                stop.store(true, Ordering::SeqCst);
            });
        }
        let bar = ProgressBar::with_draw_target(poses, ProgressDrawTarget::stderr());
        let style = match poses {
            Some(_) => ProgressStyle::with_template("{bar:30} {pos}/{len} poses {elapsed} {msg}"),
            None => ProgressStyle::with_template("{spinner} {pos} poses {elapsed} {msg}"),
        };
        if let Ok(style) = style {
            bar.set_style(style);
        }
        bar.enable_steady_tick(Duration::from_millis(200));
        Ok(LiveSession {
            source,
            stop,
            interrupted,
            bar,
            has_reference,
            connections: 0,
            last_problem: None,
            skipped: BTreeMap::new(),
            index: 0,
            skipped_indices: Vec::new(),
            gave_up: false,
            started: Instant::now(),
            last_status: Instant::now() - Duration::from_secs(2),
        })
    }

    /// The source as parsed (with `--reference` applied).
    pub fn spec(&self) -> &SourceSpec {
        self.source.spec()
    }

    /// Whether poses come paired with a reference (and are used in its frame).
    pub fn has_reference(&self) -> bool {
        self.has_reference
    }

    /// Prints a line on stderr without tearing the progress line.
    pub fn say(&self, message: &str) {
        self.bar.suspend(|| eprintln!("pivotcal: {message}"));
    }

    /// Sets the progress count.
    pub fn progress(&self, n: u64) {
        self.bar.set_position(n);
    }

    /// Sets the text after the progress count. When stderr is not a terminal (no
    /// progress line), the text is printed as a line once a second instead.
    pub fn set_message(&mut self, m: String) {
        if self.bar.is_hidden() {
            if self.last_status.elapsed() >= Duration::from_secs(1) {
                self.last_status = Instant::now();
                eprintln!("pivotcal: {} poses {m}", self.bar.position());
            }
        } else {
            self.bar.set_message(m);
        }
    }

    /// Asks the source to stop (it finishes cleanly).
    pub fn stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
    }

    /// Whether Ctrl-C stopped the session.
    pub fn interrupted(&self) -> bool {
        self.interrupted.load(Ordering::SeqCst)
    }

    /// Why the last connection failed, if one did.
    pub fn last_problem(&self) -> Option<&str> {
        self.last_problem.as_deref()
    }

    /// The next event; connection news is printed, skipped messages counted.
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> Option<LiveEvent> {
        let event = self.source.next_event()?;
        match &event {
            LiveEvent::Connected { peer } => {
                self.connections += 1;
                let again = if self.connections > 1 { "re" } else { "" };
                self.say(&format!("{again}connected to {peer}"));
            }
            LiveEvent::Disconnected { reason } => {
                self.last_problem = Some(reason.clone());
                self.say(&format!("connection lost: {reason}"));
            }
            LiveEvent::Reconnecting {
                attempt,
                delay_seconds,
            } => {
                self.say(&format!(
                    "reconnecting in {delay_seconds:.2} s (attempt {attempt})"
                ));
            }
            LiveEvent::GaveUp { reason } => {
                self.gave_up = true;
                self.last_problem = Some(reason.clone());
                self.say(&format!("giving up: {reason}"));
            }
            LiveEvent::Notice(n) => self.say(&format!("note: {n}")),
            LiveEvent::Skipped { reason, .. } => {
                *self.skipped.entry(reason.to_string()).or_default() += 1;
                self.skipped_indices.push(self.index);
                self.index += 1;
            }
            LiveEvent::Pose(_) => self.index += 1,
        }
        Some(event)
    }

    /// Ends the progress line; returns a summary suffix for the final message.
    pub fn finish(&mut self) -> String {
        self.bar.finish_and_clear();
        let mut s = format!(" in {:.1} s", self.started.elapsed().as_secs_f64());
        if self.connections > 1 {
            s += &format!(", {} reconnection(s)", self.connections - 1);
        }
        for (reason, n) in &self.skipped {
            s += &format!("; {n} message(s) skipped ({reason})");
        }
        if self.interrupted() {
            s += "; stopped by Ctrl-C";
        } else if self.gave_up {
            s += "; the source gave up";
        }
        s
    }
}

/// A canonical pose CSV (`time,x,y,z,qw,qx,qy,qz`), written line by line straight to
/// the file (no user-space buffer), so every pose written survives a crash.
pub struct PoseCsv {
    file: File,
    path: String,
}

impl PoseCsv {
    /// Creates the file and writes the header.
    pub fn create(path: &str) -> CliResult<Self> {
        let mut file = File::create(path).map_err(|e| write_error(path, e))?;
        file.write_all(b"time,x,y,z,qw,qx,qy,qz\n")
            .map_err(|e| write_error(path, e))?;
        Ok(PoseCsv {
            file,
            path: path.to_string(),
        })
    }

    /// Appends one pose (numbers in shortest round-trip form: nothing is lost).
    pub fn write<W: Frame>(&mut self, time: f64, pose: &Pose<Tool, W>) -> CliResult<()> {
        let t = pose.translation();
        let q = pose.quaternion();
        let line = format!(
            "{time},{},{},{},{},{},{},{}\n",
            t.x, t.y, t.z, q.w, q.i, q.j, q.k
        );
        self.file
            .write_all(line.as_bytes())
            .map_err(|e| write_error(&self.path, e))
    }
}

/// `pivotcal calibrate --live`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal calibrate --live igtl://localhost/StylusToTracker --until-ci 0.5 --out cal.json --record rec.csv\n  pivotcal calibrate --live vrpn://Tracker0@hiball --until-ci 0.0005\n\nPivot the tool about its tip; the display shows the poses collected, the orientation coverage, the current tip with its 95% radius and the error figures. It stops by itself once the 95% radius is below --until-ci and the coverage is sufficient, or on Ctrl-C, then prints the same result as `pivotcal calibrate FILE`.\n\nExit codes: 0 ok, 2 bad source or no poses, 3 the poses cannot give a calibration, 4 a --max-* limit failed."
)]
pub struct CalibrateLiveArgs {
    /// The source: igtl://HOST[:PORT][/DEVICE][?reference=DEVICE] or vrpn://TRACKER@HOST[:PORT].
    #[arg(long, value_name = "SOURCE")]
    pub live: String,
    /// Stop once the tip's 95% confidence radius (largest semi-axis) is below this
    /// (input units) and the coverage is sufficient.
    #[arg(long, value_name = "MM")]
    pub until_ci: Option<f64>,
    /// Coverage needed to stop: RMS rotation (degrees) seen by the worst-covered
    /// tool-frame direction.
    #[arg(long, value_name = "DEG", default_value_t = motion::WARN_AXIS_DEG)]
    pub min_coverage: f64,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
    /// Stop after this many poses.
    #[arg(long, value_name = "N")]
    pub poses: Option<u64>,
    /// Save the result as JSON (what `pivotcal digitize --calibration` reads).
    #[arg(long, value_name = "FILE")]
    pub out: Option<String>,
    /// Also save every pose received as a CSV, to re-run the calibration offline.
    #[arg(long, value_name = "FILE")]
    pub record: Option<String>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Exit with code 4 if rms_distance exceeds this (input units).
    #[arg(long, value_name = "X")]
    pub max_rms_distance: Option<f64>,
    #[command(flatten)]
    pub conn: LiveArgs,
}

/// `pivotcal digitize --live`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal digitize --live igtl://localhost/StylusToTracker --calibration cal.json > tips.csv\n  pivotcal digitize --live igtl://localhost/StylusToTracker --calibration cal.json --mean --seconds 3"
)]
pub struct DigitizeLiveArgs {
    /// The source.
    #[arg(long, value_name = "SOURCE")]
    pub live: String,
    /// The calibration written by `pivotcal calibrate --out`.
    #[arg(long, value_name = "FILE")]
    pub calibration: String,
    /// Average the tip over the run (hold the tip on one point) instead of one line per pose.
    #[arg(long)]
    pub mean: bool,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
    /// Stop after this many poses.
    #[arg(long, value_name = "N")]
    pub poses: Option<u64>,
    #[command(flatten)]
    pub conn: LiveArgs,
}

#[derive(Parser)]
#[command(name = "pivotcal")]
struct LiveCli {
    #[command(subcommand)]
    command: LiveCommand,
}

#[derive(clap::Subcommand)]
enum LiveCommand {
    /// Calibrate the tip while the user pivots the tool.
    Calibrate(CalibrateLiveArgs),
    /// Stream measured tip positions from a live source.
    Digitize(DigitizeLiveArgs),
}

/// When the command line is `calibrate --live ...` or `digitize --live ...`, runs it.
pub fn live_invocation() -> Option<CliResult<ExitCode>> {
    let args: Vec<String> = std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    let sub = args.get(1)?;
    if sub != "calibrate" && sub != "digitize" {
        return None;
    }
    if !args[2..]
        .iter()
        .any(|a| a == "--live" || a.starts_with("--live="))
    {
        return None;
    }
    let cli = LiveCli::parse_from(&args);
    Some(match cli.command {
        LiveCommand::Calibrate(a) => calibrate(a),
        LiveCommand::Digitize(a) => digitize(a),
    })
}

/// Runs `calibrate --live`.
pub fn calibrate(args: CalibrateLiveArgs) -> CliResult<ExitCode> {
    if let Some(ci) = args.until_ci {
        if !(ci.is_finite() && ci > 0.0) {
            return Err(CliError::input(format!(
                "--until-ci {ci}: must be a positive number"
            )));
        }
    }
    let session = LiveSession::open(&args.live, &args.conn, args.seconds, args.poses)?;
    if session.has_reference() {
        session.say("calibrating in the reference frame (inverse(Reference) * Tool)");
        calibrate_in::<Reference>(args, session, |p| p.in_reference())
    } else {
        calibrate_in::<Tracker>(args, session, |p| Some(p.pose))
    }
}

/// The live display line: poses, coverage, tip, 95% radius, error figures.
fn display<W: Frame>(acc: &Accumulator<W>) -> (String, Option<(f64, f64)>) {
    let m = motion::Motion::from_s_rr(&acc.s_rr(), acc.len());
    let weak = m.weakest_direction();
    let coverage = format!(
        "coverage {:.1}/{:.1}/{:.1} deg (rotate across [{:.2} {:.2} {:.2}])",
        m.direction_spread_deg[0],
        m.direction_spread_deg[1],
        m.direction_spread_deg[2],
        weak.x,
        weak.y,
        weak.z
    );
    if acc.len() < 10 {
        return (coverage, None);
    }
    match Solution::from_accumulator(acc) {
        Ok(sol) => {
            let n = sol.poses as f64;
            let ssr = sol.sum_squares;
            let cal = Calibration::new(sol, &ResidualStats::new());
            let r95 = cal.tip_ellipsoid(0.95).semi_axes[0];
            let t = cal.tip.to_array();
            (
                format!(
                    "| {coverage} | tip [{:.3} {:.3} {:.3}] 95% radius {:.3} | rms_distance {:.3} rms_component {:.3}",
                    t[0],
                    t[1],
                    t[2],
                    r95,
                    (ssr / n).sqrt(),
                    (ssr / (3.0 * n)).sqrt()
                ),
                Some((r95, m.direction_spread_deg[2])),
            )
        }
        Err(e) => (format!("| {coverage} | {e}"), None),
    }
}

fn calibrate_in<W: Frame>(
    args: CalibrateLiveArgs,
    mut session: LiveSession,
    extract: impl Fn(&LivePose) -> Option<Pose<Tool, W>>,
) -> CliResult<ExitCode> {
    let mut record = args.record.as_deref().map(PoseCsv::create).transpose()?;
    let mut acc = Accumulator::<W>::new();
    let mut poses: Vec<Pose<Tool, W>> = Vec::new();
    let mut last_display = Instant::now() - Duration::from_secs(1);
    let mut reached = false;
    let mut largest_gap = 0.0f64;
    while let Some(event) = session.next() {
        let LiveEvent::Pose(p) = &event else { continue };
        let Some(pose) = extract(p) else { continue };
        if let Some(r) = &p.reference {
            largest_gap = largest_gap.max(r.gap);
        }
        if let Some(r) = &mut record {
            r.write(p.time, &pose)?;
        }
        acc.add(&pose);
        poses.push(pose);
        session.progress(poses.len() as u64);
        if args.poses.is_some_and(|n| poses.len() as u64 >= n) {
            session.stop();
            break;
        }
        // Solving is cheap (microseconds), but the display need not change faster than
        // the eye reads it.
        if last_display.elapsed() >= Duration::from_millis(100)
            || args.until_ci.is_some() && poses.len().is_multiple_of(50)
        {
            last_display = Instant::now();
            let (line, state) = display(&acc);
            session.set_message(line);
            if let (Some(limit), Some((r95, coverage))) = (args.until_ci, state) {
                if poses.len() >= 30 && r95 < limit && coverage >= args.min_coverage {
                    reached = true;
                    session.stop();
                }
            }
        }
    }
    let summary = session.finish();
    if !poses.is_empty() {
        eprintln!("pivotcal: final: {} poses {}", poses.len(), display(&acc).0);
    }
    eprintln!("pivotcal: {} pose(s) received{summary}", poses.len());
    if poses.is_empty() {
        return Err(CliError::input(format!(
            "{}: no pose received{}",
            args.live,
            session
                .last_problem()
                .map(|p| format!(" ({p})"))
                .unwrap_or_default()
        )));
    }
    let solution = Solution::from_accumulator(&acc).map_err(|e| {
        CliError::no_calibration(format!(
            "{}: cannot calibrate from {} pose(s): {e}; pivot the tool more widely about its tip",
            args.live,
            poses.len()
        ))
    })?;
    let cal = Calibration::with_residuals(solution, &poses);
    let mut warnings = Vec::new();
    if let (Some(limit), false) = (args.until_ci, reached) {
        warnings.push(format!(
            "stopped before the 95% radius went below --until-ci {limit} with sufficient coverage: the tip is {:.4} by its 95% radius",
            cal.tip_ellipsoid(0.95).semi_axes[0]
        ));
    }
    let mut skipped = session.skipped.clone();
    let unpaired = session.index - session.skipped_indices.len() - poses.len();
    if unpaired > 0 {
        skipped.insert("no reference pose".into(), unpaired);
    }
    let info = RunInfo {
        input: format!("{} (live)", args.live),
        poses_total: session.index,
        outliers: session.skipped_indices.clone(),
        skipped,
        method: "one-step",
        robust: "none",
        units: None,
        warnings,
    };
    let mut file = calibration_file(&cal, &info);
    if let (Some(name), Some(max_gap)) = (session.spec().reference(), session.spec().max_gap()) {
        // The pairing rule and the largest time gap used (issue: moving reference).
        eprintln!(
            "pivotcal: each pose paired with the latest {name:?} pose no more than {max_gap} s away; largest gap used {largest_gap:.4} s"
        );
        file.extra.insert(
            "reference_pairing".into(),
            serde_json::json!({"reference": name, "rule": "latest reference pose in the same stream", "max_gap_s": max_gap, "largest_gap_s": largest_gap}),
        );
    }
    crate::output::emit(
        &file,
        args.out.as_deref(),
        None,
        args.json,
        args.max_rms_distance,
    )
}

/// Runs `digitize --live`.
pub fn digitize(args: DigitizeLiveArgs) -> CliResult<ExitCode> {
    let cal = load_calibration(&args.calibration)?;
    let tip = Point::<Tool>::new(cal.tip[0], cal.tip[1], cal.tip[2]);
    let mut session = LiveSession::open(&args.live, &args.conn, args.seconds, args.poses)?;
    let want = if session.has_reference() {
        Reference::NAME
    } else {
        Tracker::NAME
    };
    if cal.frame != want {
        session.say(&format!(
            "warning: the calibration's pivot is in the {} frame, the points are measured in the {want} frame",
            cal.frame
        ));
    }
    let mut out = std::io::stdout().lock();
    let werr = |e| write_error("stdout", e);
    if !args.mean {
        writeln!(out, "time,x,y,z").map_err(werr)?;
        out.flush().map_err(werr)?;
    }
    let mut n = 0u64;
    let mut mean = crate::output::MeanPoint::default();
    while let Some(event) = session.next() {
        let LiveEvent::Pose(p) = &event else { continue };
        let point = match p.in_reference() {
            Some(r) => r.transform_point(&tip).coords,
            None if session.has_reference() => continue,
            None => p.pose.transform_point(&tip).coords,
        };
        n += 1;
        session.progress(n);
        let last = args.poses.is_some_and(|k| n >= k);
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
    if n == 0 {
        return Err(CliError::input(format!(
            "{}: no pose received{}",
            args.live,
            session
                .last_problem()
                .map(|p| format!(" ({p})"))
                .unwrap_or_default()
        )));
    }
    if args.mean {
        out.write_all(mean.report(want, cal.units.as_deref()).as_bytes())
            .map_err(werr)?;
    }
    Ok(ExitCode::SUCCESS)
}
