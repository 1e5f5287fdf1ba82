//! `calibrate --live --view`: the page in headless Chromium (Debian's `chromium`, as
//! `.ci/setup-report.sh` installs it) while the fake VRPN server streams a simulated
//! hand pivoting; its DOM moves on between two loads, and once the run ends it is the
//! report page. A port in use and a browser that goes away leave the recording going.

mod common;

use common::*;
use pivotcal_live::testing::{serve_vrpn, VrpnScript};
use pivotcal_live::vrpn::wire::PosQuat;
use pivotcal_live::vrpn::Mode;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

fn chromium() -> Option<PathBuf> {
    let found = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .flat_map(|d| ["chromium", "chromium-browser"].map(|n| d.join(n)))
            .find(|p| p.is_file())
    });
    if found.is_none() {
        peer_missing_with("chromium", ".ci/setup-report.sh");
    }
    found
}

/// The DOM Chromium builds from `url` (no other host reachable).
fn dump_dom(chromium: &Path, url: &str) -> String {
    dump_dom_after(chromium, url, None)
}

/// The DOM, with the page's timers run for `budget_ms` of virtual time first.
fn dump_dom_after(chromium: &Path, url: &str, budget_ms: Option<u32>) -> String {
    let profile = tempfile::tempdir().unwrap();
    let mut c = Command::new(chromium);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-extensions",
        "--no-first-run",
        // Every host but the view's own address resolves to nothing.
        "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
        "--dump-dom",
    ])
    .arg(format!("--user-data-dir={}", profile.path().display()));
    if let Some(ms) = budget_ms {
        c.arg(format!("--virtual-time-budget={ms}"));
    }
    c.arg(url);
    let out = run_bounded(c, Duration::from_secs(60));
    assert!(
        out.status.success(),
        "chromium: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `pivotcal calibrate --live ... EXTRA` with its stderr lines sent to a channel as
/// they come.
struct Running {
    child: std::process::Child,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Running {
    fn start(source: &str, extra: &[&str]) -> Running {
        let mut child = pivotcal()
            .args(["calibrate", "--live", source, "--max-reconnects", "0"])
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let err = child.stderr.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        Running {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// Waits (30 s at most) for a stderr line holding `what`; returns it.
    fn line_with(&mut self, what: &str) -> String {
        let deadline = Instant::now() + Duration::from_secs(30);
        while Instant::now() < deadline {
            if let Ok(line) = self.lines.recv_timeout(Duration::from_millis(100)) {
                self.seen.push(line.clone());
                if line.contains(what) {
                    return line;
                }
            }
        }
        panic!("no line with {what:?} in {:#?}", self.seen);
    }

    fn interrupt(&self) {
        // SAFETY: signalling our own child by its pid.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGINT) };
    }

    /// Waits for the end (30 s at most): the exit code and stdout.
    fn wait(mut self) -> (Option<i32>, String) {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                let mut out = String::new();
                self.child
                    .stdout
                    .take()
                    .unwrap()
                    .read_to_string(&mut out)
                    .unwrap();
                return (status.code(), out);
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                panic!("still running: {:#?}", self.seen);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

/// The number in `<p class="poses">N poses, ...`.
fn poses_shown(dom: &str) -> u64 {
    let at = dom.find("class=\"poses\">").expect("the poses line") + 14;
    dom[at..]
        .split_whitespace()
        .next()
        .and_then(|n| n.parse().ok())
        .expect("a count")
}

#[test]
fn the_page_follows_the_run_and_becomes_the_report() {
    let Some(chromium) = chromium() else { return };
    let (port, _server) = stream(60_000);
    let mut run = Running::start(
        &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}"),
        &["--until-ci", "0.001", "--view", "--json"],
    );
    let line = run.line_with("live view at http://127.0.0.1:");
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .unwrap()
        .to_string();
    run.line_with("connected to");
    std::thread::sleep(Duration::from_millis(1500));
    let first = dump_dom(&chromium, &url);
    // A browser that connects and goes away without reading changes nothing.
    let addr = url.trim_start_matches("http://").trim_end_matches('/');
    let mut gone = std::net::TcpStream::connect(addr).unwrap();
    gone.write_all(b"GET / HTTP/1.1\r\n").unwrap();
    drop(gone);
    std::thread::sleep(Duration::from_millis(1000));
    let second = dump_dom(&chromium, &url);
    for dom in [&first, &second] {
        assert!(dom.contains("pivotcal: live calibration"), "{dom}");
        assert!(dom.contains("next: tilt the top"), "{dom}");
        assert!(dom.contains("against the target 0.001"), "{dom}");
        assert!(
            dom.contains("class=\"map\"") && dom.contains("<circle"),
            "{dom}"
        );
        assert!(dom.contains("<polyline"), "{dom}");
        // Nothing from the network: no external script, style or image.
        assert!(
            !dom.contains("src=\"http") && !dom.contains("href=\"http"),
            "{dom}"
        );
    }
    let (a, b) = (poses_shown(&first), poses_shown(&second));
    assert!(b > a, "the page did not move on: {a} then {b} poses");
    assert_ne!(first, second);
    // Left open, the page updates itself: its script swapped the view in (counted in
    // data-updates) and the view it shows is later than the one it loaded with.
    let polled = dump_dom_after(&chromium, &url, Some(3000));
    let updates: u32 = polled
        .split("data-updates=\"")
        .nth(1)
        .and_then(|r| r.split('"').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(updates >= 2, "the page did not update itself: {polled}");
    assert!(poses_shown(&polled) > b);

    // Ctrl-C ends the recording: the answer is printed, and the page is the report.
    run.interrupt();
    run.line_with("now shows the report");
    let report = dump_dom(&chromium, &url);
    assert!(report.contains("Pivot calibration report"), "{report}");
    assert!(!report.contains("pivotcal: live calibration"), "{report}");
    run.interrupt();
    let (code, out) = run.wait();
    assert_eq!(code, Some(0));
    let j: serde_json::Value = serde_json::from_str(&out).expect("the JSON answer");
    assert!(j["poses_used"].as_u64().unwrap() > b);
}

#[test]
fn a_port_in_use_is_said_and_the_recording_goes_on() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let (port, _server) = stream(3000);
    let mut run = Running::start(
        &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}"),
        &["--poses", "2000", "--view", &addr, "--json"],
    );
    let line = run.line_with("--view");
    assert!(
        line.contains(&format!(
            "--view {addr}: cannot serve the page: the port is in use"
        )) && line.contains("the recording goes on"),
        "{line}"
    );
    let (code, out) = run.wait();
    assert_eq!(code, Some(0), "{out}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["poses_used"], 2000);
}

#[test]
fn a_run_that_never_connects_ends_at_once_with_the_view() {
    let port = ReservedPort::new();
    let out = run(&[
        "calibrate",
        "--live",
        &format!("vrpn+tcp://Tracker0@127.0.0.1:{}", port.port()),
        "--view",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("live view at") && err.contains("could not connect"),
        "{err}"
    );
    assert!(!err.contains("now shows the report"), "{err}");
}

#[test]
fn a_view_address_without_a_port_is_refused() {
    let out = run(&[
        "calibrate",
        "--live",
        "vrpn+tcp://Tracker0@127.0.0.1:9",
        "--view",
        "127.0.0.1",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--view 127.0.0.1: give the address as HOST:PORT"),
        "{err}"
    );
}

/// `GET path` from the view's server: the status line and the body.
fn get(addr: &str, path: &str) -> (String, String) {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    let (head, body) = text.split_once("\r\n\r\n").unwrap();
    (head.lines().next().unwrap().to_string(), body.to_string())
}

#[test]
fn several_tools_have_a_section_each_then_a_report_each() {
    use pivotcal_live::testing::pivoting_poses;
    let a = pivoting_poses(20_000, [10.0, -4.0, 150.0], [100.0, 50.0, -1200.0]);
    let b = pivoting_poses(20_000, [-6.0, 3.0, 120.0], [-80.0, 20.0, -1000.0]);
    let reports = a
        .iter()
        .zip(&b)
        .enumerate()
        .flat_map(|(i, (pa, pb))| {
            [(0, pa), (1, pb)].map(|(sensor, p)| {
                let q = p.quaternion();
                let t = p.translation();
                (
                    1.0e9 + i as f64 * 0.001,
                    PosQuat {
                        sensor,
                        position: [t.x, t.y, t.z],
                        quaternion_xyzw: [q.i, q.j, q.k, q.w],
                    },
                )
            })
        })
        .collect();
    let (port, _server) = serve_vrpn(
        Mode::TcpOnly,
        VrpnScript {
            tracker: "Tracker0".into(),
            reports,
            per_datagram: 2,
            decoys: false,
            cut_after: None,
        },
    );
    let mut run = Running::start(
        &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}?sensor=0,1"),
        &["--poses", "1000000", "--view", "--json"],
    );
    let line = run.line_with("live view at http://");
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .unwrap();
    let addr = url
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_string();
    run.line_with("connected to");
    std::thread::sleep(Duration::from_millis(1500));
    let (status, live) = get(&addr, "/live");
    assert!(status.contains("200"), "{status}");
    for name in ["Tracker0 sensor 0", "Tracker0 sensor 1"] {
        assert!(live.contains(&format!("<h2>{name}</h2>")), "{live}");
    }
    assert_eq!(live.matches("class=\"map\"").count(), 2, "{live}");
    assert!(get(&addr, "/nothing").0.contains("404"));
    run.interrupt();
    run.line_with("now shows the report");
    let (_, index) = get(&addr, "/");
    assert!(
        index.contains("href=\"/report/0\">Tracker0 sensor 0")
            && index.contains("href=\"/report/1\">Tracker0 sensor 1"),
        "{index}"
    );
    assert_eq!(get(&addr, "/live").1, "done");
    for k in 0..2 {
        let (_, page) = get(&addr, &format!("/report/{k}"));
        assert!(page.contains("Pivot calibration report"), "{page}");
    }
    run.interrupt();
    let (code, out) = run.wait();
    assert_eq!(code, Some(0));
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j.as_array().map(Vec::len), Some(2));
}
