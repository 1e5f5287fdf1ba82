//! Live subcommands and their shared plumbing: `pivotcal calibrate --live SOURCE`
//! (calibrate while the user pivots, with a live display of the estimate, its 95%
//! radius and the orientation coverage) and `pivotcal digitize --live SOURCE` (the
//! wand as a measuring device). `pivotcal record` (in `record.rs`) uses the same
//! session: Ctrl-C handling, a time limit, a progress line on stderr, and
//! connection news in plain words.
//!
//! The calibration itself is the engine's, on every pose received: the same answer as
//! `pivotcal calibrate` gives on the `--record` file of the same run.

use crate::error::{write_error, CliError, CliResult};
use crate::outfile::OutFile;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pivotcal_core::{
    motion, Accumulator, Calibration, Frame, Pose, Reference, ResidualStats, SkipReason, Solution,
    Tool, Tracker, Warning,
};
use pivotcal_engine::{Options, PairingRule, Poses, ReferencePairing};
use pivotcal_live::{LiveEvent, LiveSource, ReconnectPolicy, SourceSpec};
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
    /// After a connection is lost, give up after this many failed reconnection
    /// attempts in a row (0: never reconnect) [default: keep reconnecting, showing
    /// that it waits, until the run is stopped by --seconds, --poses, --until-ci or
    /// Ctrl-C]. A server that never answered is not retried (see --wait).
    #[arg(long, value_name = "N")]
    pub max_reconnects: Option<u32>,
    /// Seconds allowed for one connection attempt [default: 3].
    #[arg(long, value_name = "S")]
    pub connect_timeout: Option<f64>,
    /// Wait for a server that is not up yet: keep trying for S seconds, or without a
    /// value until Ctrl-C (or --seconds). Without it, a server that does not answer the
    /// first attempt ends the run (exit 2); reconnecting (--max-reconnects) is for
    /// connections that were made and then lost.
    #[arg(long, value_name = "S", num_args = 0..=1, require_equals = true, default_missing_value = "inf")]
    pub wait: Option<f64>,
}

impl LiveArgs {
    /// Whether any was given (they apply to live sources only).
    pub fn any(&self) -> bool {
        self.max_reconnects.is_some() || self.connect_timeout.is_some() || self.wait.is_some()
    }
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
    /// Datagrams and reports dropped before use (another host, out of time order), by
    /// what they are.
    dropped: BTreeMap<&'static str, u64>,
    /// When the connection was lost, while reconnecting.
    lost_at: Option<Instant>,
    gave_up: bool,
    unreachable: Option<String>,
    wait: Option<f64>,
    started: Instant,
    last_status: Instant,
    invert: bool,
}

impl LiveSession {
    /// Opens `source` (not yet connected), installs Ctrl-C, and arms the time limit.
    /// `reference` pairs each tool pose with the latest pose of that device, as
    /// `?reference=NAME` in the source does.
    pub fn open(
        source: &str,
        args: &LiveArgs,
        seconds: Option<f64>,
        poses: Option<u64>,
        reference: Option<&str>,
    ) -> CliResult<Self> {
        let mut spec: SourceSpec = source
            .parse()
            .map_err(|e: pivotcal_live::SourceError| CliError::input(e.to_string()))?;
        if let Some(name) = reference {
            set_reference(&mut spec, source, name)?;
        }
        let connect_timeout = args.connect_timeout.unwrap_or(3.0);
        if !(connect_timeout.is_finite() && connect_timeout > 0.0) {
            return Err(CliError::input(format!(
                "--connect-timeout {connect_timeout}: must be a positive number of seconds"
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
        let wait_for_server = match args.wait {
            None => None,
            Some(w) if w.is_infinite() && w > 0.0 => Some(Duration::MAX),
            Some(w) if w.is_finite() && w > 0.0 => Some(Duration::from_secs_f64(w)),
            Some(w) => {
                return Err(CliError::input(format!(
                    "--wait={w}: must be a positive number of seconds (or --wait alone to wait until stopped)"
                )))
            }
        };
        let policy = ReconnectPolicy {
            max_attempts: args.max_reconnects,
            connect_timeout: Duration::from_secs_f64(connect_timeout),
            wait_for_server,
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
            dropped: BTreeMap::new(),
            lost_at: None,
            gave_up: false,
            unreachable: None,
            wait: args.wait,
            started: Instant::now(),
            last_status: Instant::now() - Duration::from_secs(2),
            invert: false,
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

    /// Inverts every pose as it arrives (the tool's and the reference's): for a source
    /// that sends its transforms the other way round (TrackerToTool).
    pub fn set_invert(&mut self, invert: bool) {
        self.invert = invert;
    }

    /// The next event; connection news is printed, skipped messages counted.
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> Option<LiveEvent> {
        let mut event = self.source.next_event()?;
        if let (true, LiveEvent::Pose(p)) = (self.invert, &mut event) {
            p.pose = p.pose.inverted();
            if let Some(r) = &mut p.reference {
                r.pose = r.pose.inverted();
            }
        }
        match &event {
            LiveEvent::Connected { peer } => {
                self.connections += 1;
                let again = if self.connections > 1 { "re" } else { "" };
                self.say(&format!("{again}connected to {peer}"));
                if self.lost_at.take().is_some() {
                    self.set_message(String::new());
                }
            }
            LiveEvent::Disconnected { reason } => {
                self.last_problem = Some(reason.clone());
                self.lost_at.get_or_insert_with(Instant::now);
                self.say(&format!("connection lost: {reason}"));
            }
            LiveEvent::Reconnecting {
                attempt,
                delay_seconds,
            } => {
                let lost = self
                    .lost_at
                    .get_or_insert_with(Instant::now)
                    .elapsed()
                    .as_secs_f64();
                // Every attempt on the progress line; the first few and then one in ten
                // as lines, so a long wait shows without flooding the terminal.
                if *attempt <= 3 || attempt.is_multiple_of(10) {
                    self.say(&format!(
                        "reconnecting in {delay_seconds:.2} s (attempt {attempt}); waiting for the server to come back for {lost:.0} s so far"
                    ));
                }
                self.set_message(format!(
                    "waiting for the server to come back ({lost:.0} s, attempt {attempt}, next in {delay_seconds:.1} s)"
                ));
            }
            LiveEvent::Dropped(reason) => {
                let n = self.dropped.entry(reason.summary()).or_default();
                *n += 1;
                if *n == 1 {
                    self.say(&format!("note: {reason} (counted; said once)"));
                }
            }
            LiveEvent::GaveUp { reason } => {
                self.gave_up = true;
                self.last_problem = Some(reason.clone());
                self.say(&format!("giving up: {reason}"));
            }
            LiveEvent::Waiting {
                server,
                attempt,
                delay_seconds,
                reason,
            } => {
                self.last_problem = Some(reason.clone());
                if *attempt == 1 {
                    self.say(&format!("waiting for {server} to answer ({reason})"));
                }
                self.set_message(format!(
                    "waiting for {server} (attempt {attempt}, next in {delay_seconds:.1} s)"
                ));
            }
            LiveEvent::Unreachable {
                server,
                hint,
                reason,
            } => {
                self.last_problem = Some(reason.clone());
                self.unreachable = Some(match self.wait {
                    Some(w) if w.is_finite() => format!(
                        "could not connect to {server} in the --wait of {w} s — {hint} ({reason})"
                    ),
                    _ => format!(
                        "could not connect to {server} — {hint} ({reason}; --wait waits for a server that is not up yet)"
                    ),
                });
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

    /// The run's failure, when the source did not deliver what was asked: the server
    /// never answered, or the source gave up before the run's end (`target` describes
    /// what was asked, `got` what arrived).
    pub fn failure(&self, got: u64, target: Option<String>) -> Option<CliError> {
        if let Some(u) = &self.unreachable {
            return Some(CliError::input(u.clone()));
        }
        if self.gave_up && !self.interrupted() {
            let asked = target.map(|t| format!(" of {t}")).unwrap_or_default();
            return Some(CliError::input(format!(
                "{}: the source gave up after {got} pose(s){asked}: {}",
                self.spec(),
                self.last_problem().unwrap_or("connection lost")
            )));
        }
        None
    }

    /// What the stream lost on the way, for the calibration's `live` key.
    pub fn live_report(&self) -> pivotcal_engine::LiveReport {
        pivotcal_engine::LiveReport {
            connections: self.connections,
            dropped: self
                .dropped
                .iter()
                .map(|(what, n)| ((*what).to_string(), *n))
                .collect(),
        }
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
        for (what, n) in &self.dropped {
            s += &format!("; {n} {what} dropped");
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
///
/// The file takes its name at the first pose (until then it is a temporary file beside
/// it): a run that records nothing leaves an existing file as it was. A write that fails
/// (a full disk) is cut back to the last whole row before the error is returned, so the
/// file always ends on a whole row and reads back.
pub struct PoseCsv {
    file: CsvFile,
    path: String,
    /// Bytes of the header and of the whole rows written.
    whole: u64,
    /// Rows written.
    rows: u64,
}

enum CsvFile {
    /// Before the first pose: a temporary file.
    Pending(OutFile),
    /// The file under its name.
    Named(File),
    /// After a failed write.
    Failed,
}

impl PoseCsv {
    /// Creates the file (under a temporary name) and writes the header.
    pub fn create(path: &str) -> CliResult<Self> {
        let mut file = OutFile::create(path)?;
        let header = b"time,x,y,z,qw,qx,qy,qz\n";
        file.write_all(header).map_err(|e| write_error(path, e))?;
        Ok(PoseCsv {
            file: CsvFile::Pending(file),
            path: path.to_string(),
            whole: header.len() as u64,
            rows: 0,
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
        self.write_row(line.as_bytes())
    }

    fn write_row(&mut self, row: &[u8]) -> CliResult<()> {
        let file = match &mut self.file {
            CsvFile::Pending(f) => f.file(),
            CsvFile::Named(f) => f,
            CsvFile::Failed => {
                return Err(CliError::input(format!(
                    "{}: cannot write after a failed write",
                    self.path
                )))
            }
        };
        if let Err(e) = file.write_all(row) {
            let cut = file.set_len(self.whole);
            let named = matches!(self.file, CsvFile::Named(_));
            self.file = CsvFile::Failed;
            let kept = match (named, cut) {
                (true, Ok(())) => format!(
                    "; the recording ends at its last whole row ({} pose(s))",
                    self.rows
                ),
                (true, Err(c)) => format!(
                    "; {} pose(s) were written, and the last row may be cut short (could not cut it away: {c})",
                    self.rows
                ),
                (false, _) => format!("; nothing was recorded, and {} is as it was", self.path),
            };
            return Err(CliError::input(format!(
                "{}: cannot write: {e}{kept}",
                self.path
            )));
        }
        self.whole += row.len() as u64;
        self.rows += 1;
        if let CsvFile::Pending(_) = self.file {
            if let CsvFile::Pending(f) = std::mem::replace(&mut self.file, CsvFile::Failed) {
                self.file = CsvFile::Named(f.commit()?);
            }
        }
        Ok(())
    }
}

/// Pairs a source's tool poses with a reference device, as `?reference=NAME` does.
fn set_reference(spec: &mut SourceSpec, source: &str, name: &str) -> CliResult<()> {
    use pivotcal_live::SourceError as S;
    spec.set_reference(name).map_err(|e| {
        CliError::input(match e {
            S::ReferenceUnsupported { protocol, .. } => format!(
                "{source}: --reference applies to OpenIGTLink sources, which carry the reference's poses in the same stream; {protocol} cannot pair one"
            ),
            S::ReferenceConflict { named, .. } => format!(
                "{source}: --reference {name} and ?reference={named} in the source name different devices"
            ),
            other => format!("--reference {name}: {other}"),
        })
    })
}

/// Refuses the file-reading options on a live source, saying why.
fn refuse_file_options(args: &crate::input::InputArgs) -> CliResult<()> {
    if args.format.is_some() {
        return Err(CliError::input(
            "--format applies to files; a live source's protocol is in its URL (igtl://, vrpn://)",
        ));
    }
    if args.columns.is_some() {
        return Err(CliError::input(
            "--columns applies to text files; live poses carry their own layout",
        ));
    }
    if args.tool.is_some() {
        return Err(CliError::input(
            "--tool applies to files; name a live source's device in its URL (igtl://HOST/DEVICE, vrpn://TRACKER@HOST?sensor=N)",
        ));
    }
    if args.variable.is_some() {
        return Err(CliError::input("--variable applies to MAT-files"));
    }
    Ok(())
}

/// Runs `calibrate --live`.
pub fn calibrate(
    args: &crate::cmd::calibrate::Args,
    source: &str,
    options: &mut Options,
) -> CliResult<ExitCode> {
    refuse_file_options(&args.read)?;
    let live = &args.live;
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
        args.read.reference.as_deref(),
    )?;
    session.set_invert(args.read.invert);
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
        calibrate_in::<Reference>(args, source, session, options)
    } else {
        calibrate_in::<Tracker>(args, source, session, options)
    }
}

/// The live display line: poses, coverage, tip, 95% radius, error figures.
///
/// `honest` is the 95% radius of the last full calibration of the poses received (the
/// covariance the result reports, with the tracker's accuracy when given), shown in
/// place of the quick least-squares one once there is one.
fn display<W: Frame>(acc: &Accumulator<W>, honest: Option<f64>) -> (String, Option<(f64, f64)>) {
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
            let r95 = honest.unwrap_or_else(|| cal.tip_ellipsoid(0.95).semi_axes[0]);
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

/// A live tool pose exactly as the `--record` file holds it (translation and
/// quaternion in shortest round-trip form, read back by the same conversion), so that
/// the calibration of the poses received and that of the file are one.
fn as_recorded<W: Frame>(pose: &Pose<Tool, W>) -> Pose<Tool, W> {
    let t = pose.translation();
    let q = pose.quaternion();
    Pose::from_quaternion([t.x, t.y, t.z], [q.w, q.i, q.j, q.k]).unwrap_or(*pose)
}

fn calibrate_in<W: Frame>(
    args: &crate::cmd::calibrate::Args,
    name: &str,
    mut session: LiveSession,
    options: &Options,
) -> CliResult<ExitCode> {
    let live = &args.live;
    let mut record = live.record.as_deref().map(PoseCsv::create).transpose()?;
    let mut acc = Accumulator::<W>::new();
    let mut poses = Poses::empty(name, "live");
    let mut used = 0u64;
    let mut last_display = Instant::now() - Duration::from_secs(1);
    let mut reached = false;
    let mut largest_gap = 0.0f64;
    // The stop rule's radius is the full calibration's, run on the poses so far no more
    // than a tenth of the time; its rotations give the tracker accuracy's floor.
    let mut rotations: Vec<nalgebra::Matrix3<f64>> = Vec::new();
    let mut honest: Option<f64> = None;
    let mut next_full = Instant::now();
    let mut below_accuracy: Option<Warning> = None;
    while let Some(event) = session.next() {
        let p = match &event {
            LiveEvent::Pose(p) => p,
            LiveEvent::Skipped { reason, .. } => {
                poses.push(None, Err(reason.clone()), None);
                continue;
            }
            _ => continue,
        };
        let pose = match (p.in_reference(), session.has_reference()) {
            (Some(r), _) => {
                let r: Pose<Tool, Reference> = r;
                // Calibrated as the engine pairs them: the record holds the relative
                // pose, the engine gets both.
                let rel = as_recorded(&r);
                if let Some(rec) = &mut record {
                    rec.write(p.time, &rel)?;
                }
                let reference = p.reference.as_ref().map(|r| r.pose);
                largest_gap = largest_gap.max(p.reference.as_ref().map_or(0.0, |r| r.gap));
                poses.push(Some(p.time), Ok(p.pose), reference.map(Ok));
                let (q, t) = (rel.rotation(), rel.translation());
                Pose::<Tool, W>::new(*q, *t).ok()
            }
            (None, true) => {
                poses.push(
                    Some(p.time),
                    Err(SkipReason::NoReference { reference: None }),
                    None,
                );
                continue;
            }
            (None, false) => {
                let tool = as_recorded(&p.pose);
                if let Some(rec) = &mut record {
                    rec.write(p.time, &tool)?;
                }
                poses.push(Some(p.time), Ok(tool), None);
                Pose::<Tool, W>::new(*tool.rotation(), *tool.translation()).ok()
            }
        };
        let Some(pose) = pose else { continue };
        acc.add(&pose);
        if live.until_ci.is_some() {
            rotations.push(*pose.rotation());
        }
        used += 1;
        session.progress(used);
        if live.poses.is_some_and(|n| used >= n) {
            session.stop();
            break;
        }
        // Solving is cheap (microseconds), but the display need not change faster than
        // the eye reads it.
        if last_display.elapsed() >= Duration::from_millis(100)
            || live.until_ci.is_some() && used.is_multiple_of(50)
        {
            last_display = Instant::now();
            let (line, state) = display(&acc, honest);
            session.set_message(line);
            if let (Some(limit), Some((_, coverage))) = (live.until_ci, state) {
                if used >= 30
                    && coverage >= live.min_coverage.unwrap_or(motion::WARN_AXIS_DEG)
                    && Instant::now() >= next_full
                {
                    let started = Instant::now();
                    let report = pivotcal_engine::calibrate(&poses, options).ok();
                    next_full = Instant::now() + started.elapsed() * 10;
                    honest = report
                        .as_ref()
                        .and_then(|r| r.tip_ellipsoid.as_ref())
                        .map(|e| e.semi_axes[0]);
                    if honest.is_some_and(|r| r < limit) {
                        reached = true;
                        session.stop();
                    } else if let (Some(accuracy), Some(r95), Some(report)) =
                        (options.accuracy(), honest, &report)
                    {
                        let floor = pivotcal_core::accuracy::tip_covariance(
                            &rotations, report.tip, accuracy,
                        )
                        .map(|c| pivotcal_core::accuracy::radius95(&c));
                        // Evident once the floor is above the target and the noise's
                        // part of the radius has shrunk below the floor's, so more of
                        // the same motion would not get there.
                        if let Some(floor) = floor.filter(|f| *f >= limit && r95 <= 1.25 * f) {
                            session.say(&format!(
                                "--until-ci {limit} cannot be reached: the tracker's accuracy (--tracker-accuracy {}) alone gives this motion a 95% radius of {}, which more poses do not shrink; stopping at {used} poses with the radius at {} (tilt the tool wider to lower the floor, or ask for --until-ci {} or more)",
                                accuracy.rms,
                                crate::output::sig(floor),
                                crate::output::sig(r95),
                                crate::output::sig(r95 * 1.05)
                            ));
                            below_accuracy = Some(Warning::BelowAccuracy {
                                target: limit,
                                floor,
                                accuracy: accuracy.rms,
                            });
                            session.stop();
                        }
                    }
                }
            }
        }
    }
    let summary = session.finish();
    if used > 0 {
        eprintln!(
            "pivotcal: while pivoting: {used} poses {}",
            display(&acc, honest).0
        );
    }
    eprintln!("pivotcal: {used} pose(s) received{summary}");
    let target = match (live.poses, live.until_ci, live.seconds) {
        (Some(n), _, _) => Some(format!("the {n} asked for (--poses)")),
        (None, Some(ci), _) => Some(format!("what --until-ci {ci} needs")),
        (None, None, Some(s)) => Some(format!("{s} s (--seconds)")),
        _ => None,
    };
    if let Some(e) = session.failure(used, target).filter(|_| !reached) {
        if used >= 3 {
            // What arrived is worth seeing, but not saving as the calibration asked for.
            match pivotcal_engine::calibrate(&poses, options) {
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
    if let (Some(r), Some(max_gap)) = (session.spec().reference(), session.spec().max_gap()) {
        poses.set_pairing(Some(ReferencePairing {
            reference: r.to_string(),
            rule: PairingRule::AtToolTime,
            max_gap_s: Some(max_gap),
            largest_gap_s: largest_gap,
        }));
    }
    let live_report = session.live_report();
    crate::cmd::calibrate::calibrate_source(args, &poses, options, |report| {
        report.live = Some(live_report);
        if let Some(w) = below_accuracy {
            report.warnings.push(w);
        } else if let (Some(target), false) = (live.until_ci, reached) {
            let radius = report
                .tip_ellipsoid
                .as_ref()
                .map_or(f64::NAN, |e| e.semi_axes[0]);
            report
                .warnings
                .push(Warning::Unconverged { radius, target });
        }
    })
}

/// Runs `digitize --live`: one tip position per pose, or their mean.
pub fn digitize(
    args: &crate::cmd::digitize::Args,
    source: &str,
    cal: &pivotcal_io::calfile::StoredCalibration,
) -> CliResult<ExitCode> {
    refuse_file_options(&args.read)?;
    let tip = pivotcal_core::Point::<Tool>::new(cal.tip[0], cal.tip[1], cal.tip[2]);
    let mut session = LiveSession::open(
        source,
        &args.live.conn,
        args.live.seconds,
        args.live.poses,
        args.read.reference.as_deref(),
    )?;
    session.set_invert(args.read.invert);
    let want = pivotcal_engine::frame_name(session.has_reference());
    if let Some(frame) = cal.frame.as_deref().filter(|f| *f != want) {
        session.say(&format!(
            "warning: the calibration's pivot is in the {frame} frame, the points are measured in the {want} frame"
        ));
    }
    let mut out = std::io::stdout().lock();
    let werr = |e| write_error("stdout", e);
    if !args.mean {
        writeln!(out, "time,x,y,z").map_err(werr)?;
        out.flush().map_err(werr)?;
    }
    let mut n = 0u64;
    let mut mean = pivotcal_engine::MeanPoint::default();
    while let Some(event) = session.next() {
        let LiveEvent::Pose(p) = &event else { continue };
        let point = match p.in_reference() {
            Some(r) => r.transform_point(&tip).coords,
            None if session.has_reference() => continue,
            None => p.pose.transform_point(&tip).coords,
        };
        n += 1;
        session.progress(n);
        let last = args.live.poses.is_some_and(|k| n >= k);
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
    let target = match (args.live.poses, args.live.seconds) {
        (Some(k), _) => Some(format!("the {k} asked for (--poses)")),
        (None, Some(s)) => Some(format!("{s} s (--seconds)")),
        _ => None,
    };
    if let Some(e) = session.failure(n, target) {
        return Err(e);
    }
    if n == 0 {
        return Err(CliError::input(format!(
            "{source}: no pose received{}",
            session
                .last_problem()
                .map(|p| format!(" ({p})"))
                .unwrap_or_default()
        )));
    }
    if args.mean {
        out.write_all(crate::output::mean_report(&mean, want, cal.units.as_deref()).as_bytes())
            .map_err(werr)?;
        if let Some(warning) = crate::cmd::digitize::hold_warning(cal, &mean) {
            eprintln!("pivotcal: warning: {warning}");
        }
    }
    Ok(ExitCode::SUCCESS)
}
