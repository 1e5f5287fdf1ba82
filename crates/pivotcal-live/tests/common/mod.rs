//! Helpers shared by the integration tests: finding and running real peers.
#![allow(dead_code)]

use pivotcal_live::{LiveEvent, LivePose, LiveSource, ReconnectPolicy, SourceSpec};
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Whether this run is on CI: `CI` set to `true` or `1`, in any case (what CI
/// services set).
pub fn on_ci() -> bool {
    std::env::var("CI")
        .map(|v| matches!(v.trim().to_ascii_lowercase().as_str(), "true" | "1"))
        .unwrap_or(false)
}

/// True when the peer is missing and the test should return: on CI a missing peer is
/// a failure, never a skip. Elsewhere the skip is announced on the terminal itself
/// (written to stderr directly, which the test harness does not capture, so plain
/// `cargo test` shows it beside the test that passed without running).
pub fn peer_missing(what: &str) -> bool {
    use std::io::Write;
    if on_ci() {
        panic!("peer missing on CI: {what} (run .ci/setup-live.sh)");
    }
    let _ = writeln!(
        std::io::stderr(),
        "NOTICE: test skipped, peer missing: {what} (run .ci/setup-live.sh; on CI this fails)"
    );
    true
}

/// Where `.ci/setup-live.sh` puts the built OpenIGTLink examples.
pub fn igtl_example(name: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("PIVOTCAL_IGTL_EXAMPLES")
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/pivotcal/igtl-examples"))
        })?;
    let p = dir.join("bin").join(name);
    p.is_file().then_some(p)
}

/// Whether `python3 -c "import pyigtl"` works.
pub fn have_pyigtl() -> bool {
    Command::new("python3")
        .args(["-c", "import pyigtl, numpy"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

/// A child process killed (by its own pid) when dropped.
pub struct Peer {
    pub child: Child,
}

impl Peer {
    /// Starts `exe` with `args`, its output discarded (stderr to `stderr`).
    pub fn spawn(exe: &std::path::Path, args: &[String], stderr: Stdio) -> Peer {
        let child = Command::new(exe)
            .args(args)
            .stdout(Stdio::null())
            .stderr(stderr)
            .spawn()
            .unwrap();
        Peer { child }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A free loopback port (for peers that take a port number, not 0).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Waits until something accepts TCP connections on the port.
pub fn wait_listening(port: u16) {
    let start = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "peer never listened on {port}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Starts the pyigtl pivot server with `args`; returns it and its port.
pub fn start_pyigtl(args: &[&str]) -> (Peer, u16) {
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/peers/pyigtl_pivot_server.py"
    );
    let mut child = Command::new("python3")
        .arg(script)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("python3");
    let stdout = child.stdout.take().unwrap();
    let mut line = String::new();
    BufReader::new(stdout).read_line(&mut line).unwrap();
    let port = line
        .trim()
        .strip_prefix("PORT ")
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("pyigtl server said {line:?}"));
    (Peer { child }, port)
}

/// A policy for tests: quick retries, bounded.
pub fn test_policy(max_attempts: u32) -> ReconnectPolicy {
    ReconnectPolicy {
        max_attempts: Some(max_attempts),
        initial_delay: Duration::from_millis(100),
        max_delay: Duration::from_millis(300),
        connect_timeout: Duration::from_secs(3),
        wait_for_server: None,
    }
}

/// [`test_policy`] that also waits up to 10 s for a server just started to listen.
pub fn waiting_policy(max_attempts: u32) -> ReconnectPolicy {
    ReconnectPolicy {
        wait_for_server: Some(Duration::from_secs(10)),
        ..test_policy(max_attempts)
    }
}

/// Everything a source said, until it stops by itself, `max_poses` poses arrived, or
/// `limit` passed.
pub struct Collected {
    pub poses: Vec<LivePose>,
    pub events: Vec<LiveEvent>,
}

impl Collected {
    pub fn count(&self, f: impl Fn(&LiveEvent) -> bool) -> usize {
        self.events.iter().filter(|e| f(e)).count()
    }
    pub fn notices(&self) -> Vec<String> {
        self.events
            .iter()
            .filter_map(|e| match e {
                LiveEvent::Notice(n) => Some(n.clone()),
                LiveEvent::Disconnected { reason }
                | LiveEvent::Waiting { reason, .. }
                | LiveEvent::Unreachable { reason, .. } => Some(reason.clone()),
                _ => None,
            })
            .collect()
    }

    /// Panics unless a notice or disconnect reason says `text`.
    #[track_caller]
    pub fn assert_told(&self, text: &str) {
        let told = self.notices();
        assert!(
            told.iter().any(|n| n.contains(text)),
            "nothing says {text:?}: {told:?}"
        );
    }
}

pub fn collect(
    source: &str,
    policy: ReconnectPolicy,
    max_poses: usize,
    limit: Duration,
) -> Collected {
    let spec: SourceSpec = source.parse().unwrap();
    let mut src = LiveSource::new(spec, policy);
    let stop = src.stop_flag();
    let start = Instant::now();
    let mut out = Collected {
        poses: Vec::new(),
        events: Vec::new(),
    };
    while let Some(e) = src.next_event() {
        if let LiveEvent::Pose(p) = &e {
            out.poses.push(p.clone());
        }
        out.events.push(e);
        if out.poses.len() >= max_poses || start.elapsed() > limit {
            stop.store(true, std::sync::atomic::Ordering::SeqCst);
        }
    }
    out
}
