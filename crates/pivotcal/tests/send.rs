//! `pivotcal send` and `calibrate --live ... --send` through the binary, against pyigtl
//! as the receiving server (what 3D Slicer's connector in server mode does) and
//! libOpenIGTLink's ReceiveServer example: both peers we did not write.

mod common;

use common::*;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The pyigtl receiver (tests/peers/pyigtl_receiver.py), its port, and a channel with
/// the rest of what it prints.
fn start_receiver(extra: &[&str]) -> (Peer, u16, mpsc::Receiver<String>) {
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/peers/pyigtl_receiver.py"
    );
    let mut child = Command::new("python3")
        .arg(script)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("python3");
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let first = lines.next().and_then(|l| l.ok()).unwrap_or_default();
    let port = first
        .strip_prefix("PORT ")
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("receiver said {first:?}"));
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in lines.map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    (Peer(child), port, rx)
}

/// The matrix the receiver got (device name checked), or what it said instead.
fn received(rx: &mpsc::Receiver<String>, device: &str) -> [[f64; 4]; 4] {
    let line = rx
        .recv_timeout(Duration::from_secs(30))
        .expect("the receiver said nothing");
    let json = line
        .strip_prefix("RECEIVED ")
        .unwrap_or_else(|| panic!("receiver: {line}"));
    let v: serde_json::Value = serde_json::from_str(json).unwrap();
    assert_eq!(v["type"], "TRANSFORM");
    assert_eq!(v["device"], device);
    let m = v["matrix"].as_array().unwrap();
    std::array::from_fn(|r| std::array::from_fn(|c| m[r][c].as_f64().unwrap()))
}

/// TipToTool of `tip` within the float precision of the wire.
fn assert_tip_to_tool(m: &[[f64; 4]; 4], tip: [f64; 3]) {
    for r in 0..4 {
        for c in 0..4 {
            let want = match (r, c) {
                (r, 3) if r < 3 => tip[r],
                (r, c) if r == c => 1.0,
                _ => 0.0,
            };
            assert!(
                (m[r][c] - want).abs() <= 1e-6 * want.abs().max(1.0),
                "[{r}][{c}] = {} not {want}: {m:?}",
                m[r][c]
            );
        }
    }
}

fn text(out: &std::process::Output) -> String {
    format!(
        "exit {:?}\nstdout {}\nstderr {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// A simulated recording calibrated into all four files; the JSON tip and the truth.
fn calibrations(dir: &Path) -> ([f64; 3], [f64; 3]) {
    let rec = dir.join("rec.csv");
    let truth = dir.join("truth.json");
    let mut sim = pivotcal();
    sim.args(["simulate", "--poses", "400", "--seed", "5", "--out"])
        .arg(&rec)
        .arg("--truth")
        .arg(&truth);
    assert!(run_bounded(sim, Duration::from_secs(30)).status.success());
    for ext in ["json", "xml", "tfm", "txt"] {
        let mut cal = pivotcal();
        cal.arg("calibrate")
            .arg(&rec)
            .arg("--out")
            .arg(dir.join(format!("cal.{ext}")));
        let out = run_bounded(cal, Duration::from_secs(30));
        assert!(out.status.success(), "{}", text(&out));
    }
    let read = |p: &Path, key: &str| -> [f64; 3] {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        std::array::from_fn(|i| v[key][i].as_f64().unwrap())
    };
    (read(&dir.join("cal.json"), "tip"), read(&truth, "tip"))
}

#[test]
fn every_calibration_file_arrives_as_tip_to_tool_in_pyigtl() {
    if !have_pyigtl() && peer_missing("pyigtl (python3 -m pip install pyigtl numpy)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (tip, truth) = calibrations(dir.path());
    // Independent truth: the simulation's tip.
    for k in 0..3 {
        assert!(
            (tip[k] - truth[k]).abs() < 0.5,
            "{tip:?} vs truth {truth:?}"
        );
    }
    for (ext, name, device) in [
        ("json", "", "StylusTipToStylus"),
        ("xml", "/StylusTipToStylus", "StylusTipToStylus"),
        ("tfm", "/PointerTipToPointer", "PointerTipToPointer"),
        ("txt", "/Tip", "Tip"),
    ] {
        let (_peer, port, rx) = start_receiver(&["--device", device, "--timeout", "20"]);
        let mut cmd = pivotcal();
        cmd.arg("send")
            .arg(dir.path().join(format!("cal.{ext}")))
            .arg(format!("igtl://127.0.0.1:{port}{name}"));
        let out = run_bounded(cmd, Duration::from_secs(20));
        assert!(out.status.success(), "{ext}: {}", text(&out));
        assert!(out.stdout.is_empty(), "stdout stays clean: {}", text(&out));
        assert_tip_to_tool(&received(&rx, device), tip);
    }
}

#[test]
fn calibrate_live_sends_the_result_when_it_finishes() {
    if !have_pyigtl() && peer_missing("pyigtl (python3 -m pip install pyigtl numpy)") {
        return;
    }
    // One server streams the poses, then takes the TRANSFORM on a connection of its own.
    let (_peer, port, rx) = start_receiver(&["--stream", "400", "--device", "TipToStylus"]);
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        &format!("igtl://127.0.0.1:{port}/StylusToTracker"),
        "--poses",
        "400",
        "--json",
        "--max-reconnects",
        "0",
        "--send",
        "TipToStylus",
    ]);
    let out = run_bounded(cmd, Duration::from_secs(60));
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let tip: [f64; 3] = std::array::from_fn(|i| v["tip"][i].as_f64().unwrap());
    for k in 0..3 {
        assert!((tip[k] - TIP[k]).abs() < 0.5, "{tip:?} vs truth {TIP:?}");
    }
    assert_tip_to_tool(&received(&rx, "TipToStylus"), tip);

    // `--send` alone names StylusTipToStylus; a whole igtl:// sends elsewhere.
    let (_src, src_port, _) = start_receiver(&["--stream", "300", "--device", "unused"]);
    let (_dst, dst_port, dst) = start_receiver(&["--timeout", "30"]);
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        &format!("igtl://127.0.0.1:{src_port}/StylusToTracker"),
        "--poses",
        "300",
        "--max-reconnects",
        "0",
        "--send",
        &format!("igtl://127.0.0.1:{dst_port}"),
    ]);
    let out = run_bounded(cmd, Duration::from_secs(60));
    assert!(out.status.success(), "{}", text(&out));
    let m = received(&dst, "StylusTipToStylus");
    for k in 0..3 {
        assert!((m[k][3] - TIP[k]).abs() < 0.5, "{m:?}");
    }
}

#[test]
fn libopenigtlink_receive_server_gets_the_matrix() {
    let Some(exe) = igtl_example("ReceiveServer") else {
        peer_missing("libOpenIGTLink's ReceiveServer example");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (tip, _) = calibrations(dir.path());
    let (mut peer, port) = spawn_peer_on_port(|port| {
        let mut c = Command::new(&exe);
        c.arg(port.to_string())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        c
    });
    let mut stdout = peer.0.stdout.take().unwrap();
    let mut stderr = peer.0.stderr.take().unwrap();
    // The server listens (checked without connecting: it serves one connection).
    let start = Instant::now();
    let out = loop {
        let mut cmd = pivotcal();
        cmd.arg("send")
            .arg(dir.path().join("cal.json"))
            .arg(format!("igtl://127.0.0.1:{port}/StylusTipToStylus"));
        let out = run_bounded(cmd, Duration::from_secs(20));
        if out.status.success() || start.elapsed() > Duration::from_secs(10) {
            break out;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(out.status.success(), "{}", text(&out));
    // It prints "Receiving TRANSFORM data type." then, the CRC checked, the matrix in
    // rows of "a, b, c, d" between lines of "=".
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        let mut all = String::new();
        while let Ok(n) = stdout.read(&mut buf) {
            if n == 0 {
                break;
            }
            all.push_str(&String::from_utf8_lossy(&buf[..n]));
            let rows: Vec<Vec<f64>> = all
                .lines()
                .filter_map(|l| {
                    let v: Result<Vec<f64>, _> = l.split(',').map(|x| x.trim().parse()).collect();
                    v.ok().filter(|v| v.len() == 4)
                })
                .collect();
            if rows.len() >= 4 {
                let _ = tx.send(rows);
                return;
            }
        }
    });
    let rows = rx
        .recv_timeout(Duration::from_secs(10))
        .unwrap_or_else(|_| {
            let mut e = String::new();
            let _ = stderr.read_to_string(&mut e);
            panic!("ReceiveServer printed no matrix; stderr: {e}")
        });
    // PrintMatrix writes 6 significant digits.
    let m: [[f64; 4]; 4] = std::array::from_fn(|r| std::array::from_fn(|c| rows[r][c]));
    for r in 0..3 {
        assert!(
            (m[r][3] - tip[r]).abs() <= 1e-5 * tip[r].abs().max(1.0),
            "{m:?} vs {tip:?}"
        );
        for c in 0..3 {
            assert_eq!(m[r][c], f64::from(u8::from(r == c)), "{m:?}");
        }
    }
}

#[test]
fn failures_are_clear_and_send_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("cal.txt");
    std::fs::write(&good, "1 0 0 1\n0 1 0 2\n0 0 1 3\n0 0 0 1\n").unwrap();

    // No server listening: refused, exit 2, the port named.
    let reserved = ReservedPort::new();
    let port = reserved.port();
    let mut cmd = pivotcal();
    cmd.arg("send")
        .arg(&good)
        .arg(format!("igtl://127.0.0.1:{port}"));
    let out = run_bounded(cmd, Duration::from_secs(20));
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cannot connect") && err.contains(&port.to_string()),
        "{err}"
    );
    assert!(err.contains("nothing sent"), "{err}");

    // A file that does not parse, or is no rigid transform: exit 2 naming the file,
    // and no connection is even opened.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    listener.set_nonblocking(true).unwrap();
    let port = listener.local_addr().unwrap().port();
    for (name, content, words) in [
        (
            "broken.json",
            "{\"tip\": [1, 2",
            "not a pivotcal calibration file",
        ),
        ("short.txt", "1 0 0 1\n0 1 0 2\n", "16 numbers"),
        (
            "scaled.txt",
            "2 0 0 1\n0 2 0 2\n0 0 2 3\n0 0 0 1\n",
            "not a rotation",
        ),
        (
            "words.xml",
            "<Transform From=\"StylusTip\" To=\"Stylus\" />",
            "Matrix",
        ),
        (
            "nan.tfm",
            "Parameters: 1 0 0 0 1 0 0 0 1 nan 0 0\n",
            "not finite",
        ),
        ("missing.json", "", "cannot read calibration"),
    ] {
        let path = dir.path().join(name);
        if name != "missing.json" {
            std::fs::write(&path, content).unwrap();
        }
        let mut cmd = pivotcal();
        cmd.arg("send")
            .arg(&path)
            .arg(format!("igtl://127.0.0.1:{port}/Tip"));
        let out = run_bounded(cmd, Duration::from_secs(20));
        assert_eq!(out.status.code(), Some(2), "{name}: {}", text(&out));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(name) && err.contains(words), "{name}: {err}");
    }
    assert!(listener.accept().is_err(), "a bad file opened a connection");

    // A destination that is not OpenIGTLink, or a name that does not fit the header.
    for (dest, words) in [
        ("vrpn://Tracker0@localhost", "OpenIGTLink server"),
        (
            "igtl://127.0.0.1/NameLongerThanTwentyBytes",
            "1 to 20 ASCII",
        ),
        ("localhost:18944", "localhost:18944"),
    ] {
        let mut cmd = pivotcal();
        cmd.arg("send").arg(&good).arg(dest);
        let out = run_bounded(cmd, Duration::from_secs(20));
        assert_eq!(out.status.code(), Some(2), "{dest}: {}", text(&out));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(words), "{dest}: {err}");
    }

    // --send needs a live source, and a bare name an igtl:// one.
    let mut cmd = pivotcal();
    cmd.args(["calibrate", "data.csv", "--send"]);
    let out = run_bounded(cmd, Duration::from_secs(20));
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        "vrpn://Tracker0@127.0.0.1:1",
        "--send",
        "Tip",
        "--max-reconnects",
        "0",
    ]);
    let out = run_bounded(cmd, Duration::from_secs(20));
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("igtl://HOST[:PORT]/NAME"), "{err}");
}
