//! Live sources against hostile or awkward peers, through the binary: forged VRPN
//! datagrams from another host, a report over TCP newer than the UDP one after it, and
//! a server that goes away for longer than a fixed reconnection budget would allow.

mod common;

use common::*;
use pivotcal_live::igtl::IgtlClient;
use pivotcal_live::testing::{
    pivoting_poses, serve_tcp_scripts, serve_tcp_scripts_at, serve_vrpn_udp, FakeServer, Hostile,
    VrpnScript,
};
use pivotcal_live::vrpn::wire::PosQuat;
use std::time::Duration;

fn script(reports: Vec<(f64, PosQuat)>) -> VrpnScript {
    VrpnScript {
        tracker: "Tracker0".into(),
        reports,
        per_datagram: 4,
        decoys: true,
        cut_after: None,
    }
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The number before `what` in `text` (`"; 57 UDP datagram(s) ... dropped"`).
fn count_before(text: &str, what: &str) -> Option<u64> {
    let at = text.find(what)?;
    text[..at].split_whitespace().last()?.parse().ok()
}

/// `calibrate --live` on a UDP-mode fake server with `hostile` extras: the JSON object,
/// the recording's bytes, stderr, and what the server did.
fn calibrate_udp(
    reports: &[(f64, PosQuat)],
    hostile: Hostile,
) -> (
    serde_json::Value,
    Vec<u8>,
    String,
    pivotcal_live::testing::HostileReport,
) {
    let (port, server) = serve_vrpn_udp(script(reports.to_vec()), hostile);
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        &format!("vrpn://Tracker0@127.0.0.1:{port}"),
        "--poses",
        &reports.len().to_string(),
        "--json",
        "--max-reconnects",
        "0",
        "--record",
    ])
    .arg(&rec);
    let out = run_bounded(cmd, Duration::from_secs(60));
    let report = server.join().unwrap().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let mut json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // The input names the server's port, which differs between runs.
    json.as_object_mut().unwrap().remove("input");
    (json, std::fs::read(&rec).unwrap(), stderr(&out), report)
}

#[test]
fn forged_vrpn_datagrams_from_another_host_change_nothing() {
    let tip = [0.0, 0.0, 0.18];
    let pivot = [1.2, -0.4, 2.1];
    let reports = vrpn_reports(&pivoting_poses(400, tip, pivot), 1.0e9, 0.001);
    let (clean, clean_rec, _, _) = calibrate_udp(&reports, Hostile::default());
    let forger: std::net::IpAddr = "127.0.0.2".parse().unwrap();
    let (forged, forged_rec, err, sent) = calibrate_udp(
        &reports,
        Hostile {
            forge_from: Some(forger),
            forged_before: 50,
            ..Hostile::default()
        },
    );
    assert!(sent.forged >= 150, "{sent:?}");
    // The truth, then the run without forgery: the same answer and the same recording.
    let tip_got: Vec<f64> = forged["tip"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let off = (0..3)
        .map(|k| (tip_got[k] - tip[k]).abs())
        .fold(0.0, f64::max);
    assert!(off < 1e-9, "tip {tip_got:?}, truth {tip:?}");
    // The clean run lost nothing; the forged one says what it dropped in the JSON too.
    assert_eq!(
        clean["live"],
        serde_json::json!({"connections": 1, "dropped": {}})
    );
    let dropped = &forged["live"]["dropped"];
    assert_eq!(forged["live"]["connections"], 1);
    let what = "UDP datagram(s) from another host than the server";
    let in_json = dropped[what]
        .as_u64()
        .unwrap_or_else(|| panic!("{dropped}"));
    assert_eq!(dropped.as_object().unwrap().len(), 1, "{dropped}");
    let (mut forged, mut clean) = (forged, clean);
    forged.as_object_mut().unwrap().remove("live");
    clean.as_object_mut().unwrap().remove("live");
    assert_eq!(forged, clean);
    assert_eq!(forged_rec, clean_rec);
    assert_eq!(forged["poses_total"], 400);
    // Counted and said: every forged datagram read before the run ended (the 50 sent
    // ahead of the server's first report at least).
    assert!(
        err.contains("dropped a UDP datagram from 127.0.0.2, which is not the server (127.0.0.1)"),
        "{err}"
    );
    let n = count_before(
        &err,
        "UDP datagram(s) from another host than the server dropped",
    )
    .unwrap_or_else(|| panic!("no count in {err}"));
    assert!(n >= 50 && n <= sent.forged as u64, "{n} of {sent:?}: {err}");
    assert_eq!(in_json, n, "the JSON and the terminal count the same drops");
}

#[test]
fn damaged_igtl_messages_are_dropped_and_counted_in_the_json() {
    use pivotcal_live::igtl::body::{encode_message, transform_content, twelve_from_pose};
    use pivotcal_live::testing::Step;
    let tip = [0.0, 0.0, 150.0];
    let pivot = [10.0, 20.0, -1000.0];
    let poses = pivoting_poses(300, tip, pivot);
    // Four messages with one byte of the body flipped (the CRC in the header no longer
    // matches), and a reconnection half way through.
    let damaged = [10, 11, 97, 250];
    let message = |i: usize| {
        let content = transform_content(&twelve_from_pose(&poses[i]));
        let mut m = encode_message(
            1,
            "TRANSFORM",
            "Stylus",
            1.0e9 + i as f64 * 0.01,
            &content,
            &[],
        );
        if damaged.contains(&i) {
            let last = m.len() - 1;
            m[last] ^= 0x40;
        }
        m
    };
    let part = |r: std::ops::Range<usize>| vec![Step::Write(r.flat_map(message).collect())];
    let (port, server) = serve_tcp_scripts(vec![part(0..150), part(150..300)]);
    let mut cmd = pivotcal();
    cmd.args([
        "calibrate",
        "--live",
        &format!("igtl://127.0.0.1:{port}/Stylus"),
        "--poses",
        "296",
        "--json",
    ]);
    let out = run_bounded(cmd, Duration::from_secs(120));
    server.join().unwrap().unwrap();
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Every intact message used, every damaged one dropped and counted.
    assert_eq!(json["poses_used"], 296, "{err}");
    assert_eq!(
        json["live"],
        serde_json::json!({
            "connections": 2,
            "dropped": {"message(s) failing their CRC check": 4}
        }),
        "{err}"
    );
    assert_eq!(
        count_before(&err, "message(s) failing their CRC check dropped"),
        Some(4),
        "{err}"
    );
    assert!(
        err.contains("dropped a TRANSFORM message from \"Stylus\": CRC mismatch"),
        "{err}"
    );
    // The damaged poses are not in the answer: the tip is the truth's, to the float32
    // rounding of TRANSFORM's numbers (about 1e-4 mm a metre from the tracker).
    let got: Vec<f64> = (0..3).map(|k| json["tip"][k].as_f64().unwrap()).collect();
    let off = (0..3).map(|k| (got[k] - tip[k]).abs()).fold(0.0, f64::max);
    assert!(off < 1e-3, "tip {got:?}, truth {tip:?}");
}

#[test]
fn a_tcp_report_newer_than_the_udp_one_after_it_never_puts_time_backwards() {
    // 200 Hz: the second report comes over TCP ahead of the first over UDP, 5 ms older.
    let reports = vrpn_reports(
        &pivoting_poses(200, [0.0, 0.0, 0.18], [1.2, -0.4, 2.1]),
        1.0e9,
        0.005,
    );
    let (port, server) = serve_vrpn_udp(
        script(reports.clone()),
        Hostile {
            tcp_report_first: true,
            ..Hostile::default()
        },
    );
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let mut cmd = pivotcal();
    cmd.args([
        "record",
        &format!("vrpn://Tracker0@127.0.0.1:{port}"),
        "--poses",
        "199",
        "--max-reconnects",
        "0",
        "--out",
    ])
    .arg(&rec);
    let out = run_bounded(cmd, Duration::from_secs(60));
    assert_eq!(server.join().unwrap().unwrap().sent, 200);
    assert!(out.status.success(), "{}", stderr(&out));
    let rows = read_rows(&rec);
    let times: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    assert!(
        times.windows(2).all(|w| w[1] >= w[0]),
        "time goes backwards: {:?}",
        &times[..4]
    );
    // Exactly one of the first two is dropped, whichever the client read second: the
    // UDP one when the TCP report was read first (the usual order), the TCP one when a
    // loaded machine let the client read the UDP socket first and the next UDP report
    // too. Every other report is kept, in order.
    let dropped = if times[0] == reports[0].0 { 1 } else { 0 };
    let kept: Vec<_> = reports
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != dropped)
        .map(|(_, r)| r)
        .collect();
    let expected: Vec<f64> = kept.iter().map(|(t, _)| *t).collect();
    assert_eq!(times, expected);
    for (row, (_, pq)) in rows.iter().zip(&kept) {
        assert_eq!([row[1], row[2], row[3]], pq.position);
    }
    let err = stderr(&out);
    assert!(
        err.contains("dropped a report ") && err.contains(" ms older than the one before it"),
        "{err}"
    );
    assert_eq!(
        count_before(
            &err,
            "report(s) older than the one before (time order kept) dropped"
        ),
        Some(1),
        "{err}"
    );
}

/// OpenIGTLink TRANSFORMs of `Stylus`, 10 ms apart from `t0`.
fn igtl_script(
    poses: &[pivotcal_core::Pose<pivotcal_core::Tool, pivotcal_core::Tracker>],
    t0: f64,
) -> Vec<Vec<pivotcal_live::testing::Step>> {
    let timed: Vec<_> = poses
        .iter()
        .enumerate()
        .map(|(i, p)| (t0 + i as f64 * 0.01, *p))
        .collect();
    <IgtlClient as FakeServer>::poses_script(&timed)
}

#[test]
fn a_lost_connection_keeps_reconnecting_past_the_old_budget_until_the_run_is_done() {
    let poses = pivoting_poses(200, [0.0, 0.0, 150.0], [10.0, 20.0, -1000.0]);
    let (port, first) = serve_tcp_scripts(igtl_script(&poses[..100], 1.0e9));
    // Back after 36 s: longer than the 15 attempts (about 26 s) the run used to allow.
    let second = serve_tcp_scripts_at(
        port,
        Duration::from_secs(36),
        igtl_script(&poses[100..], 1.0e9 + 100.0),
    );
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let mut cmd = pivotcal();
    cmd.args([
        "record",
        &format!("igtl://127.0.0.1:{port}/Stylus"),
        "--poses",
        "200",
        "--out",
    ])
    .arg(&rec);
    let out = run_bounded(cmd, Duration::from_secs(180));
    first.join().unwrap().unwrap();
    second.join().unwrap().unwrap();
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert_eq!(read_rows(&rec).len(), 200);
    assert!(err.contains("reconnected to OpenIGTLink server"), "{err}");
    // It said it was waiting, and tried more often than the old limit of 15.
    assert!(err.contains("waiting for the server to come back"), "{err}");
    let attempts = err
        .match_indices("attempt ")
        .filter_map(|(i, m)| {
            let rest = &err[i + m.len()..];
            let end = rest
                .find(|c: char| !c.is_ascii_digit())
                .unwrap_or(rest.len());
            rest[..end].parse::<u32>().ok()
        })
        .max()
        .unwrap_or(0);
    assert!(attempts > 15, "attempts {attempts}: {err}");
}

#[test]
fn max_reconnects_still_caps_a_lost_connection() {
    let poses = pivoting_poses(50, [0.0, 0.0, 150.0], [10.0, 20.0, -1000.0]);
    let (port, server) = serve_tcp_scripts(igtl_script(&poses, 1.0e9));
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let mut cmd = pivotcal();
    cmd.args([
        "record",
        &format!("igtl://127.0.0.1:{port}/Stylus"),
        "--poses",
        "100",
        "--max-reconnects",
        "2",
        "--out",
    ])
    .arg(&rec);
    let out = run_bounded(cmd, Duration::from_secs(60));
    server.join().unwrap().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("gave up after 2 reconnection attempts"),
        "{err}"
    );
    assert!(err.contains("the 50 received are in"), "{err}");
    assert_eq!(read_rows(&rec).len(), 50);
}
