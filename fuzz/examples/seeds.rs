//! Writes seed inputs of the decoders' fuzz targets (`corpus/igtl_*`, `corpus/vrpn_wire`)
//! with the clients' own encoders, as the servers send them: `cargo run --example seeds`
//! from `fuzz/`. The readers' corpora are seeded from the test fixtures (docs/fuzzing.md).

use pivotcal_live::igtl::body::{self, TrackingElement};
use pivotcal_live::vrpn::wire;
use std::path::Path;

fn write(target: &str, name: &str, bytes: &[u8]) {
    let dir = Path::new("corpus").join(target);
    std::fs::create_dir_all(&dir).expect("corpus directory");
    std::fs::write(dir.join(name), bytes).expect("seed written");
}

/// A pose as OpenIGTLink's 12 floats: a rotation of 90 degrees about z, translation.
const TWELVE: [f32; 12] = [
    0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 10.5, -3.0, -1500.0,
];

fn position() -> Vec<u8> {
    [10.5f32, -3.0, -1500.0, 0.0, 0.0, 0.707_106_8, 0.707_106_8]
        .iter()
        .flat_map(|v| v.to_be_bytes())
        .collect()
}

fn main() {
    let element = |name: &str| TrackingElement {
        name: name.into(),
        kind: 2,
        values: TWELVE,
    };
    let contents: [(&str, Vec<u8>); 5] = [
        ("TRANSFORM", body::transform_content(&TWELVE)),
        ("POSITION", position()),
        (
            "TDATA",
            body::tdata_content(&[element("StylusToTracker"), element("ReferenceToTracker")]),
        ),
        ("STATUS", vec![0, 1, 0, 0, 0, 0, 0, 0, 0, 0]),
        ("STT_TDATA", body::stt_tdata_content(50, "Tracker")),
    ];
    let mut stream = Vec::new();
    for (k, (type_name, content)) in contents.iter().enumerate() {
        for version in [1u16, 2] {
            let meta: &[(&str, &str)] = if version == 2 {
                &[("TransformStatus", "OK"), ("Unit", "mm")]
            } else {
                &[]
            };
            let m = body::encode_message(
                version,
                type_name,
                "StylusToTracker",
                1_700_000_000.25,
                content,
                meta,
            );
            let name = format!("{type_name}-v{version}");
            write("igtl_header", &name, &m[..58]);
            let mut b = vec![k as u8, (version - 1) as u8];
            b.extend_from_slice(&m[58..]);
            write("igtl_body", &name, &b);
            write("igtl_stream", &name, &m);
            stream.extend_from_slice(&m);
        }
    }
    write("igtl_stream", "all-types", &stream);

    let mut v = wire::cookie().to_vec();
    v.extend(wire::encode_message(
        1.0,
        0,
        wire::SENDER_DESCRIPTION,
        0,
        &wire::description_payload("Tracker0"),
    ));
    v.extend(wire::encode_message(
        1.0,
        4,
        wire::TYPE_DESCRIPTION,
        1,
        &wire::description_payload(wire::POS_QUAT_TYPE),
    ));
    for i in 0..3 {
        let pq = wire::PosQuat {
            sensor: i,
            position: [10.5, -3.0, -1500.0],
            quaternion_xyzw: [0.0, 0.0, 0.707_106_781, 0.707_106_781],
        };
        v.extend(wire::encode_message(1.5, 0, 4, 2 + i as u32, &pq.encode()));
    }
    v.extend(wire::encode_message(
        2.0,
        0,
        wire::DISCONNECT_MESSAGE,
        9,
        &[],
    ));
    write("vrpn_wire", "session", &v);
    write("vrpn_wire", "cookie", &wire::cookie());
}
