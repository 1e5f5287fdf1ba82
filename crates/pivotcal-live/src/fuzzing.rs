//! Entry points of the fuzz targets (`fuzz/`) and of the test that replays their corpora
//! (`tests/fuzz_corpus.rs`): bytes as a server would send them, decoded the way the
//! clients decode them. Each returns normally for any input; a panic is a bug in a
//! decoder.

use crate::igtl::{body, crc, header, reader};
use crate::vrpn::wire;
use pivotcal_core::{Pose, Tool, Tracker};

/// Decodes the first 58 bytes as an OpenIGTLink header.
pub fn igtl_header(data: &[u8]) {
    if let Some(raw) = data.first_chunk::<{ header::HEADER_SIZE }>() {
        if let Ok(h) = header::Header::decode(raw) {
            let _ = h.time_seconds();
            let _ = header::Header::decode(&h.encode());
        }
    }
}

/// The message types [`igtl_body`] decodes a body as.
const BODY_TYPES: [&str; 5] = ["TRANSFORM", "POSITION", "TDATA", "STATUS", "STT_TDATA"];

/// Decodes `data[2..]` as an OpenIGTLink body of the type `data[0]` picks, under a
/// header of version `data[1] % 3 + 1` (2 and 3 carry the v3 extended header and
/// metadata), and turns what it holds into poses as the client does.
pub fn igtl_body(data: &[u8]) {
    let [kind, version, rest @ ..] = data else {
        return;
    };
    let h = header::Header {
        version: u16::from(*version % 3 + 1),
        type_name: BODY_TYPES[usize::from(*kind) % BODY_TYPES.len()].to_string(),
        device_name: "StylusToTracker".to_string(),
        timestamp: 0,
        body_size: rest.len() as u64,
        crc: crc::crc64(rest),
    };
    if let Ok(b) = body::decode_body(&h, rest) {
        use_body(&b);
    }
}

fn use_body(b: &body::Body) {
    let _ = body::transform_status(&b.metadata);
    match &b.content {
        body::Content::Transform(v) => {
            let _ = body::pose_from_twelve(v);
        }
        body::Content::Position {
            position,
            quaternion: Some([x, y, z, w]),
        } => {
            let p = position.map(f64::from);
            let _ = Pose::<Tool, Tracker>::from_quaternion(p, [*w, *x, *y, *z].map(f64::from));
        }
        body::Content::TrackingData(elements) => {
            for e in elements {
                let _ = body::pose_from_twelve(&e.values);
            }
        }
        _ => {}
    }
}

/// Reads `data` as the byte stream of an OpenIGTLink connection, message by message,
/// until it ends. The CRC of every whole message is set right first (so that the
/// fuzzer reaches the bodies; a wrong CRC is only a dropped message).
pub fn igtl_stream(data: &[u8]) {
    let mut bytes = data.to_vec();
    let mut at = 0;
    while let Some(raw) = bytes.get(at..at + header::HEADER_SIZE) {
        let size = u64::from_be_bytes(raw[42..50].try_into().expect("8 bytes"));
        let start = at + header::HEADER_SIZE;
        let Some(end) = usize::try_from(size)
            .ok()
            .and_then(|s| start.checked_add(s))
            .filter(|&e| e <= bytes.len())
        else {
            break;
        };
        let c = crc::crc64(&bytes[start..end]);
        bytes[at + 50..at + 58].copy_from_slice(&c.to_be_bytes());
        at = end;
    }
    let mut r = reader::MessageReader::new(std::io::Cursor::new(bytes));
    for _ in 0..100_000 {
        match r.poll() {
            Ok(Some(reader::Item::Message { body, .. })) => use_body(&body),
            Ok(Some(_)) => {}
            Ok(None) | Err(_) => break,
        }
    }
    let _ = r.stats();
}

/// Reads `data` as a VRPN connection sends it: the 24-byte cookie, then messages
/// (sender and type descriptions, Pos_Quat reports, anything else), decoded and turned
/// into poses as the client does; the rest is also framed as one UDP datagram.
pub fn vrpn_wire(data: &[u8]) {
    let (cookie, rest) = data.split_at(data.len().min(wire::COOKIE_SIZE));
    let _ = wire::check_cookie(cookie);
    for buf in [rest, data] {
        let mut messages = wire::messages(buf);
        for m in messages.by_ref() {
            let Ok((h, payload)) = m else { break };
            let _ = h.time_seconds();
            if h.type_id < 0 {
                let _ = wire::decode_description(payload);
            } else if let Ok(pq) = wire::PosQuat::decode(payload) {
                let [x, y, z, w] = pq.quaternion_xyzw;
                let _ = Pose::<Tool, Tracker>::from_quaternion(pq.position, [w, x, y, z]);
            }
        }
        let _ = messages.used();
    }
}

/// A target's entry point: one input, read to its end.
pub type Entry = fn(&[u8]);

/// The fuzz targets of the decoders: each target's name, and how it reads one input.
pub const TARGETS: &[(&str, Entry)] = &[
    ("igtl_header", igtl_header),
    ("igtl_body", igtl_body),
    ("igtl_stream", igtl_stream),
    ("vrpn_wire", vrpn_wire),
];

/// The entry point of the fuzz target named `name` (one of [`TARGETS`]).
pub fn target(name: &str) -> Option<Entry> {
    TARGETS.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
}
