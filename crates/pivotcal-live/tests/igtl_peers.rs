//! The OpenIGTLink client against implementations we did not write: the reference C++
//! library's example servers (Debian `openigtlink-examples`, built by
//! `.ci/setup-live.sh`) and pyigtl from PyPI.

mod common;

use common::*;
use nalgebra::{Matrix3, Vector3};
use pivotcal_core::{Accumulator, Calibration, Frame, Pose, ResidualStats, Solution, Tool};
use pivotcal_live::LiveEvent;
use std::process::Stdio;
use std::time::Duration;

/// The pose the examples' `GetRandomTestMatrix(phi, theta)` builds, in the same f32
/// arithmetic: position 50 (cos phi, sin phi, cos phi), quaternion (x, y, z, w) =
/// (0, 2/3 cos theta, 1/sqrt(3), 2/3 sin theta) normalised.
fn example_matrix(phi: f32, theta: f32) -> (Matrix3<f64>, Vector3<f64>) {
    let p = [50.0 * phi.cos(), 50.0 * phi.sin(), 50.0 * phi.cos()];
    let mut q = [
        0.0f32,
        0.666_666_7 * theta.cos(),
        0.577_350_26,
        0.666_666_7 * theta.sin(),
    ];
    let m = (q.iter().map(|v| v * v).sum::<f32>()).sqrt();
    q.iter_mut().for_each(|v| *v /= m);
    let [x, y, z, w] = q.map(|v| v as f64);
    let r = Matrix3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - z * w),
        2.0 * (x * z + y * w),
        2.0 * (x * y + z * w),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - x * w),
        2.0 * (x * z - y * w),
        2.0 * (y * z + x * w),
        1.0 - 2.0 * (x * x + y * y),
    );
    (r, Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64))
}

fn assert_pose_close(
    got: &Pose<Tool, pivotcal_core::Tracker>,
    r: &Matrix3<f64>,
    t: &Vector3<f64>,
    what: &str,
) {
    let dr = (got.rotation() - r).amax();
    let dt = (got.translation() - t).amax();
    assert!(
        dr < 1e-5 && dt < 1e-4,
        "{what}: rotation off by {dr:e}, translation by {dt:e}"
    );
}

/// The examples' poses, in order: phi advances by 0.2 and theta by 0.1 per message
/// (per message of the channel, for TrackingDataServer).
fn assert_example_poses(got: &Collected, device: &str) {
    let (mut phi, mut theta) = (0.0f32, 0.0f32);
    for (i, p) in got.poses.iter().enumerate() {
        let (r, t) = example_matrix(phi, theta);
        assert_pose_close(&p.pose, &r, &t, &format!("{device} pose {i}"));
        assert_eq!(p.device, device);
        phi += 0.2;
        theta += 0.1;
    }
}

#[test]
fn trackerserver_transforms_and_its_disconnects() {
    let Some(exe) = igtl_example("TrackerServer") else {
        assert!(peer_missing("TrackerServer (openigtlink-examples)"));
        return;
    };
    let (_peer, port) = spawn_peer_on_port(|port| {
        let mut c = std::process::Command::new(&exe);
        c.args([port.to_string(), "100".into()])
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        c
    });
    // TrackerServer sends 100 TRANSFORMs per connection and then drops the client: the
    // source must say so, reconnect, and go on where the server's counter left off.
    let got = collect(
        &format!("igtl://127.0.0.1:{port}/Tracker"),
        waiting_policy(40),
        150,
        Duration::from_secs(20),
    );
    // Poses already received when the source was stopped are delivered too.
    assert!(
        got.poses.len() >= 150,
        "{} poses; {:?}",
        got.poses.len(),
        got.notices()
    );
    assert_example_poses(&got, "Tracker");
    let reconnects = got.count(|e| matches!(e, LiveEvent::Connected { .. }));
    assert!(reconnects >= 2, "connected {reconnects} times");
    got.assert_told("closed the connection");
    // Poses are timestamped by the server (igtl::TimeStamp), in Unix seconds.
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64();
    assert!(got.poses.iter().all(|p| (p.time - now).abs() < 60.0));
}

#[test]
fn trackingdataserver_tdata_after_stt_and_stp() {
    let Some(exe) = igtl_example("TrackingDataServer") else {
        assert!(peer_missing("TrackingDataServer (openigtlink-examples)"));
        return;
    };
    let log = tempfile::NamedTempFile::new().unwrap();
    let (mut peer, port) = spawn_peer_on_port(|port| {
        let mut c = std::process::Command::new(&exe);
        c.arg(port.to_string())
            .stdout(Stdio::null())
            .stderr(Stdio::from(log.reopen().unwrap()));
        c
    });
    let got = collect(
        &format!("igtl://127.0.0.1:{port}/Channel%201?resolution=5"),
        waiting_policy(40),
        60,
        Duration::from_secs(20),
    );
    assert!(
        got.poses.len() >= 60 && got.poses.len() < 100,
        "{} poses; {:?}",
        got.poses.len(),
        got.notices()
    );
    assert_example_poses(&got, "Channel 1");
    // The other channels are named, not mixed in.
    got.assert_told("\"Channel 0\"");
    // The reference implementation decoded our STT_TDATA (it checks the CRC before
    // starting the stream), its 5 ms resolution, and our STP_TDATA on stopping.
    std::thread::sleep(Duration::from_millis(300));
    let _ = peer.0.kill();
    let _ = peer.0.wait();
    let text = std::fs::read_to_string(log.path()).unwrap();
    assert!(text.contains("Received a STT_TDATA message."), "{text}");
    assert!(text.contains("Interval = 5 (ms)"), "{text}");
    assert!(text.contains("Received a STP_TDATA message."), "{text}");
}

const TIP: [f64; 3] = [12.5, -3.0, 160.0];
const PIVOT: [f64; 3] = [100.0, 50.0, -1200.0];

fn calibrate<W: Frame>(poses: &[Pose<Tool, W>]) -> Calibration<W> {
    let mut acc = Accumulator::new();
    poses.iter().for_each(|p| acc.add(p));
    let sol = Solution::from_accumulator(&acc).expect("solvable");
    let mut stats = ResidualStats::new();
    poses.iter().for_each(|p| {
        stats.add(&sol.residual(p));
    });
    Calibration::new(sol, &stats)
}

fn pyigtl_args(extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = [
        "--tip", "12.5", "-3.0", "160.0", "--pivot", "100", "50", "-1200", "--poses", "300",
        "--rate", "300",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

fn pyigtl_calibration(header_version: &str, invalid_every: usize) {
    if !have_pyigtl() {
        assert!(peer_missing("pyigtl (pip install pyigtl numpy)"));
        return;
    }
    let ie = invalid_every.to_string();
    let mut extra = vec!["--header-version", header_version];
    if invalid_every > 0 {
        extra.extend(["--invalid-every", ie.as_str()]);
    }
    let args = pyigtl_args(&extra);
    let (_peer, port) = start_pyigtl(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let got = collect(
        &format!("igtl://127.0.0.1:{port}/StylusToTracker"),
        test_policy(0),
        10_000,
        Duration::from_secs(30),
    );
    let expected = 300 - 300usize.checked_div(invalid_every).unwrap_or(0);
    assert_eq!(got.poses.len(), expected, "{:?}", got.notices());
    let skipped =
        got.count(|e| matches!(e, LiveEvent::Skipped { reason, .. } if reason.to_string().contains("INVALID")));
    assert_eq!(skipped, 300 - expected);
    let poses: Vec<_> = got.poses.iter().map(|p| p.pose).collect();
    let cal = calibrate(&poses);
    let err = (cal.tip.coords - Vector3::from(TIP)).norm();
    let radius = cal.tip_ellipsoid(0.95).semi_axes[0];
    assert!(
        err < 0.2,
        "tip {:?} is {err:.3} mm from the truth",
        cal.tip.to_array()
    );
    assert!(
        err < 3.0 * radius,
        "tip error {err:.4} vs 95% radius {radius:.4}"
    );
    assert!((cal.pivot.coords - Vector3::from(PIVOT)).norm() < 0.2);
    // pyigtl timestamps each message with the send schedule: strictly increasing.
    assert!(got.poses.windows(2).all(|w| w[1].time > w[0].time));
}

#[test]
fn pyigtl_v2_pivoting_tool_recovers_the_tip() {
    pyigtl_calibration("1", 0);
}

#[test]
fn pyigtl_v3_metadata_invalid_status_is_dropped_and_tip_recovered() {
    pyigtl_calibration("2", 10);
}

#[test]
fn pyigtl_moving_reference_pairs_by_time() {
    if !have_pyigtl() {
        assert!(peer_missing("pyigtl (pip install pyigtl numpy)"));
        return;
    }
    // The divot is on the phantom, near its reference (as in the operating room).
    let mut args = pyigtl_args(&["--header-version", "2", "--reference", "ReferenceToTracker"]);
    args.splice(5..8, ["30", "20", "-80"].map(String::from));
    let (_peer, port) = start_pyigtl(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let got = collect(
        &format!(
            "igtl://127.0.0.1:{port}/StylusToTracker?reference=ReferenceToTracker&max_gap=0.02"
        ),
        test_policy(0),
        10_000,
        Duration::from_secs(30),
    );
    // The reference comes at half the stylus rate, with the same timestamp as every
    // other stylus pose; the others are between two reference poses 1/300 s away.
    assert_eq!(got.poses.len(), 300, "{:?}", got.notices());
    let largest_gap = got
        .poses
        .iter()
        .map(|p| p.reference.as_ref().unwrap().gap)
        .fold(0.0, f64::max);
    assert!(
        largest_gap > 0.002 && largest_gap < 0.004,
        "largest gap {largest_gap}"
    );
    let in_ref: Vec<_> = got
        .poses
        .iter()
        .map(|p| p.in_reference().unwrap())
        .collect();
    let cal = calibrate(&in_ref);
    // The reference moved (at a constant velocity and turn rate) while the stylus
    // pivoted; at the stylus's times it is interpolated exactly, so the tip is off by
    // the peer's noise only (0.1 mm per coordinate): within five standard deviations,
    // from that noise and the poses' geometry.
    let sd = (cal.tip_covariance.trace() / cal.residual_variance * 0.1f64.powi(2)).sqrt();
    let err = (cal.tip.coords - Vector3::from(TIP)).norm();
    assert!(
        err < 5.0 * sd,
        "tip in reference frame {:?}, {err:.3} mm off",
        cal.tip.to_array()
    );
    assert!(
        (cal.pivot.coords - Vector3::new(30.0, 20.0, -80.0)).norm() < 0.5,
        "pivot {:?}",
        cal.pivot.to_array()
    );
    eprintln!("reference pairing: tip error {err:.3} mm, largest gap {largest_gap:.4} s");
    // Without the reference, the same motion gives large error figures.
    let in_tracker: Vec<_> = got.poses.iter().map(|p| p.pose).collect();
    let bad = calibrate(&in_tracker);
    assert!(
        bad.figures.rms_distance > 5.0,
        "rms_distance {}",
        bad.figures.rms_distance
    );
}
