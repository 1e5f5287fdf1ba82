//! The VRPN client against a fake server that writes the exact wire format, in both
//! connection modes, with decoy senders, sensors and types, and a server that cuts a
//! message in half.

mod common;

use common::*;
use nalgebra::Vector3;
use pivotcal_core::{Accumulator, Solution};
use pivotcal_live::testing::{pivoting_poses, serve_vrpn, VrpnScript};
use pivotcal_live::vrpn::wire::PosQuat;
use pivotcal_live::vrpn::Mode;
use pivotcal_live::LiveEvent;
use std::time::Duration;

const TIP: [f64; 3] = [0.0, 0.0, 0.18];
const PIVOT: [f64; 3] = [1.2, -0.4, 2.1];

fn script(n: usize, per_datagram: usize, cut_after: Option<usize>) -> VrpnScript {
    let reports = pivoting_poses(n, TIP, PIVOT)
        .iter()
        .enumerate()
        .map(|(i, p)| {
            (
                1_797_172_800.0 + i as f64 * 0.0005,
                PosQuat::from_pose(0, p),
            )
        })
        .collect();
    VrpnScript {
        tracker: "Tracker0".into(),
        reports,
        per_datagram,
        decoys: true,
        cut_after,
    }
}

fn run(mode: Mode, per_datagram: usize) {
    let s = script(400, per_datagram, None);
    let expected = s.reports.clone();
    let (port, server) = serve_vrpn(mode, s);
    let scheme = if mode == Mode::Udp {
        "vrpn"
    } else {
        "vrpn+tcp"
    };
    let got = collect(
        &format!("{scheme}://Tracker0@127.0.0.1:{port}"),
        test_policy(0),
        400,
        Duration::from_secs(20),
    );
    assert_eq!(server.join().unwrap(), Ok(400));
    assert_eq!(got.poses.len(), 400, "{:?}", got.notices());
    for (p, (t, pq)) in got.poses.iter().zip(&expected) {
        assert!((p.time - t).abs() < 1e-6, "time {} vs {t}", p.time);
        assert_eq!(p.pose.translation(), &Vector3::from(pq.position));
        assert_eq!(p.device, "Tracker0 sensor 0");
    }
    // The decoy sensor is named; the decoy type (velocity) is not taken for poses.
    got.assert_told("Tracker0 sensor 1");
    // The HiBall-scale motion (metres) gives back the tip.
    let mut acc = Accumulator::new();
    got.poses.iter().for_each(|p| acc.add(&p.pose));
    let sol = Solution::from_accumulator(&acc).unwrap();
    assert!((sol.tip.coords - Vector3::from(TIP)).norm() < 1e-9);
    assert!(got.events.iter().any(|e| matches!(e, LiveEvent::Connected { peer } if peer.contains(if mode == Mode::Udp { "UDP" } else { "TCP only" }))));
}

#[test]
fn udp_mode_several_messages_per_datagram() {
    run(Mode::Udp, 5);
}

#[test]
fn tcp_only_mode() {
    run(Mode::TcpOnly, 3);
}

#[test]
fn numeric_name_picks_a_sensor_of_tracker0() {
    let (port, server) = serve_vrpn(Mode::TcpOnly, script(50, 1, None));
    // Sensor 1 is the decoy the server adds: one per batch, 50 batches.
    let got = collect(
        &format!("vrpn+tcp://1@127.0.0.1:{port}"),
        test_policy(0),
        50,
        Duration::from_secs(20),
    );
    server.join().unwrap().unwrap();
    assert_eq!(got.poses.len(), 50);
    assert!(got.poses.iter().all(|p| p.device == "Tracker0 sensor 1"));
}

#[test]
fn server_cutting_a_message_in_half() {
    let (port, server) = serve_vrpn(Mode::TcpOnly, script(100, 4, Some(37)));
    let got = collect(
        &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}"),
        test_policy(1),
        1000,
        Duration::from_secs(20),
    );
    assert_eq!(server.join().unwrap(), Ok(37));
    assert_eq!(
        got.poses.len(),
        37,
        "every whole report before the cut is kept"
    );
    got.assert_told("middle of a message");
    assert!(
        matches!(got.events.last(), Some(LiveEvent::GaveUp { .. })),
        "{:?}",
        got.events.last()
    );
    assert!(got
        .events
        .iter()
        .any(|e| matches!(e, LiveEvent::Reconnecting { attempt: 1, .. })));
}

#[test]
fn not_a_vrpn_server() {
    use pivotcal_live::testing::{serve_tcp_scripts, Step};
    let (port, server) = serve_tcp_scripts(vec![vec![Step::Write(
        b"HTTP/1.1 400 Bad Request\r\n\r\n".to_vec(),
    )]]);
    let got = collect(
        &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}"),
        test_policy(0),
        1,
        Duration::from_secs(10),
    );
    server.join().unwrap().unwrap();
    assert!(got.poses.is_empty());
    got.assert_told("not a VRPN 07.xx cookie");
}

#[test]
fn no_server_connects_back() {
    // A UDP port nobody answers on: the source says why and gives up.
    let silent = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = silent.local_addr().unwrap().port();
    let mut policy = test_policy(0);
    policy.connect_timeout = Duration::from_millis(700);
    let got = collect(
        &format!("vrpn://Tracker0@127.0.0.1:{port}"),
        policy,
        1,
        Duration::from_secs(10),
    );
    let mut request = [0u8; 64];
    silent
        .set_read_timeout(Some(Duration::from_secs(1)))
        .unwrap();
    let n = silent.recv(&mut request).unwrap();
    let text = std::str::from_utf8(&request[..n]).unwrap();
    assert!(
        text.starts_with("127.0.0.1 ") && text.ends_with('\0'),
        "{text:?}"
    );
    got.assert_told("did not connect back");
}
