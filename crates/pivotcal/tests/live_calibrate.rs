//! `pivotcal calibrate --live` and `digitize --live` through the binary, against
//! pyigtl (a peer we did not write) and the fake VRPN server.

mod common;

use common::*;
use pivotcal_live::testing::{pivoting_poses, serve_vrpn, VrpnScript};
use pivotcal_live::vrpn::Mode;
use std::time::Duration;

fn arr(v: &serde_json::Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn calibrate_live_until_ci_then_offline_and_digitize() {
    if !have_pyigtl() {
        assert!(peer_missing("pyigtl"));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let cal_path = dir.path().join("cal.json");
    let rec_path = dir.path().join("rec.csv");
    let (_peer, port) = start_pyigtl(&[
        "--poses",
        "1500",
        "--rate",
        "300",
        "--header-version",
        "2",
        "--invalid-every",
        "10",
    ]);
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        &format!("igtl://127.0.0.1:{port}/StylusToTracker"),
        "--until-ci",
        "0.1",
        "--json",
        "--max-reconnects",
        "0",
    ])
    .arg("--out")
    .arg(&cal_path)
    .arg("--record")
    .arg(&rec_path);
    let out = run_bounded(cmd, Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let j = json(&out);
    let tip = arr(&j["tip"]);
    assert!(dist(tip, TIP) < 0.2, "tip {tip:?}");
    assert!(dist(arr(&j["pivot"]), PIVOT) < 0.2);
    assert_eq!(j["frame"], "Tracker");
    let used = j["poses_used"].as_u64().unwrap();
    let total = j["poses_total"].as_u64().unwrap();
    let outliers = j["outliers"].as_array().unwrap();
    assert_eq!(total, used + outliers.len() as u64);
    // Every 10th message was INVALID: those are the outliers, by arrival index.
    assert!(!outliers.is_empty());
    assert!(
        outliers.iter().all(|i| i.as_u64().unwrap() % 10 == 9),
        "{outliers:?}"
    );
    // It stopped by itself, well before the 1500 poses, once the 95% radius was small.
    assert!(used < 1300, "used {used}");
    let semi = j["tip_ellipsoid"]["semi_axes"][0].as_f64().unwrap();
    assert!(semi < 0.1, "95% semi-axis {semi}");
    assert!(
        stderr.contains("95% radius") && stderr.contains("coverage"),
        "{stderr}"
    );
    // The recording re-runs offline to the same answer.
    let rows = read_rows(&rec_path);
    assert_eq!(rows.len() as u64, used);
    let mut offline = pivotcal();
    offline.arg("calibrate").arg(&rec_path).arg("--json");
    let off = run_bounded(offline, Duration::from_secs(30));
    assert!(
        off.status.success(),
        "{}",
        String::from_utf8_lossy(&off.stderr)
    );
    let jo = json(&off);
    assert!(
        dist(arr(&jo["tip"]), tip) < 1e-6,
        "offline {:?} vs live {tip:?}",
        arr(&jo["tip"])
    );

    // The calibrated tool as a measuring device: pivoting about the pivot, the mean
    // tip position is the pivot.
    let (_peer2, port2) = start_pyigtl(&["--poses", "300", "--rate", "300"]);
    let mut dig = pivotcal();
    dig.args([
        "digitize",
        "--live",
        &format!("igtl://127.0.0.1:{port2}/StylusToTracker"),
        "--mean",
        "--poses",
        "250",
        "--max-reconnects",
        "0",
    ])
    .arg("--calibration")
    .arg(&cal_path);
    let d = run_bounded(dig, Duration::from_secs(30));
    let text = String::from_utf8_lossy(&d.stdout);
    assert!(d.status.success(), "{}", String::from_utf8_lossy(&d.stderr));
    let line = text
        .lines()
        .find(|l| l.starts_with("mean point (Tracker)"))
        .unwrap_or_else(|| panic!("{text}"));
    let v: Vec<f64> = line
        .split_whitespace()
        .skip(3)
        .take(3)
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(dist([v[0], v[1], v[2]], PIVOT) < 0.2, "{line}");
}

#[test]
fn calibrate_live_in_a_moving_reference_frame() {
    let Some(j) = live_reference_run(300, NamedBy::Url) else {
        return;
    };
    assert_eq!(j["frame"], "Reference");
    let gap = j["reference_pairing"]["largest_gap_s"].as_f64().unwrap();
    assert!(gap > 0.002 && gap <= 0.02, "largest gap {gap}");
    assert_eq!(j["reference_pairing"]["reference"], "ReferenceToTracker");
    // The pivot is fixed in the reference, which moved 100 mm and 20 deg at a constant
    // rate while it came at half the stylus's rate: interpolated at every other stylus
    // pose's time, it is exact, and the default options take every pose. Paired with
    // the latest reference pose instead, the poses split into two groups 0.8 mm apart
    // (the default refused them as two pivots). The tip is off by the peer's noise
    // (0.1 mm per coordinate) only: within five of its reported standard deviations.
    assert_eq!(j["robust"], "auto");
    assert_eq!(j["poses_used"], 300, "{}", j["warnings"]);
    let cov = &j["tip_covariance"];
    let trace: f64 = (0..3).map(|k| cov[k][k].as_f64().unwrap()).sum();
    let err = dist(arr(&j["tip"]), TIP);
    assert!(
        err < 5.0 * trace.sqrt(),
        "tip {:?}, {err:.3} mm off",
        arr(&j["tip"])
    );
}

#[test]
fn calibrate_live_vrpn_udp() {
    let tip = [0.0, 0.0, 0.18];
    let pivot = [1.2, -0.4, 2.1];
    let reports = vrpn_reports(&pivoting_poses(400, tip, pivot), 1.0e9, 0.001);
    let script = VrpnScript {
        tracker: "Tracker0".into(),
        reports,
        per_datagram: 4,
        decoys: true,
        cut_after: None,
    };
    let (port, server) = serve_vrpn(Mode::Udp, script);
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        &format!("vrpn://Tracker0@127.0.0.1:{port}"),
        "--poses",
        "400",
        "--json",
        "--max-reconnects",
        "0",
    ]);
    let out = run_bounded(cmd, Duration::from_secs(30));
    server.join().unwrap().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j = json(&out);
    assert!(dist(arr(&j["tip"]), tip) < 1e-9);
    assert_eq!(j["poses_used"], 400);
}

#[test]
fn no_server_is_a_clear_error() {
    // Bound but not listening: refused, and no other test can take the port.
    let reserved = ReservedPort::new();
    let port = reserved.port();
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        &format!("igtl://127.0.0.1:{port}/X"),
        "--max-reconnects",
        "1",
    ]);
    let out = run_bounded(cmd, Duration::from_secs(30));
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!("could not connect to 127.0.0.1:{port} — is PLUS Server / Slicer's OpenIGTLink connector running, on that port?"))
            && stderr.contains("Connection refused"),
        "{stderr}"
    );
    let mut bad = pivotcal();
    bad.args(["calibrate", "--live", "tcp://nowhere"]);
    let out = run_bounded(bad, Duration::from_secs(10));
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown scheme"));
}

/// Every key the live answer and the file answer must share, compared to 1e-9.
fn assert_same_answer(live: &serde_json::Value, file: &serde_json::Value) {
    fn close(a: &serde_json::Value, b: &serde_json::Value, path: &str) {
        match (a, b) {
            (serde_json::Value::Array(x), serde_json::Value::Array(y)) => {
                assert_eq!(x.len(), y.len(), "{path}: lengths");
                for (k, (u, v)) in x.iter().zip(y).enumerate() {
                    close(u, v, &format!("{path}[{k}]"));
                }
            }
            (serde_json::Value::Number(_), serde_json::Value::Number(_)) => {
                let (u, v) = (a.as_f64().unwrap(), b.as_f64().unwrap());
                assert!(
                    (u - v).abs() <= 1e-9 * (1.0 + u.abs().max(v.abs())),
                    "{path}: live {u} vs file {v}"
                );
            }
            (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
                assert_eq!(x.len(), y.len(), "{path}: keys");
                for (k, u) in x {
                    close(u, &y[k], &format!("{path}.{k}"));
                }
            }
            _ => assert_eq!(a, b, "{path}"),
        }
    }
    for key in [
        "tip",
        "pivot",
        "tip_covariance",
        "pivot_covariance",
        "rms_component",
        "rms_distance",
        "mean_distance",
        "max_distance",
        "outliers",
        "poses_total",
        "poses_used",
        "poses_rejected",
        "method",
        "robust",
        "tip_ellipsoid",
        "noise_model",
    ] {
        close(&live[key], &file[key], key);
    }
}

#[test]
fn live_default_answer_equals_the_file_answer_on_a_stream_with_slips() {
    if !have_pyigtl() {
        assert!(peer_missing("pyigtl"));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let rec_path = dir.path().join("rec.csv");
    let (_peer, port) = start_pyigtl(&[
        "--poses",
        "500",
        "--rate",
        "500",
        "--header-version",
        "2",
        "--slip-fraction",
        "0.2",
    ]);
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        &format!("igtl://127.0.0.1:{port}/StylusToTracker"),
        "--poses",
        "500",
        "--json",
        "--max-reconnects",
        "0",
    ])
    .arg("--record")
    .arg(&rec_path);
    let out = run_bounded(cmd, Duration::from_secs(60));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let live = json(&out);
    // The default handles the slips live as on a file: robust auto rejects them.
    assert_eq!(live["robust"], "auto");
    assert_eq!(live["method"], "one-step");
    let rejected = live["poses_rejected"].as_u64().unwrap();
    assert!((60..=140).contains(&rejected), "rejected {rejected}");
    assert!(
        live["rms_distance"].as_f64().unwrap() < 0.5,
        "{}",
        live["rms_distance"]
    );
    assert!(
        dist(arr(&live["tip"]), TIP) < 0.2,
        "tip {:?}",
        arr(&live["tip"])
    );

    let mut offline = pivotcal();
    offline.arg("calibrate").arg(&rec_path).arg("--json");
    let off = run_bounded(offline, Duration::from_secs(30));
    assert!(
        off.status.success(),
        "{}",
        String::from_utf8_lossy(&off.stderr)
    );
    assert_same_answer(&live, &json(&off));

    // And with plain least squares the slips show: the default's rejection is real.
    let mut plain = pivotcal();
    plain
        .arg("calibrate")
        .arg(&rec_path)
        .args(["--json", "--robust", "none"]);
    let p = json(&run_bounded(plain, Duration::from_secs(30)));
    assert!(
        p["rms_distance"].as_f64().unwrap() > 2.0,
        "{}",
        p["rms_distance"]
    );
}

#[test]
fn reference_option_on_a_live_source_pairs_like_the_url() {
    let Some(j) = live_reference_run(300, NamedBy::Option) else {
        return;
    };
    assert_eq!(j["frame"], "Reference");
    assert_eq!(j["reference_pairing"]["reference"], "ReferenceToTracker");
    assert_eq!(
        j["reference_pairing"]["rule"],
        "reference pose at the tool pose's time in the same stream"
    );
    assert_eq!(j["reference_pairing"]["max_gap_s"], 0.1, "the default gap");
    assert!(dist(arr(&j["tip"]), TIP) < 1.0, "tip {:?}", arr(&j["tip"]));
}

#[test]
fn options_that_cannot_apply_to_the_source_are_refused() {
    let cases: [(&[&str], &str); 5] = [
        (
            &[
                "calibrate",
                "--live",
                "vrpn://Tracker0@127.0.0.1:1",
                "--reference",
                "R",
            ],
            "--reference applies to OpenIGTLink",
        ),
        (
            &[
                "calibrate",
                "--live",
                "igtl://127.0.0.1:1/S",
                "--format",
                "table",
            ],
            "--format applies to files",
        ),
        (
            &["calibrate", "--live", "igtl://127.0.0.1:1/S", "--tool", "S"],
            "--tool applies to files",
        ),
        (&["calibrate", "data.csv", "--until-ci", "0.5"], "--live"),
        (
            &[
                "digitize",
                "--calibration",
                "c.json",
                "in.csv",
                "--seconds",
                "2",
            ],
            "--live",
        ),
    ];
    for (args, says) in cases {
        let mut cmd = pivotcal();
        cmd.args(args);
        let out = run_bounded(cmd, Duration::from_secs(20));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}

#[test]
fn live_options_are_in_the_help() {
    for sub in ["calibrate", "digitize"] {
        let out = run(&[sub, "--help"]);
        let help = String::from_utf8_lossy(&out.stdout);
        for opt in [
            "--live <SOURCE>",
            "--seconds",
            "--poses",
            "--max-reconnects",
            "--connect-timeout",
            "--reference",
        ] {
            assert!(help.contains(opt), "{sub} --help lacks {opt}:\n{help}");
        }
    }
    let out = run(&["calibrate", "--help"]);
    let help = String::from_utf8_lossy(&out.stdout);
    for opt in [
        "--until-ci",
        "--record",
        "--min-coverage",
        "--method <METHOD>",
        "--robust <ROBUST>",
    ] {
        assert!(help.contains(opt), "calibrate --help lacks {opt}:\n{help}");
    }
}

/// The poses of `pivotcal_live::testing::pivoting_poses` as a fake VRPN server's script.
fn vrpn_stream(n: usize) -> (u16, std::thread::JoinHandle<Result<usize, String>>) {
    use common::vrpn_reports;
    use pivotcal_live::testing::{pivoting_poses, serve_vrpn, VrpnScript};
    let reports = vrpn_reports(
        &pivoting_poses(n, [5.0, 3.0, 150.0], [100.0, 20.0, -900.0]),
        1.0e9,
        0.01,
    );
    serve_vrpn(
        pivotcal_live::vrpn::Mode::TcpOnly,
        VrpnScript {
            tracker: "Tracker0".into(),
            reports,
            per_datagram: 1,
            decoys: false,
            cut_after: None,
        },
    )
}

/// `--min-coverage`: with a confidence target met at once, the live run stops as soon
/// as the coverage asked for is seen (long before the stream ends); a coverage no
/// motion can give (170 degrees) is never met, so the run reaches the end of the stream
/// short of its target: exit 2.
#[test]
fn min_coverage_decides_when_a_live_run_stops() {
    let run_live = |coverage: &str| {
        let (port, server) = vrpn_stream(400);
        let o = run(&[
            "calibrate",
            "--live",
            &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}"),
            "--until-ci",
            "1000",
            "--min-coverage",
            coverage,
            "--max-reconnects",
            "0",
            "--json",
        ]);
        let _ = server.join();
        o
    };
    let o = run_live("3");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let n = j["poses_total"].as_u64().unwrap();
    assert!(n < 400, "stopped at the coverage, after {n} poses");
    let o = run_live("170");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
}
