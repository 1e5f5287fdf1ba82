//! Connecting to a live tracker, through the binary: one that never answers ends at once
//! and says where to look, `--wait` waits for a server that is not up yet, and a run
//! that gives up before its target fails and says so.

mod common;

use common::{ok, run, s, simulate, stderr, stdout};
use std::time::Duration;

// ------------------------------------------------------- a tracker that never answered

#[test]
fn a_tracker_that_never_answered_ends_at_once_and_says_where_to_look() {
    // Bound but not listening: refused, and no other test can take the port.
    let reserved = common::ReservedPort::new();
    let port = reserved.port();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec.csv");
    let igtl = format!("igtl://127.0.0.1:{port}/StylusToTracker");
    let vrpn = format!("vrpn+tcp://Tracker0@127.0.0.1:{port}");
    let cal = dir.path().join("cal.json");
    let (csv, _) = simulate(dir.path(), "rec", &["--poses", "50"]);
    ok(&run(&["calibrate", s(&csv), "--out", s(&cal)]));
    for (args, hint) in [
        (
            vec!["record", igtl.as_str(), "--out", s(&out)],
            "is PLUS Server / Slicer's OpenIGTLink connector running, on that port?",
        ),
        (
            vec!["calibrate", "--live", igtl.as_str()],
            "OpenIGTLink connector",
        ),
        (
            vec![
                "digitize",
                "--live",
                igtl.as_str(),
                "--calibration",
                s(&cal),
            ],
            "OpenIGTLink connector",
        ),
        (
            vec!["record", vrpn.as_str(), "--out", s(&out)],
            "is the VRPN server (vrpn_server",
        ),
    ] {
        let start = std::time::Instant::now();
        let o = run(&args);
        let took = start.elapsed();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(took < Duration::from_secs(5), "{args:?} took {took:?}");
        let e = stderr(&o);
        assert!(
            e.contains(&format!("could not connect to 127.0.0.1:{port} — ")) && e.contains(hint),
            "{args:?}: {e}"
        );
        assert!(!e.contains("reconnecting"), "{args:?}: {e}");
    }
}

#[test]
fn wait_waits_for_a_server_that_is_not_up_yet() {
    use pivotcal_live::igtl::IgtlClient;
    use pivotcal_live::testing::{pivoting_poses, serve_tcp_scripts_later, FakeServer};
    // Refused until the server listens on the very socket held since the start.
    let reserved = common::ReservedPort::new();
    let port = reserved.port();
    let poses: Vec<_> = pivoting_poses(80, [0.0, 0.0, 150.0], [10.0, 20.0, -900.0])
        .into_iter()
        .enumerate()
        .map(|(i, p)| (i as f64 * 0.01, p))
        .collect();
    let server = serve_tcp_scripts_later(
        move || reserved.listen(),
        Duration::from_millis(1500),
        IgtlClient::poses_script(&poses),
    );
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let o = run(&[
        "record",
        &format!("igtl://127.0.0.1:{port}/Stylus"),
        "--wait=20",
        "--poses",
        "80",
        "--out",
        s(&rec),
    ]);
    server.join().unwrap().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("waiting for 127.0.0.1:{port} to answer")),
        "{}",
        stderr(&o)
    );
    assert_eq!(common::read_rows(&rec).len(), 80);
    // A bad --wait is refused.
    let o = run(&[
        "record",
        "igtl://127.0.0.1:1/X",
        "--wait=-3",
        "--out",
        s(&rec),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--wait=-3"), "{}", stderr(&o));
}

#[test]
fn a_live_run_that_gives_up_before_its_target_fails_and_says_so() {
    use pivotcal_live::igtl::IgtlClient;
    use pivotcal_live::testing::{pivoting_poses, FakeServer};
    // Tracker-like noise on the translation (0.1 mm, a fixed sequence).
    let noise = |i: usize, k: usize| ((i * 7919 + k * 104729) % 2001) as f64 / 10000.0 - 0.1;
    let poses: Vec<_> = pivoting_poses(120, [0.0, 0.0, 150.0], [10.0, 20.0, -900.0])
        .into_iter()
        .enumerate()
        .map(|(i, p)| {
            let t = p.translation() + nalgebra::Vector3::new(noise(i, 0), noise(i, 1), noise(i, 2));
            let p = pivotcal_core::Pose::new(*p.rotation(), t).unwrap();
            (i as f64 * 0.01, p)
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    // The server sends 120 poses and closes; nothing comes back.
    let (source, server) = IgtlClient::serve(IgtlClient::poses_script(&poses));
    let o = run(&[
        "record",
        &source,
        "--poses",
        "1000",
        "--max-reconnects",
        "0",
        "--out",
        s(&rec),
    ]);
    let _ = server.join();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("the source gave up after 120 pose(s) of the 1000 asked for (--poses)"),
        "{e}"
    );
    assert!(
        e.contains(&format!("the 120 received are in {}", s(&rec))),
        "{e}"
    );
    assert_eq!(common::read_rows(&rec).len(), 120);
    // calibrate --live: the result of what arrived is shown, not saved, exit 2.
    let (source, server) = IgtlClient::serve(IgtlClient::poses_script(&poses));
    let cal = dir.path().join("cal.json");
    let o = run(&[
        "calibrate",
        "--live",
        &source,
        "--poses",
        "1000",
        "--max-reconnects",
        "0",
        "--out",
        s(&cal),
        "--record",
        s(&rec),
    ]);
    let _ = server.join();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("tip (Tool)"),
        "{}\n{}",
        stdout(&o),
        stderr(&o)
    );
    let e = stderr(&o);
    assert!(
        e.contains("gave up after 120 pose(s)") && e.contains("was not saved"),
        "{e}"
    );
    assert!(!cal.exists(), "an incomplete calibration was saved");
    // Reaching the target is success, as before.
    let (source, server) = IgtlClient::serve(IgtlClient::poses_script(&poses));
    let o = run(&["record", &source, "--poses", "100", "--out", s(&rec)]);
    let _ = server.join();
    assert!(o.status.success(), "{}", stderr(&o));
}

/// `--connect-timeout S`: a server that never answers the handshake ends the run after
/// S seconds (exit 2), not after the default 3 s or a longer timeout.
#[test]
fn connect_timeout_bounds_one_connection_attempt() {
    let dir = tempfile::tempdir().unwrap();
    let silent = common::ReservedPort::new().unanswered();
    let attempt = |timeout: &str| {
        let t = std::time::Instant::now();
        let o = run(&[
            "record",
            &format!("igtl://127.0.0.1:{}/X", silent.port()),
            "--connect-timeout",
            timeout,
            "--out",
            s(&dir.path().join("rec.csv")),
        ]);
        (o, t.elapsed())
    };
    let (o, quick) = attempt("0.5");
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // Ten times the timeout asked for, and below the 8 s of the second run.
    assert!(quick < std::time::Duration::from_secs(5), "{quick:?}");
    let (o, slow) = attempt("8");
    assert_eq!(o.status.code(), Some(2));
    assert!(slow >= std::time::Duration::from_secs(8), "{slow:?}");
}
