//! Crash and stop through the binary, with exact counts, against a deterministic stream:
//! the pyigtl server (a peer we did not write) sends pose k of a seeded sequence and
//! writes each pose it sends to a dump file, so the recording can be compared with the
//! stream row by row. "Nothing lost" means: every row of the file is whole, and row k
//! is the stream's pose k, for every k up to the last row (no gap, no reordering, no
//! partial row), whether the recorder stopped by itself or was killed with SIGKILL.
//! Also the live exits 3 (cannot calibrate) and 4 (a limit failed), against the fake
//! VRPN server.

mod common;

use common::*;
use pivotcal_live::testing::{pivoting_poses, serve_vrpn, VrpnScript};
use pivotcal_live::vrpn::Mode;
use std::path::Path;
use std::time::{Duration, Instant};

/// The dump of the pyigtl server: `[index, time, 12 numbers of the 3x4 matrix]`.
fn dumped(path: &Path) -> Vec<[f64; 14]> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| l.split(',').count() == 14)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            std::array::from_fn(|i| v[i])
        })
        .collect()
}

/// Row k of the recording is pose k of the stream, for every row (OpenIGTLink carries
/// the matrix in float32, so to its precision).
#[track_caller]
fn assert_rows_are_the_stream(rows: &[[f64; 8]], dump: &[[f64; 14]]) {
    assert!(
        rows.len() <= dump.len(),
        "{} rows, {} sent",
        rows.len(),
        dump.len()
    );
    for (k, (row, d)) in rows.iter().zip(dump).enumerate() {
        assert_eq!(d[0] as usize, k);
        assert!(
            (row[0] - d[1]).abs() < 1e-5,
            "row {k}: time {} vs {}",
            row[0],
            d[1]
        );
        let m = &d[2..];
        for (i, &v) in [m[3], m[7], m[11]].iter().enumerate() {
            assert!(
                (row[1 + i] - v).abs() < 1e-3,
                "row {k}: position {row:?} vs {m:?}"
            );
        }
        let r =
            pivotcal_core::Pose::<pivotcal_core::Tool, pivotcal_core::Tracker>::from_quaternion(
                [row[1], row[2], row[3]],
                [row[4], row[5], row[6], row[7]],
            )
            .unwrap();
        let rot = r.rotation();
        for i in 0..3 {
            for j in 0..3 {
                assert!(
                    (rot[(i, j)] - m[4 * i + j]).abs() < 1e-5,
                    "row {k}: rotation {rot} vs {m:?}"
                );
            }
        }
    }
}

fn wait_rows(path: &Path, n: usize) {
    let start = Instant::now();
    loop {
        let lines = std::fs::read_to_string(path)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if lines > n {
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "only {lines} lines"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The stream (3000 poses at 300 Hz) and its dump file.
fn stream(dir: &Path) -> Option<(Peer, u16, std::path::PathBuf)> {
    if !have_pyigtl() {
        assert!(peer_missing("pyigtl"));
        return None;
    }
    let dump = dir.join("sent.csv");
    let (peer, port) = start_pyigtl(&[
        "--poses",
        "3000",
        "--rate",
        "300",
        "--dump",
        dump.to_str().unwrap(),
    ]);
    Some((peer, port, dump))
}

fn url(port: u16) -> String {
    format!("igtl://127.0.0.1:{port}/StylusToTracker")
}

/// SIGKILL in the middle of `record` and of `calibrate --live --record`: the file holds
/// whole rows only, each the stream's pose of that index, and at least the rows seen
/// before the kill.
#[test]
fn kill_9_loses_no_pose_written_in_record_and_in_calibrate_live() {
    for live in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let Some((_peer, port, dump)) = stream(dir.path()) else {
            return;
        };
        let rec = dir.path().join("rec.csv");
        let mut cmd = pivotcal();
        if live {
            cmd.args([
                "calibrate",
                "--live",
                &url(port),
                "--seconds",
                "30",
                "--record",
            ]);
        } else {
            cmd.args(["record", &url(port), "--seconds", "30", "--out"]);
        }
        cmd.arg(&rec);
        let mut child = spawn_bounded(cmd, Duration::from_secs(60));
        wait_rows(&rec, 150);
        let seen = std::fs::read_to_string(&rec).unwrap().lines().count() - 1;
        child.signal("KILL");
        let out = child.wait();
        assert_eq!(out.status.code(), None, "killed by a signal");
        let rows = read_rows(&rec); // every line whole, 8 numbers
        assert!(
            rows.len() >= seen,
            "{} rows after the kill, {seen} seen before",
            rows.len()
        );
        assert_rows_are_the_stream(&rows, &dumped(&dump));
    }
}

/// `--poses N` stops after exactly N poses, and they are the stream's first N.
#[test]
fn poses_stops_after_exactly_that_many() {
    let dir = tempfile::tempdir().unwrap();
    let Some((_peer, port, dump)) = stream(dir.path()) else {
        return;
    };
    let rec = dir.path().join("rec.csv");
    let mut cmd = pivotcal();
    cmd.args(["record", &url(port), "--poses", "250", "--out"])
        .arg(&rec);
    let out = run_bounded(cmd, Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("recorded 250"), "{stderr}");
    let rows = read_rows(&rec);
    assert_eq!(rows.len(), 250);
    assert_rows_are_the_stream(&rows, &dumped(&dump));
}

/// `--seconds S` stops after S seconds (not before; well before the stream ends), with
/// exit 0, and `calibrate --live` then answers on exactly the poses it recorded.
#[test]
fn seconds_stops_after_that_long_and_the_answer_is_of_the_poses_recorded() {
    for live in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let Some((_peer, port, dump)) = stream(dir.path()) else {
            return;
        };
        let rec = dir.path().join("rec.csv");
        let mut cmd = pivotcal();
        if live {
            cmd.args([
                "calibrate",
                "--live",
                &url(port),
                "--seconds",
                "2",
                "--json",
                "--record",
            ]);
        } else {
            cmd.args(["record", &url(port), "--seconds", "2", "--out"]);
        }
        cmd.arg(&rec);
        let t = Instant::now();
        let out = run_bounded(cmd, Duration::from_secs(60));
        let took = t.elapsed();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{stderr}");
        // Not before the time asked for. A run that ignored --seconds would outlast the
        // 10 s stream, which then ends before the run's target: exit 2, not 0 (above),
        // so no upper wall-clock bound is needed here.
        assert!(took >= Duration::from_secs(2), "{took:?}");
        let rows = read_rows(&rec);
        assert!(
            rows.len() >= 100 && rows.len() < 3000,
            "{} rows",
            rows.len()
        );
        assert_rows_are_the_stream(&rows, &dumped(&dump));
        if live {
            let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            assert_eq!(j["poses_total"], rows.len(), "{stderr}");
        }
    }
}

/// Ctrl-C (SIGINT) ends `calibrate --live` cleanly: exit 0, the answer of exactly the
/// poses in its `--record` file.
#[test]
fn ctrl_c_ends_calibrate_live_with_the_answer_of_the_poses_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let Some((_peer, port, dump)) = stream(dir.path()) else {
        return;
    };
    let rec = dir.path().join("rec.csv");
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        &url(port),
        "--seconds",
        "30",
        "--json",
        "--record",
    ])
    .arg(&rec);
    let mut child = spawn_bounded(cmd, Duration::from_secs(60));
    wait_rows(&rec, 200);
    let t = Instant::now();
    child.signal("INT");
    let out = child.wait();
    assert!(
        t.elapsed() < Duration::from_secs(10),
        "{:?} to stop",
        t.elapsed()
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let rows = read_rows(&rec);
    assert_rows_are_the_stream(&rows, &dumped(&dump));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["poses_total"], rows.len());
}

fn live_vrpn(
    poses: &[pivotcal_core::Pose<pivotcal_core::Tool, pivotcal_core::Tracker>],
    extra: &[&str],
) -> std::process::Output {
    let (port, server) = serve_vrpn(
        Mode::TcpOnly,
        VrpnScript {
            tracker: "Tracker0".into(),
            reports: vrpn_reports(poses, 1.0e9, 0.01),
            per_datagram: 5,
            decoys: false,
            cut_after: None,
        },
    );
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}"),
        "--poses",
        &poses.len().to_string(),
        "--max-reconnects",
        "0",
        "--json",
    ])
    .args(extra);
    let out = run_bounded(cmd, Duration::from_secs(60));
    server.join().unwrap().unwrap();
    out
}

/// Live, a recording that turned about one axis only is refused with exit 3 naming the
/// axis, and one whose residuals exceed `--max-rms-distance` exits 4 after printing
/// its answer.
#[test]
fn live_exits_3_when_it_cannot_calibrate_and_4_when_a_limit_fails() {
    use nalgebra::{Rotation3, Unit, Vector3};
    use pivotcal_core::Pose;
    let axis = Unit::new_normalize(Vector3::new(0.0, 0.0, 1.0));
    let (tip, pivot) = (
        Vector3::new(5.0, 3.0, 150.0),
        Vector3::new(100.0, 20.0, -900.0),
    );
    let single: Vec<_> = (0..120)
        .map(|i| {
            let r = Rotation3::from_axis_angle(&axis, i as f64 * 0.05);
            Pose::from_rotation(&r, pivot - r * tip).unwrap()
        })
        .collect();
    let out = live_vrpn(&single, &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("single axis") || stderr.contains("one axis"),
        "{stderr}"
    );

    // 0.5 mm of deterministic jitter on every translation: rms_distance near 0.5.
    let jittered: Vec<_> = pivoting_poses(300, [5.0, 3.0, 150.0], [100.0, 20.0, -900.0])
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let k = i as f64;
            let d = Vector3::new((k * 1.3).sin(), (k * 2.1).cos(), (k * 0.7).sin()) * 0.5;
            Pose::new(*p.rotation(), p.translation() + d).unwrap()
        })
        .collect();
    let out = live_vrpn(&jittered, &["--max-rms-distance", "0.05"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(4), "{stderr}");
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(j["rms_distance"].as_f64().unwrap() > 0.05);
    // The same stream within a limit it meets exits 0.
    let out = live_vrpn(&jittered, &["--max-rms-distance", "5"]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
