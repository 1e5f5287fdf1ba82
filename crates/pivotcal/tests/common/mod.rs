//! The helpers every test binary of the command uses: the binary under a deadline,
//! peers, ports and simulations, from the workspace's harness (`pivotcal-testkit`),
//! and what is particular to this crate's tests.
#![allow(dead_code, unused_imports)]

pub use pivotcal_testkit::{
    have_pyigtl, have_python, igtl_example, on_ci, peer_missing, peer_missing_with, read_rows,
    run_bounded, run_bounded_stdin, spawn_bounded, spawn_peer_on_port, succeeds_within,
    wait_listening, Bounded, Peer, ReservedPort, Unanswered, DEADLINE,
};

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub const TIP: [f64; 3] = [12.5, -3.0, 160.0];
pub const PIVOT: [f64; 3] = [100.0, 50.0, -1200.0];

/// The binary under test.
pub fn pivotcal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pivotcal"))
}

/// `pivotcal ARGS...` under the default [`DEADLINE`].
pub fn run(args: &[&str]) -> Output {
    let mut cmd = pivotcal();
    cmd.args(args);
    run_bounded(cmd, DEADLINE)
}

/// `pivotcal ARGS...` under the default [`DEADLINE`], asserted to exit 0.
pub fn run_ok(args: &[&str]) -> Output {
    let o = run(args);
    assert!(
        o.status.success(),
        "{args:?}: exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// `pivotcal ARGS...` with `input` on stdin, under the default [`DEADLINE`].
pub fn run_stdin(args: &[&str], input: &[u8]) -> Output {
    let mut cmd = pivotcal();
    cmd.args(args);
    run_bounded_stdin(cmd, Some(input), DEADLINE)
}

/// `pivotcal simulate --out DIR/NAME.csv --truth DIR/NAME.truth.json EXTRA...`: the
/// recording and its truth.
pub fn simulate(dir: &Path, name: &str, extra: &[&str]) -> (PathBuf, serde_json::Value) {
    pivotcal_testkit::simulate(Path::new(env!("CARGO_BIN_EXE_pivotcal")), dir, name, extra)
}

/// Starts the pyigtl pivot server (tests/peers of pivotcal-live) serving [`TIP`] and
/// [`PIVOT`], with `extra` arguments; returns it and its port.
pub fn start_pyigtl(extra: &[&str]) -> (Peer, u16) {
    let mut args = vec![
        "--tip", "12.5", "-3.0", "160.0", "--pivot", "100", "50", "-1200",
    ];
    args.extend_from_slice(extra);
    pivotcal_testkit::start_pyigtl(&args, false)
}

/// How `calibrate --live` is told which device is the reference.
pub enum NamedBy {
    /// `?reference=ReferenceToTracker&max_gap=0.02` in the source.
    Url,
    /// `--reference ReferenceToTracker` (the default gap).
    Option,
}

/// `calibrate --live --json --poses POSES` of the pyigtl peer streaming 400 poses of a
/// stylus at 300 Hz against a reference that moves (100 mm and 20 deg, at a constant
/// rate) and is sent at half that rate, the pivot fixed in the reference: the JSON, or
/// `None` (said, or a failure under CI) where pyigtl is missing.
pub fn live_reference_run(poses: usize, by: NamedBy) -> Option<serde_json::Value> {
    if !have_pyigtl() {
        assert!(peer_missing("pyigtl"));
        return None;
    }
    let (_peer, port) = start_pyigtl(&[
        "--poses",
        "400",
        "--rate",
        "300",
        "--header-version",
        "2",
        "--reference",
        "ReferenceToTracker",
    ]);
    let mut cmd = pivotcal();
    cmd.args(["calibrate", "--live"]);
    match by {
        NamedBy::Url => cmd.arg(format!(
            "igtl://127.0.0.1:{port}/StylusToTracker?reference=ReferenceToTracker&max_gap=0.02"
        )),
        NamedBy::Option => cmd
            .arg(format!("igtl://127.0.0.1:{port}/StylusToTracker"))
            .args(["--reference", "ReferenceToTracker"]),
    };
    cmd.args([
        "--poses",
        &poses.to_string(),
        "--json",
        "--max-reconnects",
        "0",
    ]);
    let out = run_bounded(cmd, std::time::Duration::from_secs(60));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(serde_json::from_slice(&out.stdout).expect("JSON on stdout"))
}

/// `pivotcal ARGS...` run in `dir` (for relative paths and what lands beside them),
/// under the default [`DEADLINE`].
pub fn run_in(dir: &Path, args: &[&str]) -> Output {
    let mut cmd = pivotcal();
    cmd.current_dir(dir).args(args);
    run_bounded(cmd, DEADLINE)
}

/// The JSON on `o`'s stdout, whatever the exit status; a panic shows both streams.
pub fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "not JSON ({e}): stdout {} stderr {}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    })
}

/// The JSON on `o`'s stdout, after asserting that the run succeeded.
pub fn ok_json(o: &Output) -> serde_json::Value {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    json(o)
}

/// `pivotcal ARGS...`, asserted to succeed: the JSON it prints.
pub fn run_json(args: &[&str]) -> serde_json::Value {
    json(&run_ok(args))
}

/// `poses` as the reports of a fake VRPN server's script, all of sensor 0: the `i`-th
/// stamped `t0 + i * dt` seconds.
pub fn vrpn_reports(
    poses: &[pivotcal_core::Pose<pivotcal_core::Tool, pivotcal_core::Tracker>],
    t0: f64,
    dt: f64,
) -> Vec<(f64, pivotcal_live::vrpn::wire::PosQuat)> {
    poses
        .iter()
        .enumerate()
        .map(|(i, p)| {
            (
                t0 + i as f64 * dt,
                pivotcal_live::vrpn::wire::PosQuat::from_pose(0, p),
            )
        })
        .collect()
}

/// The data rows (time,x,y,z,qw,qx,qy,qz) that `pivotcal simulate EXTRA...` prints.
pub fn simulated_rows(extra: &[&str]) -> Vec<Vec<f64>> {
    let mut args = vec!["simulate"];
    args.extend_from_slice(extra);
    let o = run_ok(&args);
    String::from_utf8(o.stdout)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

/// The numbers of a JSON array of indices (`outliers`, `rejected`).
pub fn indices(v: &serde_json::Value) -> Vec<u64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect()
}

/// What the command printed on stdout.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// What the command printed on stderr.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The stdout of a run asserted to exit 0 (both streams shown when it did not).
#[track_caller]
pub fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}\n{}", stdout(o), stderr(o));
    stdout(o)
}

/// A path as the argument it is on the command line.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The rows of a simulated CSV: `[time, x, y, z, qw, qx, qy, qz]`.
pub fn rows(csv: &Path) -> Vec<[f64; 8]> {
    std::fs::read_to_string(csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            std::array::from_fn(|k| v[k])
        })
        .collect()
}

/// A fake VRPN server (TCP) streaming a simulated hand pivoting an optical stylus
/// (`pivotcal-trackersim`, seed 11), as fast as the client reads.
pub fn stream(poses: usize) -> (u16, std::thread::JoinHandle<Result<usize, String>>) {
    let rec = pivotcal_trackersim::Scenario {
        poses,
        seed: 11,
        ..pivotcal_trackersim::Scenario::default()
    }
    .generate();
    let reports = pivotcal_live::testing::pos_quat_reports(
        rec.tool.iter().flatten().map(|p| (p.time, p.r, p.t)),
    );
    pivotcal_live::testing::serve_vrpn(
        pivotcal_live::vrpn::Mode::TcpOnly,
        pivotcal_live::testing::VrpnScript {
            tracker: "Tracker0".into(),
            reports,
            per_datagram: 1,
            decoys: false,
            cut_after: None,
        },
    )
}
