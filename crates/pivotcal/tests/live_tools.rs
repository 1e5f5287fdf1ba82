//! Several tools in one live run, through the binary: two sensors of the fake VRPN
//! server and two devices of a scripted OpenIGTLink server, each tool calibrated on its
//! own with its own stop rule and its own `--record` file; a bad device or sensor list
//! is refused. The truth is the tip and pivot each tool's poses were made with.

mod common;

use common::*;
use pivotcal_core::{Pose, Tool, Tracker};
use pivotcal_live::igtl::body::{encode_message, transform_content, twelve_from_pose};
use pivotcal_live::testing::{pivoting_poses, serve_tcp_scripts, serve_vrpn, Step, VrpnScript};
use pivotcal_live::vrpn::wire::PosQuat;
use pivotcal_live::vrpn::Mode;
use std::time::Duration;

fn arr(v: &serde_json::Value) -> [f64; 3] {
    std::array::from_fn(|k| v[k].as_f64().unwrap())
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

const TIP_A: [f64; 3] = [10.0, -4.0, 150.0];
const PIVOT_A: [f64; 3] = [100.0, 50.0, -1200.0];
const TIP_B: [f64; 3] = [-6.0, 3.0, 120.0];
const PIVOT_B: [f64; 3] = [-80.0, 20.0, -1000.0];

/// The two tools' poses interleaved in time: `a` of the first, `b` of the second.
fn two_tools(a: usize, b: usize) -> Vec<(usize, Pose<Tool, Tracker>)> {
    let pa = pivoting_poses(a, TIP_A, PIVOT_A);
    let pb = pivoting_poses(b, TIP_B, PIVOT_B);
    let mut out = Vec::new();
    for i in 0..a.max(b) {
        if let Some(p) = pa.get(i) {
            out.push((0, *p));
        }
        if let Some(p) = pb.get(i) {
            out.push((1, *p));
        }
    }
    out
}

#[test]
fn two_vrpn_sensors_each_calibrated_with_its_own_stop_and_record() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let reports = two_tools(500, 700)
        .into_iter()
        .enumerate()
        .map(|(i, (sensor, p))| {
            let q = p.quaternion();
            let t = p.translation();
            (
                1.0e9 + i as f64 * 0.001,
                PosQuat {
                    sensor: sensor as i32,
                    position: [t.x, t.y, t.z],
                    quaternion_xyzw: [q.i, q.j, q.k, q.w],
                },
            )
        })
        .collect();
    let script = VrpnScript {
        tracker: "Tracker0".into(),
        reports,
        per_datagram: 4,
        decoys: false,
        cut_after: None,
    };
    let (port, _server) = serve_vrpn(Mode::Udp, script);
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        &format!("vrpn://Tracker0@127.0.0.1:{port}?sensor=0,1"),
        "--poses",
        "300",
        "--json",
        "--max-reconnects",
        "0",
    ])
    .arg("--record")
    .arg(&rec);
    let out = run_bounded(cmd, Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let j = json(&out);
    let list = j.as_array().expect("a JSON array, one object per tool");
    assert_eq!(list.len(), 2, "{j}");
    for (k, (tip, pivot)) in [(TIP_A, PIVOT_A), (TIP_B, PIVOT_B)].into_iter().enumerate() {
        let t = &list[k];
        let name = format!("Tracker0 sensor {k}");
        assert_eq!(t["tool"], name.as_str());
        // Each stopped on its own at its 300 poses (the second sends more).
        assert_eq!(t["poses_used"], 300, "{name}");
        assert!(dist(arr(&t["tip"]), tip) < 1e-3, "{name}: tip {}", t["tip"]);
        assert!(
            dist(arr(&t["pivot"]), pivot) < 1e-3,
            "{name}: {}",
            t["pivot"]
        );
        assert!(
            stderr.contains(&format!("{name}: done at 300 poses")),
            "{stderr}"
        );
        // Its poses, written as they arrived, re-run offline to the same tip.
        let file = dir.path().join(format!("rec.Tracker0_sensor_{k}.csv"));
        assert_eq!(read_rows(&file).len(), 300, "{}", file.display());
        let off = run(&["calibrate", file.to_str().unwrap(), "--json"]);
        assert!(off.status.success());
        let jo = json(&off);
        assert!(dist(arr(&jo["tip"]), arr(&t["tip"])) < 1e-9);
    }
    assert!(
        !rec.exists(),
        "one file per tool, none under the name given"
    );
}

#[test]
fn two_igtl_devices_each_calibrated_and_named_on_plain_lines() {
    let mut bytes = Vec::new();
    let names = ["StylusToTracker", "PointerToTracker"];
    for (i, (k, p)) in two_tools(400, 400).into_iter().enumerate() {
        let content = transform_content(&twelve_from_pose(&p));
        let time = 1.0e9 + i as f64 * 0.002;
        bytes.extend(encode_message(
            1,
            "TRANSFORM",
            names[k],
            time,
            &content,
            &[],
        ));
        if i % 50 == 0 {
            // A device not asked for: ignored.
            bytes.extend(encode_message(
                1,
                "TRANSFORM",
                "ProbeToTracker",
                time,
                &content,
                &[],
            ));
        }
    }
    let (port, _server) = serve_tcp_scripts(vec![vec![
        Step::Write(bytes),
        Step::Sleep(Duration::from_millis(300)),
    ]]);
    let out = run(&[
        "calibrate",
        "--live",
        &format!("igtl://127.0.0.1:{port}/StylusToTracker,PointerToTracker"),
        "--poses",
        "250",
        "--max-reconnects",
        "0",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    // Plain lines (stderr is no terminal) name the tool.
    for name in names {
        assert!(
            stderr
                .lines()
                .any(|l| l.starts_with(&format!("pivotcal: {name}: "))),
            "{stderr}"
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let blocks: Vec<&str> = text.split("== tool ").skip(1).collect();
    assert_eq!(blocks.len(), 2, "{text}");
    for (block, (name, tip)) in blocks.iter().zip([(names[0], TIP_A), (names[1], TIP_B)]) {
        assert!(block.starts_with(&format!("{name} ==")), "{block}");
        let line = block.lines().find(|l| l.starts_with("tip (Tool)")).unwrap();
        let v: Vec<f64> = line
            .split_whitespace()
            .filter_map(|w| w.parse().ok())
            .collect();
        assert!(dist([v[0], v[1], v[2]], tip) < 1e-3, "{line}");
    }
}

#[test]
fn a_bad_device_or_sensor_list_is_refused() {
    for (source, says) in [
        (
            "igtl://127.0.0.1:9/StylusToTracker,,PointerToTracker",
            "empty item",
        ),
        (
            "igtl://127.0.0.1:9/StylusToTracker,StylusToTracker",
            "twice",
        ),
        (
            "vrpn://Tracker0@127.0.0.1:9?sensor=0,one",
            "not a sensor number",
        ),
        ("vrpn://Tracker0@127.0.0.1:9?sensor=1,1", "twice"),
    ] {
        let out = run(&["calibrate", "--live", source, "--poses", "10"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{source}: {stderr}");
        assert!(stderr.contains(says), "{source}: {stderr}");
    }
    // --send sends one calibration: refused with several tools, before recording.
    let out = run(&[
        "calibrate",
        "--live",
        "igtl://127.0.0.1:9/A,B",
        "--send",
        "--poses",
        "10",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("names 2 tools"), "{stderr}");
}
