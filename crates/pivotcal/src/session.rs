//! A live source as every live subcommand uses it (`calibrate --live`, `digitize
//! --live`, `record`): the connection options, Ctrl-C handling, a time limit, the
//! progress display on stderr, connection news in plain words, and the crash-safe
//! pose CSV that `--record` and `record` write.

use crate::error::{write_error, CliError, CliResult};
use crate::outfile::OutFile;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pivotcal_core::{Frame, Pose, Tool};
use pivotcal_live::{LiveEvent, LiveSource, ReconnectPolicy, SourceSpec};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::Write;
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

/// A live source with its stop flag, Ctrl-C handler, time limit and progress display.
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
    /// The lines of a view redrawn in place (a terminal), once one is shown.
    view: Option<String>,
    /// The connection's state while it is not delivering (waiting, reconnecting).
    waiting: Option<String>,
}

/// The reconnection policy the options ask for.
fn policy(args: &LiveArgs) -> CliResult<ReconnectPolicy> {
    let connect_timeout = args.connect_timeout.unwrap_or(3.0);
    if !(connect_timeout.is_finite() && connect_timeout > 0.0) {
        return Err(CliError::input(format!(
            "--connect-timeout {connect_timeout}: must be a positive number of seconds"
        )));
    }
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
    Ok(ReconnectPolicy {
        max_attempts: args.max_reconnects,
        connect_timeout: Duration::from_secs_f64(connect_timeout),
        wait_for_server,
        ..ReconnectPolicy::default()
    })
}

/// Times Ctrl-C was pressed since the first session opened: what waits after a run
/// (the browser view showing the report) waits for the next one.
pub static CTRL_C: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Ctrl-C sets both flags: the source stops, and the run knows why.
fn install_ctrlc(stop: &Arc<AtomicBool>) -> Arc<AtomicBool> {
    let interrupted = Arc::new(AtomicBool::new(false));
    let (stop, flag) = (stop.clone(), interrupted.clone());
    // A second session in one process keeps the first handler; both set flags.
    let _ = ctrlc::set_handler(move || {
        flag.store(true, Ordering::SeqCst);
        stop.store(true, Ordering::SeqCst);
        CTRL_C.fetch_add(1, Ordering::SeqCst);
    });
    interrupted
}

/// Stops the source after `seconds`, whether or not poses arrive.
fn arm_deadline(stop: &Arc<AtomicBool>, seconds: f64) {
    let stop = stop.clone();
    let deadline = Instant::now() + Duration::from_secs_f64(seconds);
    std::thread::spawn(move || {
        while Instant::now() < deadline && !stop.load(Ordering::SeqCst) {
            std::thread::sleep(Duration::from_millis(20));
        }
        stop.store(true, Ordering::SeqCst);
    });
}

/// The progress line on stderr (hidden when stderr is not a terminal).
fn progress_bar(poses: Option<u64>) -> ProgressBar {
    // At most four draws a second, whatever calls for one (a pose, the tick, the view):
    // a 1 kHz tracker's run must not spend its time on the terminal.
    let bar = ProgressBar::with_draw_target(poses, ProgressDrawTarget::stderr_with_hz(4));
    let style = match poses {
        Some(_) => ProgressStyle::with_template("{bar:30} {pos}/{len} poses {elapsed} {wide_msg}"),
        None => ProgressStyle::with_template("{spinner} {pos} poses {elapsed} {wide_msg}"),
    };
    if let Ok(style) = style {
        bar.set_style(style);
    }
    bar.enable_steady_tick(Duration::from_millis(200));
    bar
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
        let policy = policy(args)?;
        if let Some(s) = seconds {
            if !(s.is_finite() && s > 0.0) {
                return Err(CliError::input(format!(
                    "--seconds {s}: must be a positive number"
                )));
            }
        }
        let has_reference = spec.reference().is_some();
        let source = LiveSource::new(spec, policy);
        let stop = source.stop_flag();
        let interrupted = install_ctrlc(&stop);
        if let Some(s) = seconds {
            arm_deadline(&stop, s);
        }
        Ok(LiveSession {
            source,
            stop,
            interrupted,
            bar: progress_bar(poses),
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
            view: None,
            waiting: None,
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

    /// Seconds since the session opened.
    pub fn elapsed(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// Prints a line on stderr without tearing the progress display.
    pub fn say(&self, message: &str) {
        self.bar.suspend(|| eprintln!("pivotcal: {message}"));
    }

    /// Sets the progress count.
    pub fn progress(&self, n: u64) {
        self.bar.set_position(n);
    }

    /// The terminal's size (columns, rows) when stderr is one and shows the progress.
    pub fn terminal_size(&self) -> Option<(u16, u16)> {
        if self.bar.is_hidden() {
            return None;
        }
        let (rows, cols) = console::Term::stderr().size_checked()?;
        Some((cols, rows))
    }

    /// Shows `lines` redrawn in place of the progress line (stderr a terminal), with
    /// the connection's state below them while it waits.
    pub fn show_view(&mut self, lines: String) {
        if self.view.is_none() {
            if let Ok(style) = ProgressStyle::with_template("{msg}") {
                self.bar.set_style(style);
            }
            // The view draws its own spinner at each redraw; a steady tick would only
            // draw the same lines again.
            self.bar.disable_steady_tick();
        }
        self.view = Some(lines);
        self.redraw();
    }

    /// Goes back from a view to the one progress line (the terminal became too small).
    pub fn hide_view(&mut self, poses: Option<u64>) {
        if self.view.take().is_some() {
            let fresh = progress_bar(poses);
            fresh.set_position(self.bar.position());
            self.bar.finish_and_clear();
            self.bar = fresh;
        }
    }

    fn redraw(&self) {
        let mut text = self.view.clone().unwrap_or_default();
        if let Some(w) = &self.waiting {
            if !text.is_empty() {
                text.push('\n');
            }
            text += w;
        }
        self.bar.set_message(text);
    }

    /// Sets the text after the progress count. When stderr is not a terminal (no
    /// progress line), the text is printed as a line once a second instead.
    pub fn set_message(&mut self, m: String) {
        if self.bar.is_hidden() {
            if self.last_status.elapsed() >= Duration::from_secs(1) {
                self.last_status = Instant::now();
                eprintln!("pivotcal: {} poses {m}", self.bar.position());
            }
        } else if self.view.is_some() {
            self.redraw();
        } else {
            self.bar.set_message(m);
        }
    }

    /// Several lines of status (one per tool of a run of several): once a second as
    /// plain lines when stderr is not a terminal, else on the view or the one line.
    pub fn set_messages(&mut self, lines: Vec<String>) {
        if self.bar.is_hidden() {
            if self.last_status.elapsed() >= Duration::from_secs(1) {
                self.last_status = Instant::now();
                for line in lines {
                    eprintln!("pivotcal: {line}");
                }
            }
        } else {
            self.set_message(lines.join(" ; "));
        }
    }

    /// The connection's state while it does not deliver, shown until it does.
    fn set_waiting(&mut self, m: String) {
        self.waiting = Some(m.clone());
        self.set_message(m);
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
            LiveEvent::Skipped { reason, .. } => {
                *self.skipped.entry(reason.to_string()).or_default() += 1;
                self.skipped_indices.push(self.index);
                self.index += 1;
            }
            LiveEvent::Pose(_) => self.index += 1,
            other => self.connection_news(other),
        }
        Some(event)
    }

    /// Says what happened to the connection.
    fn connection_news(&mut self, event: &LiveEvent) {
        match event {
            LiveEvent::Connected { peer } => {
                self.connections += 1;
                let again = if self.connections > 1 { "re" } else { "" };
                self.say(&format!("{again}connected to {peer}"));
                self.waiting = None;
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
            } => self.reconnecting(*attempt, *delay_seconds),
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
                self.set_waiting(format!(
                    "waiting for {server} (attempt {attempt}, next in {delay_seconds:.1} s)"
                ));
            }
            LiveEvent::Unreachable {
                server,
                hint,
                reason,
            } => self.unreachable(server, hint, reason),
            LiveEvent::Notice(n) => self.say(&format!("note: {n}")),
            LiveEvent::Skipped { .. } | LiveEvent::Pose(_) => {}
        }
    }

    fn reconnecting(&mut self, attempt: u32, delay_seconds: f64) {
        let lost = self
            .lost_at
            .get_or_insert_with(Instant::now)
            .elapsed()
            .as_secs_f64();
        // Every attempt on the progress line; the first few and then one in ten as
        // lines, so a long wait shows without flooding the terminal.
        if attempt <= 3 || attempt.is_multiple_of(10) {
            self.say(&format!(
                "reconnecting in {delay_seconds:.2} s (attempt {attempt}); waiting for the server to come back for {lost:.0} s so far"
            ));
        }
        self.set_waiting(format!(
            "waiting for the server to come back ({lost:.0} s, attempt {attempt}, next in {delay_seconds:.1} s)"
        ));
    }

    fn unreachable(&mut self, server: &str, hint: &str, reason: &str) {
        self.last_problem = Some(reason.to_string());
        self.unreachable = Some(match self.wait {
            Some(w) if w.is_finite() => format!(
                "could not connect to {server} in the --wait of {w} s — {hint} ({reason})"
            ),
            _ => format!(
                "could not connect to {server} — {hint} ({reason}; --wait waits for a server that is not up yet)"
            ),
        });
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
        self.write_recorded(time, &pivotcal_engine::as_recorded(pose))
    }

    /// Appends one pose as the calibration recorded it: the same numbers.
    pub fn write_recorded<W: Frame>(
        &mut self,
        time: f64,
        r: &pivotcal_engine::Recorded<W>,
    ) -> CliResult<()> {
        let ([x, y, z], [qw, qx, qy, qz]) = (r.translation, r.quaternion);
        let line = format!("{time},{x},{y},{z},{qw},{qx},{qy},{qz}\n");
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
pub fn set_reference(spec: &mut SourceSpec, source: &str, name: &str) -> CliResult<()> {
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
pub fn refuse_file_options(args: &crate::input::InputArgs) -> CliResult<()> {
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
