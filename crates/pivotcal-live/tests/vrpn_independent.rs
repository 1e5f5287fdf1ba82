//! The VRPN client against a server whose bytes are written here from VRPN's wire
//! format (vrpn_Connection.C: `vrpn_marshall_message`, `pack_sender_description`,
//! `pack_type_description`, `write_vrpn_cookie`; vrpn_Tracker.C: the `Pos_Quat`
//! report), sharing no code with the client's `wire` module:
//!
//! - the cookie: `"vrpn: ver. 07.35  0"`, NUL-padded to 24 bytes;
//! - a message: five big-endian 32-bit words (length of header and body without
//!   padding, seconds, microseconds, sender id, type id), a sixth word (sequence
//!   number) padding the header to 24 bytes, then the body padded to a multiple of 8;
//! - sender and type descriptions: type -1 and -2, the described id in the sender
//!   field, the body a big-endian length of the name with its NUL, then the name;
//! - `vrpn_Tracker Pos_Quat`: sensor (i32), padding (i32), position (3 f64) and
//!   quaternion x, y, z, w (4 f64), all big-endian.

mod common;

use common::*;
use std::io::{Read, Write};
use std::net::TcpListener;
use std::time::Duration;

fn message(sec: u32, usec: u32, sender: i32, kind: i32, seq: u32, body: &[u8]) -> Vec<u8> {
    let mut m = Vec::new();
    m.extend_from_slice(&(24 + body.len() as u32).to_be_bytes());
    m.extend_from_slice(&sec.to_be_bytes());
    m.extend_from_slice(&usec.to_be_bytes());
    m.extend_from_slice(&sender.to_be_bytes());
    m.extend_from_slice(&kind.to_be_bytes());
    m.extend_from_slice(&seq.to_be_bytes());
    m.extend_from_slice(body);
    while m.len() % 8 != 0 {
        m.push(0);
    }
    m
}

fn description(id: i32, kind: i32, name: &str, seq: u32) -> Vec<u8> {
    let mut body = (name.len() as u32 + 1).to_be_bytes().to_vec();
    body.extend_from_slice(name.as_bytes());
    body.push(0);
    message(0, 0, id, kind, seq, &body)
}

fn pos_quat(sensor: i32, p: [f64; 3], q_xyzw: [f64; 4]) -> Vec<u8> {
    let mut b = sensor.to_be_bytes().to_vec();
    b.extend_from_slice(&0i32.to_be_bytes());
    for v in p.iter().chain(&q_xyzw) {
        b.extend_from_slice(&v.to_be_bytes());
    }
    assert_eq!(b.len(), 64);
    b
}

/// A pose per index: position and a unit quaternion (x, y, z, w) that both change.
fn pose(i: usize) -> ([f64; 3], [f64; 4]) {
    let a = i as f64 * 0.01;
    let axis = [a.cos(), a.sin(), 0.5];
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let h = 0.3 + 0.2 * (3.0 * a).sin();
    let (s, c) = h.sin_cos();
    (
        [100.0 + a, -50.0 * a.cos(), 1200.0 + 3.0 * a],
        [s * axis[0] / n, s * axis[1] / n, s * axis[2] / n, c],
    )
}

#[test]
fn tcp_only_client_reads_every_pose_of_a_hand_encoded_server() {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let n = 250;
    let server = std::thread::spawn(move || -> Result<(), String> {
        let (mut s, _) = listener.accept().map_err(|e| e.to_string())?;
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let mut cookie = b"vrpn: ver. 07.35  0".to_vec();
        cookie.resize(24, 0);
        s.write_all(&cookie).map_err(|e| e.to_string())?;
        let mut theirs = [0u8; 24];
        s.read_exact(&mut theirs).map_err(|e| e.to_string())?;
        if !theirs.starts_with(b"vrpn: ver. 07.") {
            return Err(format!("client cookie {theirs:?}"));
        }
        // Drain what the client sends (its own descriptions) so closing is clean.
        let mut reader = s.try_clone().unwrap();
        let drain = std::thread::spawn(move || {
            let mut sink = Vec::new();
            let _ = reader.read_to_end(&mut sink);
        });
        // Ids not 0 and not in name order: the client must map them by name.
        let (tracker, other, pq, vel) = (5, 2, 9, 4);
        let mut out = Vec::new();
        out.extend(description(other, -1, "Button0", 0));
        out.extend(description(tracker, -1, "Tracker0", 1));
        out.extend(description(vel, -2, "vrpn_Tracker Velocity", 2));
        out.extend(description(pq, -2, "vrpn_Tracker Pos_Quat", 3));
        let mut seq = 4;
        for i in 0..n {
            let (p, q) = pose(i);
            let (sec, usec) = (1_700_000_000 + (i / 100) as u32, (i % 100) as u32 * 10_000);
            out.extend(message(sec, usec, tracker, pq, seq, &pos_quat(0, p, q)));
            // Decoys: another sensor, another sender, another type.
            out.extend(message(
                sec,
                usec,
                tracker,
                pq,
                seq + 1,
                &pos_quat(1, [0.0; 3], [0.0, 0.0, 0.0, 1.0]),
            ));
            out.extend(message(
                sec,
                usec,
                other,
                pq,
                seq + 2,
                &pos_quat(0, [9.0; 3], [0.0, 0.0, 0.0, 1.0]),
            ));
            out.extend(message(
                sec,
                usec,
                tracker,
                vel,
                seq + 3,
                &pos_quat(0, [7.0; 3], [0.0, 0.0, 0.0, 1.0]),
            ));
            seq += 4;
        }
        // Written in pieces that cut messages anywhere.
        // The client may hang up as soon as it has its n poses, before the messages
        // that follow the last one are written: that ends the stream, not the test.
        for chunk in out.chunks(37) {
            match s.write_all(chunk) {
                Ok(()) => {}
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::BrokenPipe | std::io::ErrorKind::ConnectionReset
                    ) =>
                {
                    break
                }
                Err(e) => return Err(e.to_string()),
            }
        }
        std::thread::sleep(Duration::from_millis(200));
        let _ = s.shutdown(std::net::Shutdown::Both);
        let _ = drain.join();
        Ok(())
    });
    let got = collect(
        &format!("vrpn+tcp://Tracker0@127.0.0.1:{port}"),
        test_policy(0),
        n,
        Duration::from_secs(30),
    );
    server.join().unwrap().unwrap();
    assert_eq!(got.poses.len(), n, "{:?}", got.notices());
    for (i, p) in got.poses.iter().enumerate() {
        let (pos, q) = pose(i);
        let t = 1_700_000_000.0 + (i / 100) as f64 + (i % 100) as f64 * 0.01;
        assert!(
            (p.time - t).abs() < 1e-6,
            "pose {i}: time {} vs {t}",
            p.time
        );
        assert_eq!(p.pose.translation().as_slice(), &pos, "pose {i}");
        let got_q = p.pose.quaternion();
        let dot = got_q.i * q[0] + got_q.j * q[1] + got_q.k * q[2] + got_q.w * q[3];
        assert!(
            (dot.abs() - 1.0).abs() < 1e-12,
            "pose {i}: {got_q:?} vs {q:?}"
        );
        assert_eq!(p.device, "Tracker0 sensor 0");
    }
}
