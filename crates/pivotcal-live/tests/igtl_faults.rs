//! Faults from an OpenIGTLink server: the exact bytes come from a scripted server, so
//! each fault is made on purpose and the poses before it are known. The messages are
//! built here by hand from the OpenIGTLink specification, sharing no code with the
//! client's encoder:
//!
//! - header (58 bytes, big-endian): version u16, type name (12 bytes, NUL-padded),
//!   device name (20 bytes), timestamp u64 (seconds in the high 32 bits, the fraction
//!   times 2^32 in the low), body size u64, CRC-64 (ECMA-182) of the body u64;
//! - version 2 body: extended header (header size u16 = 12, metadata header size u16,
//!   metadata size u32, message id u32), the content, the metadata header (count u16,
//!   then per entry key size u16, value encoding u16, value size u32), the keys and
//!   values;
//! - TRANSFORM content: 12 float32, the rotation column by column, then the translation.

mod common;

use common::*;
use pivotcal_core::{Pose, Tool, Tracker};
use pivotcal_live::igtl::reader::{Item, MessageReader};
use pivotcal_live::testing::{pivoting_poses, serve_tcp_scripts, Step};
use pivotcal_live::{DropReason, LiveEvent};
use std::time::Duration;

/// CRC-64/ECMA-182 (polynomial 0x42F0E1EBA9EA3693, initial 0, not reflected), bit by bit.
fn crc64(bytes: &[u8]) -> u64 {
    let mut crc = 0u64;
    for &b in bytes {
        crc ^= (b as u64) << 56;
        for _ in 0..8 {
            crc = if crc & (1 << 63) != 0 {
                (crc << 1) ^ 0x42F0_E1EB_A9EA_3693
            } else {
                crc << 1
            };
        }
    }
    crc
}

#[test]
fn the_hand_written_crc_has_the_published_check_value() {
    // The check value of CRC-64/ECMA-182 ("123456789").
    assert_eq!(crc64(b"123456789"), 0x6C40_DF5F_0B49_7347);
}

fn padded<const N: usize>(s: &str) -> [u8; N] {
    let mut a = [0u8; N];
    a[..s.len()].copy_from_slice(s.as_bytes());
    a
}

/// One OpenIGTLink message, byte by byte.
fn encode_message(
    version: u16,
    type_name: &str,
    device: &str,
    time: f64,
    content: &[u8],
    metadata: &[(&str, &str)],
) -> Vec<u8> {
    let mut body = Vec::new();
    if version >= 2 {
        let meta_header = 2 + 8 * metadata.len();
        let meta_size: usize = metadata.iter().map(|(k, v)| k.len() + v.len()).sum();
        body.extend_from_slice(&12u16.to_be_bytes());
        body.extend_from_slice(&(meta_header as u16).to_be_bytes());
        body.extend_from_slice(&(meta_size as u32).to_be_bytes());
        body.extend_from_slice(&0u32.to_be_bytes());
        body.extend_from_slice(content);
        body.extend_from_slice(&(metadata.len() as u16).to_be_bytes());
        for (k, v) in metadata {
            body.extend_from_slice(&(k.len() as u16).to_be_bytes());
            body.extend_from_slice(&3u16.to_be_bytes()); // US-ASCII
            body.extend_from_slice(&(v.len() as u32).to_be_bytes());
        }
        for (k, v) in metadata {
            body.extend_from_slice(k.as_bytes());
            body.extend_from_slice(v.as_bytes());
        }
    } else {
        body.extend_from_slice(content);
    }
    let secs = time.floor();
    let stamp = ((secs as u64) << 32) | (((time - secs) * 4_294_967_296.0) as u64);
    let mut m = Vec::new();
    m.extend_from_slice(&version.to_be_bytes());
    m.extend_from_slice(&padded::<12>(type_name));
    m.extend_from_slice(&padded::<20>(device));
    m.extend_from_slice(&stamp.to_be_bytes());
    m.extend_from_slice(&(body.len() as u64).to_be_bytes());
    m.extend_from_slice(&crc64(&body).to_be_bytes());
    assert_eq!(m.len(), 58);
    m.extend(body);
    m
}

/// TRANSFORM content: the 12 numbers as big-endian float32.
fn transform_content(values: &[f32; 12]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_be_bytes()).collect()
}

/// The 12 numbers of a pose: rotation columns, then the translation.
fn twelve_from_pose(p: &Pose<Tool, Tracker>) -> [f32; 12] {
    let (r, t) = (p.rotation(), p.translation());
    [
        r[(0, 0)],
        r[(1, 0)],
        r[(2, 0)],
        r[(0, 1)],
        r[(1, 1)],
        r[(2, 1)],
        r[(0, 2)],
        r[(1, 2)],
        r[(2, 2)],
        t.x,
        t.y,
        t.z,
    ]
    .map(|v| v as f32)
}

fn messages(n: usize, offset: usize) -> Vec<Vec<u8>> {
    pivoting_poses(n + offset, [0.0, 0.0, 150.0], [10.0, 20.0, -900.0])
        .iter()
        .enumerate()
        .skip(offset)
        .map(|(i, p)| {
            encode_message(
                1,
                "TRANSFORM",
                "Stylus",
                1000.0 + i as f64 * 0.01,
                &transform_content(&twelve_from_pose(p)),
                &[],
            )
        })
        .collect()
}

/// Serves `bytes` on one connection to a source `igtl://127.0.0.1:PORT{path}` that does
/// not reconnect; what the source said.
fn serve_once(bytes: Vec<u8>, path: &str) -> Collected {
    let (port, server) = serve_tcp_scripts(vec![vec![Step::Write(bytes)]]);
    let got = collect(
        &format!("igtl://127.0.0.1:{port}{path}"),
        test_policy(0),
        100,
        Duration::from_secs(20),
    );
    server.join().unwrap().unwrap();
    got
}

fn times(got: &Collected) -> Vec<usize> {
    got.poses
        .iter()
        .map(|p| ((p.time - 1000.0) / 0.01).round() as usize)
        .collect()
}

#[test]
fn disconnect_mid_stream_then_reconnect() {
    let first = messages(30, 0);
    let second = messages(20, 30);
    let mut cut = first[..25].concat();
    cut.extend_from_slice(&first[25][..40]); // half a header of message 25
    let (port, server) = serve_tcp_scripts(vec![
        vec![Step::Write(cut)],
        vec![
            Step::Sleep(Duration::from_millis(50)),
            Step::Write(second.concat()),
        ],
    ]);
    let got = collect(
        &format!("igtl://127.0.0.1:{port}/Stylus"),
        test_policy(1),
        45,
        Duration::from_secs(20),
    );
    let sent = server.join().unwrap().unwrap();
    assert_eq!(times(&got), (0..25).chain(30..50).collect::<Vec<_>>());
    let order: Vec<&str> = got
        .events
        .iter()
        .filter_map(|e| match e {
            LiveEvent::Connected { .. } => Some("connected"),
            LiveEvent::Disconnected { .. } => Some("disconnected"),
            LiveEvent::Reconnecting { .. } => Some("reconnecting"),
            _ => None,
        })
        .collect();
    assert_eq!(
        &order[..4],
        ["connected", "disconnected", "reconnecting", "connected"]
    );
    got.assert_told("middle of a message (message header: 40 of 58 bytes");
    // Each connection began with our STT_TDATA request, decodable and CRC-correct.
    for bytes in &sent {
        let mut r = MessageReader::new(&bytes[..]);
        match r.poll().unwrap().unwrap() {
            Item::Skipped { header } => {
                assert_eq!(header.type_name, "STT_TDATA")
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(r.stats().crc_errors, 0);
    }
}

#[test]
fn corrupt_crc_is_dropped_and_counted() {
    let mut msgs = messages(20, 0);
    for i in [3, 4, 11] {
        let last = msgs[i].len() - 1;
        msgs[i][last] ^= 1;
    }
    let got = serve_once(msgs.concat(), "");
    assert_eq!(
        times(&got),
        (0..20)
            .filter(|i| ![3, 4, 11].contains(i))
            .collect::<Vec<_>>()
    );
    // One drop event per damaged message (the command counts them and says it once),
    // naming the device of the damaged message's header and the two CRCs.
    let crc: Vec<String> = got
        .events
        .iter()
        .filter_map(|e| match e {
            LiveEvent::Dropped(d @ DropReason::CrcMismatch { .. }) => Some(d.to_string()),
            _ => None,
        })
        .collect();
    assert_eq!(crc.len(), 3, "{crc:?}");
    assert!(
        crc.iter()
            .all(|c| c.starts_with("dropped a TRANSFORM message from \"Stylus\": CRC mismatch")),
        "{crc:?}"
    );
}

#[test]
fn garbage_bytes_end_the_connection_with_a_clear_message() {
    let msgs = messages(10, 0);
    let mut bytes = msgs[..6].concat();
    bytes.extend((0..300u32).map(|i| (i * 97 + 13) as u8));
    bytes.extend(msgs[6..].concat());
    let got = serve_once(bytes, "/Stylus");
    assert_eq!(times(&got), (0..6).collect::<Vec<_>>());
    got.assert_told("garbage in the stream");
    assert!(matches!(got.events.last(), Some(LiveEvent::GaveUp { .. })));
}

#[test]
fn huge_body_claim_is_refused() {
    let msgs = messages(5, 0);
    let mut huge = msgs[4].clone();
    huge[42..50].copy_from_slice(&(1u64 << 62).to_be_bytes());
    let mut bytes = msgs[..4].concat();
    bytes.extend(huge);
    let got = serve_once(bytes, "/Stylus");
    assert_eq!(times(&got), vec![0, 1, 2, 3]);
    got.assert_told("claims a body of 4611686018427387904 bytes");
}

#[test]
fn unknown_types_are_skipped_and_other_devices_named() {
    let msgs = messages(6, 0);
    let mut bytes = Vec::new();
    for (i, m) in msgs.iter().enumerate() {
        bytes.extend(m);
        bytes.extend(encode_message(
            1,
            "IMAGE",
            "US",
            0.0,
            &vec![i as u8; 100_000],
            &[],
        ));
        bytes.extend(encode_message(
            2,
            "STRING",
            "Msg",
            0.0,
            b"\x00\x03\x00\x02hi",
            &[("k", "v")],
        ));
        let other = encode_message(
            1,
            "TRANSFORM",
            "Probe",
            0.0,
            &transform_content(&[1., 0., 0., 0., 1., 0., 0., 0., 1., 0., 0., 0.]),
            &[],
        );
        bytes.extend(other);
    }
    let got = serve_once(bytes, "");
    assert_eq!(times(&got), (0..6).collect::<Vec<_>>());
    got.assert_told("using \"Stylus\"");
    got.assert_told("\"Probe\", ignored");
    got.assert_told("skipping IMAGE");
}

#[test]
fn invalid_matrix_is_skipped_not_fatal() {
    let msgs = messages(4, 0);
    let scaled = encode_message(
        1,
        "TRANSFORM",
        "Stylus",
        2000.0,
        &transform_content(&[2., 0., 0., 0., 2., 0., 0., 0., 2., 0., 0., 0.]),
        &[],
    );
    let nan = encode_message(
        1,
        "TRANSFORM",
        "Stylus",
        2000.0,
        &transform_content(&[f32::NAN; 12]),
        &[],
    );
    let bytes = [
        msgs[0].clone(),
        scaled,
        msgs[1].clone(),
        nan,
        msgs[2].clone(),
    ]
    .concat();
    let got = serve_once(bytes, "/Stylus");
    assert_eq!(times(&got), vec![0, 1, 2]);
    let reasons: Vec<_> = got
        .events
        .iter()
        .filter_map(|e| match e {
            LiveEvent::Skipped { reason, .. } => Some(reason.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(reasons.len(), 2);
    assert!(
        reasons[0].to_string().contains("not orthonormal"),
        "{reasons:?}"
    );
    assert!(
        reasons[1].to_string().contains("not a finite number"),
        "{reasons:?}"
    );
}

#[test]
fn nothing_listening_is_unreachable_at_once_without_retries() {
    // Bound but not listening: refused, and no other test can take the port.
    let reserved = ReservedPort::new();
    let port = reserved.port();
    let start = std::time::Instant::now();
    let got = collect(
        &format!("igtl://127.0.0.1:{port}"),
        test_policy(5),
        1,
        Duration::from_secs(20),
    );
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "{:?}",
        start.elapsed()
    );
    assert!(got.poses.is_empty());
    assert_eq!(
        got.count(|e| matches!(e, LiveEvent::Reconnecting { .. })),
        0,
        "a server that never answered is not reconnected to: {:?}",
        got.events
    );
    match &got.events[..] {
        [LiveEvent::Unreachable {
            server,
            hint,
            reason,
        }] => {
            assert_eq!(server, &format!("127.0.0.1:{port}"));
            assert!(
                hint.contains("PLUS Server") && hint.contains("OpenIGTLink"),
                "{hint}"
            );
            assert!(reason.contains("Connection refused"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_server_not_up_yet_is_waited_for_with_a_policy_that_says_so() {
    use pivotcal_live::igtl::IgtlClient;
    use pivotcal_live::testing::{serve_tcp_scripts_later, FakeServer};
    // Refused until the server listens on the very socket held since the start.
    let reserved = ReservedPort::new();
    let port = reserved.port();
    // Nothing for the whole wait: waiting, then unreachable.
    let mut policy = test_policy(5);
    policy.wait_for_server = Some(Duration::from_millis(600));
    let start = std::time::Instant::now();
    let got = collect(
        &format!("igtl://127.0.0.1:{port}"),
        policy.clone(),
        1,
        Duration::from_secs(20),
    );
    let took = start.elapsed();
    assert!(
        took >= Duration::from_millis(550) && took < Duration::from_secs(6),
        "{took:?}"
    );
    assert!(
        got.count(|e| matches!(e, LiveEvent::Waiting { .. })) >= 2,
        "{:?}",
        got.events
    );
    assert!(matches!(
        got.events.last(),
        Some(LiveEvent::Unreachable { .. })
    ));
    // A server that comes up during the wait is connected to.
    let poses: Vec<_> = pivoting_poses(20, [0.0, 0.0, 150.0], [10.0, 20.0, -900.0])
        .into_iter()
        .enumerate()
        .map(|(i, p)| (i as f64 * 0.01, p))
        .collect();
    let server = serve_tcp_scripts_later(
        move || reserved.listen(),
        Duration::from_millis(500),
        IgtlClient::poses_script(&poses),
    );
    policy.wait_for_server = Some(Duration::from_secs(10));
    let got = collect(
        &format!("igtl://127.0.0.1:{port}/Stylus"),
        policy,
        20,
        Duration::from_secs(20),
    );
    server.join().unwrap().unwrap();
    assert_eq!(got.poses.len(), 20, "{:?}", got.events);
    assert!(got.count(|e| matches!(e, LiveEvent::Waiting { .. })) >= 1);
}

#[test]
fn stop_flag_ends_a_silent_connection_promptly() {
    use std::sync::atomic::Ordering;
    // Silent for 5 s: a client that ignored the flag would wait that long.
    let (port, server) = serve_tcp_scripts(vec![vec![Step::Sleep(Duration::from_secs(5))]]);
    let spec = format!("igtl://127.0.0.1:{port}").parse().unwrap();
    let mut src = pivotcal_live::LiveSource::new(spec, test_policy(0));
    let stop = src.stop_flag();
    assert!(matches!(
        src.next_event(),
        Some(LiveEvent::Connected { .. })
    ));
    let t = std::time::Instant::now();
    std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(200));
        stop.store(true, Ordering::SeqCst);
    });
    assert_eq!(src.next_event(), None);
    // The flag is set after 200 ms and polled every 50 ms: 2.5 s is ten times that.
    assert!(
        t.elapsed() < Duration::from_millis(2500),
        "stopped after {:?}",
        t.elapsed()
    );
    drop(src);
    // On stopping the client said STP_TDATA.
    let sent = server.join().unwrap().unwrap();
    assert!(sent[0].windows(9).any(|w| w == b"STP_TDATA"));
}
