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
