//! Helpers of the live command tests: peers and the binary.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

pub const TIP: [f64; 3] = [12.5, -3.0, 160.0];
pub const PIVOT: [f64; 3] = [100.0, 50.0, -1200.0];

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

pub fn have_pyigtl() -> bool {
    Command::new("python3")
        .args(["-c", "import pyigtl, numpy"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

pub fn igtl_example(name: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("PIVOTCAL_IGTL_EXAMPLES")
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/pivotcal/igtl-examples"))
        })?;
    let p = dir.join("bin").join(name);
    p.is_file().then_some(p)
}

/// A child killed (by its pid) when dropped.
pub struct Peer(pub Child);
impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts the pyigtl pivot server (tests/peers of pivotcal-live); returns it and its port.
pub fn start_pyigtl(extra: &[&str]) -> (Peer, u16) {
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../pivotcal-live/tests/peers/pyigtl_pivot_server.py"
    );
    let mut child = Command::new("python3")
        .arg(script)
        .args([
            "--tip", "12.5", "-3.0", "160.0", "--pivot", "100", "50", "-1200",
        ])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("python3");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let port = line
        .trim()
        .strip_prefix("PORT ")
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("pyigtl said {line:?}"));
    (Peer(child), port)
}

pub fn pivotcal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pivotcal"))
}

/// Runs the binary with a time bound (kills it past `limit`).
pub fn run_bounded(mut cmd: Command, limit: Duration) -> Output {
    let child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let d = done.clone();
    let watchdog = std::thread::spawn(move || {
        let start = Instant::now();
        while !d.load(std::sync::atomic::Ordering::SeqCst) {
            if start.elapsed() > limit {
                let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    });
    let out = child.wait_with_output().unwrap();
    done.store(true, std::sync::atomic::Ordering::SeqCst);
    watchdog.join().unwrap();
    out
}

/// Rows of a recorded CSV (after the header), each with 8 numbers.
pub fn read_rows(path: &std::path::Path) -> Vec<[f64; 8]> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("time,x,y,z,qw,qx,qy,qz"));
    lines
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.parse().unwrap_or_else(|_| panic!("bad field in {l:?}")))
                .collect();
            assert_eq!(v.len(), 8, "{l:?}");
            [v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7]]
        })
        .collect()
}

pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}
