//! `pivotcal record` through the binary: exact values from the fake VRPN server,
//! reconnection against libOpenIGTLink's TrackerServer, kill -9 and Ctrl-C against
//! pyigtl.

mod common;

use common::*;
use pivotcal_live::testing::{pivoting_poses, serve_vrpn, VrpnScript};
use pivotcal_live::vrpn::Mode;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn record_vrpn_tcp_writes_every_pose_exactly() {
    let reports: Vec<_> = vrpn_reports(
        &pivoting_poses(200, [0.0, 0.0, 0.2], [1.0, 2.0, 3.0]),
        1.5e9,
        0.25,
    );
    let expected = reports.clone();
    let (port, server) = serve_vrpn(
        Mode::TcpOnly,
        VrpnScript {
            tracker: "Tracker0".into(),
            reports,
            per_datagram: 3,
            decoys: true,
            cut_after: None,
        },
    );
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let mut cmd = pivotcal();
    cmd.args([
        "record",
        &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}"),
        "--poses",
        "200",
        "--max-reconnects",
        "0",
        "--out",
    ])
    .arg(&rec);
    let out = run_bounded(cmd, Duration::from_secs(30));
    server.join().unwrap().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = read_rows(&rec);
    assert_eq!(rows.len(), 200);
    for (row, (t, pq)) in rows.iter().zip(&expected) {
        assert_eq!(row[0], *t);
        assert_eq!([row[1], row[2], row[3]], pq.position);
        // The same rotation (q and -q are one rotation).
        let [x, y, z, w] = pq.quaternion_xyzw;
        let dot = row[4] * w + row[5] * x + row[6] * y + row[7] * z;
        assert!((dot.abs() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn record_reconnects_to_trackerserver_saying_so() {
    let Some(exe) = igtl_example("TrackerServer") else {
        assert!(peer_missing("TrackerServer (openigtlink-examples)"));
        return;
    };
    let (_peer, port) = spawn_peer_on_port(|port| {
        let mut c = Command::new(&exe);
        c.args([port.to_string(), "100".into()])
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        c
    });
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let mut cmd = pivotcal();
    cmd.args([
        "record",
        &format!("igtl://127.0.0.1:{port}/Tracker"),
        "--poses",
        "150",
        // The server was just started: wait for it to listen.
        "--wait=10",
        "--out",
    ])
    .arg(&rec);
    let out = run_bounded(cmd, Duration::from_secs(40));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("connection lost: the server closed the connection"),
        "{stderr}"
    );
    assert!(stderr.contains("reconnected to"), "{stderr}");
    let rows = read_rows(&rec);
    assert_eq!(rows.len(), 150);
    // TrackerServer's positions: 50 (cos phi, sin phi, cos phi), phi = 0.2 i.
    let mut phi = 0.0f32;
    for r in &rows {
        assert!(
            (r[1] - 50.0 * phi.cos() as f64).abs() < 1e-3
                && (r[2] - 50.0 * phi.sin() as f64).abs() < 1e-3
        );
        phi += 0.2;
    }
}

fn wait_rows(path: &std::path::Path, n: usize) {
    let start = Instant::now();
    loop {
        let lines = std::fs::read_to_string(path)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if lines > n {
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "only {lines} lines"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn kill_9_leaves_a_readable_file_with_every_pose() {
    if !have_pyigtl() {
        assert!(peer_missing("pyigtl"));
        return;
    }
    let (_peer, port) = start_pyigtl(&["--poses", "3000", "--rate", "300"]);
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let mut cmd = pivotcal();
    cmd.args([
        "record",
        &format!("igtl://127.0.0.1:{port}/StylusToTracker"),
        "--seconds",
        "30",
        "--out",
    ])
    .arg(&rec);
    let mut child = spawn_bounded(cmd, Duration::from_secs(60));
    wait_rows(&rec, 120);
    child.signal("KILL");
    child.wait();
    let rows = read_rows(&rec); // every line whole
    assert!(rows.len() >= 120);
    // The poses are consecutive messages of the stream: strictly increasing times.
    assert!(rows.windows(2).all(|w| w[1][0] > w[0][0]));
}

#[test]
fn ctrl_c_finishes_cleanly() {
    if !have_pyigtl() {
        assert!(peer_missing("pyigtl"));
        return;
    }
    let (_peer, port) = start_pyigtl(&["--poses", "3000", "--rate", "300"]);
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let mut cmd = pivotcal();
    cmd.args([
        "record",
        &format!("igtl://127.0.0.1:{port}/StylusToTracker"),
        "--seconds",
        "30",
        "--out",
    ])
    .arg(&rec);
    let mut child = spawn_bounded(cmd, Duration::from_secs(60));
    wait_rows(&rec, 60);
    let t = Instant::now();
    child.signal("INT");
    let out = child.wait();
    // It stops within a few tenths of a second; ten seconds is far beyond that and far
    // short of the 30 s it would record.
    assert!(
        t.elapsed() < Duration::from_secs(10),
        "took {:?} to stop",
        t.elapsed()
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("stopped by Ctrl-C"), "{stderr}");
    let rows = read_rows(&rec);
    let n: usize = stderr
        .split("recorded ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{stderr}"));
    assert_eq!(rows.len(), n, "the summary counts what the file holds");
}
