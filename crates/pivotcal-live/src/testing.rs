//! Fake servers that write the exact wire formats, for tests of this crate and of the
//! command line (no VRPN package exists to test against, and fault cases — a CRC
//! flipped, a message cut in half — cannot be asked of a real server).
//!
//! Every server binds an ephemeral loopback port, serves a bounded script and stops by
//! itself; its thread returns what it saw, or the first problem. [`FakeServer`] gives
//! each protocol's fake server to tests written once for every protocol.
//!
//! Compiled for this crate's tests and with the `testing` feature only.

use crate::igtl::body::{encode_message, transform_content, twelve_from_pose};
use crate::igtl::IgtlClient;
use crate::vrpn::wire::{
    self, check_cookie, cookie, description_payload, PosQuat, COOKIE_SIZE, SENDER_DESCRIPTION,
    TYPE_DESCRIPTION, UDP_DESCRIPTION,
};
use crate::vrpn::{Mode, VrpnClient};
use crate::Protocol;
use pivotcal_core::{Pose, Tool, Tracker};
use std::io::{ErrorKind, Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream, UdpSocket};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a fake server waits for a client before giving up.
pub const ACCEPT_TIMEOUT: Duration = Duration::from_secs(10);

/// One step of a scripted TCP connection.
#[derive(Clone, Debug)]
pub enum Step {
    /// Write these bytes.
    Write(Vec<u8>),
    /// Pause.
    Sleep(Duration),
}

fn accept_within(listener: &TcpListener, timeout: Duration) -> Result<TcpStream, String> {
    listener.set_nonblocking(true).map_err(|e| e.to_string())?;
    let start = Instant::now();
    loop {
        match listener.accept() {
            Ok((s, _)) => {
                s.set_nonblocking(false).map_err(|e| e.to_string())?;
                return Ok(s);
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                if start.elapsed() > timeout {
                    return Err("no client connected".into());
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(e) => return Err(e.to_string()),
        }
    }
}

/// Reads what the client sent so far (so closing sends FIN, not RST) and returns it.
fn drain(s: &mut TcpStream) -> Vec<u8> {
    let mut got = Vec::new();
    let _ = s.set_read_timeout(Some(Duration::from_millis(20)));
    let mut buf = [0u8; 4096];
    while let Ok(n) = s.read(&mut buf) {
        if n == 0 {
            break;
        }
        got.extend_from_slice(&buf[..n]);
    }
    got
}

fn close(mut s: TcpStream) -> Vec<u8> {
    let got = drain(&mut s);
    let _ = s.shutdown(Shutdown::Write);
    std::thread::sleep(Duration::from_millis(20));
    let mut rest = drain(&mut s);
    let mut all = got;
    all.append(&mut rest);
    all
}

/// What a scripted server's thread returns: the bytes each client sent, or the problem.
pub type ScriptResult = JoinHandle<Result<Vec<Vec<u8>>, String>>;

/// A TCP server on an ephemeral loopback port that serves one script per connection,
/// in order, closing each connection at the end of its script. The thread returns the
/// bytes each client sent.
pub fn serve_tcp_scripts(scripts: Vec<Vec<Step>>) -> (u16, ScriptResult) {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind loopback");
    let port = listener.local_addr().expect("local addr").port();
    let handle = std::thread::spawn(move || {
        let mut received = Vec::new();
        for script in scripts {
            let mut s = accept_within(&listener, ACCEPT_TIMEOUT)?;
            let _ = s.set_nodelay(true);
            for step in script {
                match step {
                    Step::Write(b) => s.write_all(&b).map_err(|e| format!("write: {e}"))?,
                    Step::Sleep(d) => std::thread::sleep(d),
                }
            }
            received.push(close(s));
        }
        Ok(received)
    });
    (port, handle)
}

/// [`serve_tcp_scripts`] on a given loopback port, listening only once `delay` has
/// passed (a server that is not up yet when its client starts).
pub fn serve_tcp_scripts_at(port: u16, delay: Duration, scripts: Vec<Vec<Step>>) -> ScriptResult {
    serve_tcp_scripts_later(
        move || TcpListener::bind(("127.0.0.1", port)),
        delay,
        scripts,
    )
}

/// [`serve_tcp_scripts`] on the listener `listen` gives once `delay` has passed (a
/// server that is not up yet when its client starts). Handing over a socket bound
/// beforehand keeps the port from being taken in the meantime.
pub fn serve_tcp_scripts_later(
    listen: impl FnOnce() -> std::io::Result<TcpListener> + Send + 'static,
    delay: Duration,
    scripts: Vec<Vec<Step>>,
) -> ScriptResult {
    std::thread::spawn(move || {
        std::thread::sleep(delay);
        let listener = listen().map_err(|e| format!("listen: {e}"))?;
        let mut received = Vec::new();
        for script in scripts {
            let mut s = accept_within(&listener, ACCEPT_TIMEOUT)?;
            let _ = s.set_nodelay(true);
            for step in script {
                match step {
                    Step::Write(b) => s.write_all(&b).map_err(|e| format!("write: {e}"))?,
                    Step::Sleep(d) => std::thread::sleep(d),
                }
            }
            received.push(close(s));
        }
        Ok(received)
    })
}

/// What a fake VRPN server sends.
#[derive(Clone, Debug)]
pub struct VrpnScript {
    /// The tracker's (sender's) name.
    pub tracker: String,
    /// Reports: time and pose, sent in order.
    pub reports: Vec<(f64, PosQuat)>,
    /// Messages per UDP datagram (UDP mode), or per TCP write.
    pub per_datagram: usize,
    /// Add a report of another sensor and a message of another type to every batch
    /// (which the client must ignore).
    pub decoys: bool,
    /// After this many reports, cut the connection in the middle of a message.
    pub cut_after: Option<usize>,
}

/// Ids the fake server uses: deliberately not 0, so that a client that does not map
/// ids by name gets them wrong.
const SENDER_ID: i32 = 3;
const BUTTON_SENDER_ID: i32 = 1;
const POS_QUAT_ID: i32 = 7;
const VELOCITY_ID: i32 = 2;

fn descriptions(tracker: &str) -> Vec<u8> {
    [
        (BUTTON_SENDER_ID, SENDER_DESCRIPTION, "Button0"),
        (SENDER_ID, SENDER_DESCRIPTION, tracker),
        (VELOCITY_ID, TYPE_DESCRIPTION, "vrpn_Tracker Velocity"),
        (POS_QUAT_ID, TYPE_DESCRIPTION, wire::POS_QUAT_TYPE),
    ]
    .iter()
    .zip(0..)
    .flat_map(|(&(id, kind, name), seq)| {
        wire::encode_message(0.0, id, kind, seq, &description_payload(name))
    })
    .collect()
}

fn batches(script: &VrpnScript) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut seq = 10u32;
    for chunk in script.reports.chunks(script.per_datagram.max(1)) {
        let mut b = Vec::new();
        for (t, pq) in chunk {
            b.extend(wire::encode_message(
                *t,
                SENDER_ID,
                POS_QUAT_ID,
                seq,
                &pq.encode(),
            ));
            seq += 1;
        }
        if script.decoys {
            let (t, pq) = chunk[0];
            let other = PosQuat {
                sensor: pq.sensor + 1,
                ..pq
            };
            b.extend(wire::encode_message(
                t,
                SENDER_ID,
                POS_QUAT_ID,
                seq,
                &other.encode(),
            ));
            b.extend(wire::encode_message(
                t,
                SENDER_ID,
                VELOCITY_ID,
                seq + 1,
                &pq.encode(),
            ));
            seq += 2;
        }
        out.push(b);
    }
    out
}

fn cookie_exchange(s: &mut TcpStream) -> Result<(), String> {
    s.write_all(&cookie()).map_err(|e| e.to_string())?;
    let mut theirs = [0u8; COOKIE_SIZE];
    s.set_read_timeout(Some(Duration::from_secs(5)))
        .map_err(|e| e.to_string())?;
    s.read_exact(&mut theirs)
        .map_err(|e| format!("client cookie: {e}"))?;
    check_cookie(&theirs).map_err(|e| e.to_string())
}

/// Reads the client's TCP messages until its UDP description; returns the port.
fn read_udp_description(s: &mut TcpStream) -> Result<(String, u16), String> {
    let mut buf = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut chunk = [0u8; 4096];
    loop {
        for m in wire::messages(&buf) {
            let (h, p) = m.map_err(|e| e.to_string())?;
            if h.type_id != UDP_DESCRIPTION {
                continue;
            }
            let end = p.iter().position(|&b| b == 0).unwrap_or(p.len());
            return Ok((
                String::from_utf8_lossy(&p[..end]).into_owned(),
                h.sender as u16,
            ));
        }
        if Instant::now() > deadline {
            return Err("no UDP description from the client".into());
        }
        let n = s
            .read(&mut chunk)
            .map_err(|e| format!("reading client messages: {e}"))?;
        if n == 0 {
            return Err("client closed before its UDP description".into());
        }
        buf.extend_from_slice(&chunk[..n]);
    }
}

/// A fake VRPN server for one client connection in `mode`; returns its port (UDP
/// port in UDP mode, TCP port in TCP-only mode). The thread returns the number of
/// reports sent.
pub fn serve_vrpn(mode: Mode, script: VrpnScript) -> (u16, JoinHandle<Result<usize, String>>) {
    match mode {
        Mode::TcpOnly => {
            let listener = TcpListener::bind("127.0.0.1:0").expect("bind loopback");
            let port = listener.local_addr().expect("addr").port();
            let h = std::thread::spawn(move || {
                let mut s = accept_within(&listener, ACCEPT_TIMEOUT)?;
                cookie_exchange(&mut s)?;
                s.write_all(&descriptions(&script.tracker))
                    .map_err(|e| e.to_string())?;
                let mut writer = s.try_clone().map_err(|e| e.to_string())?;
                send_batches(
                    &script,
                    |b| writer.write_all(b).map_err(|e| e.to_string()),
                    &mut s,
                )
            });
            (port, h)
        }
        Mode::Udp => {
            let (port, h) = serve_vrpn_udp(script, Hostile::default());
            let h = std::thread::spawn(move || {
                h.join()
                    .map_err(|_| "panicked".to_string())?
                    .map(|r| r.sent)
            });
            (port, h)
        }
    }
}

/// Sensor 0's `Pos_Quat` reports of frames given as (time in seconds from the start,
/// rotation, translation), timed from 1e9 s as a tracker's clock is: what the fake VRPN
/// servers of a simulated recording send.
pub fn pos_quat_reports(
    frames: impl IntoIterator<Item = (f64, nalgebra::Matrix3<f64>, nalgebra::Vector3<f64>)>,
) -> Vec<(f64, PosQuat)> {
    frames
        .into_iter()
        .map(|(time, r, t)| {
            let q = nalgebra::UnitQuaternion::from_matrix(&r);
            (
                1.0e9 + time,
                PosQuat {
                    sensor: 0,
                    position: [t.x, t.y, t.z],
                    quaternion_xyzw: [q.i, q.j, q.k, q.w],
                },
            )
        })
        .collect()
}

/// A fake VRPN server (TCP only) on `listener` for one client, sending the script's
/// reports one message each at `rate_hz`, on a fixed schedule (report `i` at `i /
/// rate_hz` seconds after the handshake, not after the previous send), as a tracker
/// does: the rate a live run sees is the rate asked for, whatever a send costs. For
/// benchmarks of the live path at a tracker's rate (`serve_vrpn` sends as fast as the
/// client reads). The thread returns the number of reports sent.
pub fn serve_vrpn_paced(
    listener: TcpListener,
    script: VrpnScript,
    rate_hz: f64,
) -> JoinHandle<Result<usize, String>> {
    std::thread::spawn(move || {
        let mut s = accept_within(&listener, ACCEPT_TIMEOUT)?;
        let _ = s.set_nodelay(true);
        cookie_exchange(&mut s)?;
        s.write_all(&descriptions(&script.tracker))
            .map_err(|e| e.to_string())?;
        let start = Instant::now();
        let period = 1.0 / rate_hz.max(1e-3);
        let mut sent = 0;
        for (seq, (t, pq)) in (10u32..).zip(&script.reports) {
            let due = start + Duration::from_secs_f64(sent as f64 * period);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            let m = wire::encode_message(*t, SENDER_ID, POS_QUAT_ID, seq, &pq.encode());
            if s.write_all(&m).is_err() {
                // The client has gone (its run ended): what was sent is the answer.
                return Ok(sent);
            }
            sent += 1;
        }
        let _ = close(s);
        Ok(sent)
    })
}

/// What a fake VRPN server in UDP mode does besides serving its script.
#[derive(Clone, Debug, Default)]
pub struct Hostile {
    /// A forger on this address (e.g. `127.0.0.2`) sends well-formed Pos_Quat reports
    /// of the tool (the server's ids, sensor 0, the script's times, the position 1000
    /// units off in x) to the client's UDP port: `forged_before` datagrams before the
    /// server's first report, then one after each of the server's datagrams.
    pub forge_from: Option<std::net::IpAddr>,
    /// Forged datagrams sent before the server's first report.
    pub forged_before: usize,
    /// Send the script's second report over TCP before its first goes over UDP (the
    /// others follow over UDP): a report newer than the one after it, as a real
    /// server's first report after a connect can be.
    pub tcp_report_first: bool,
}

/// What [`serve_vrpn_udp`]'s thread returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HostileReport {
    /// The server's reports sent (over UDP and TCP).
    pub sent: usize,
    /// Forged datagrams sent.
    pub forged: usize,
}

/// A fake VRPN server in UDP mode for one client, with the [`Hostile`] extras; returns
/// its UDP port.
pub fn serve_vrpn_udp(
    script: VrpnScript,
    hostile: Hostile,
) -> (u16, JoinHandle<Result<HostileReport, String>>) {
    let udp = UdpSocket::bind("127.0.0.1:0").expect("bind loopback");
    let port = udp.local_addr().expect("addr").port();
    let h = std::thread::spawn(move || {
        udp.set_read_timeout(Some(ACCEPT_TIMEOUT))
            .map_err(|e| e.to_string())?;
        let mut req = [0u8; 256];
        let n = udp
            .recv(&mut req)
            .map_err(|e| format!("no connect-back request: {e}"))?;
        let text = &req[..n];
        if text.last() != Some(&0) {
            return Err(format!(
                "connect-back request {text:?} is not NUL-terminated"
            ));
        }
        let text = std::str::from_utf8(&text[..n - 1]).map_err(|e| e.to_string())?;
        let (ip, tcp_port) = text
            .split_once(' ')
            .ok_or_else(|| format!("bad request {text:?}"))?;
        let tcp_port: u16 = tcp_port
            .parse()
            .map_err(|_| format!("bad port in {text:?}"))?;
        if ip != "127.0.0.1" {
            return Err(format!("request names {ip}, expected the loopback address"));
        }
        let mut s = TcpStream::connect((ip, tcp_port)).map_err(|e| format!("connect back: {e}"))?;
        cookie_exchange(&mut s)?;
        s.write_all(&descriptions(&script.tracker))
            .map_err(|e| e.to_string())?;
        let (uip, uport) = read_udp_description(&mut s)?;
        let out = UdpSocket::bind("127.0.0.1:0").map_err(|e| e.to_string())?;
        out.connect((uip.as_str(), uport))
            .map_err(|e| format!("UDP to {uip}:{uport}: {e}"))?;
        let forger = match hostile.forge_from {
            Some(from) => {
                let f = UdpSocket::bind((from, 0)).map_err(|e| format!("bind {from}: {e}"))?;
                f.connect((uip.as_str(), uport))
                    .map_err(|e| format!("forger UDP to {uip}:{uport}: {e}"))?;
                Some(f)
            }
            None => None,
        };
        let forged_reports: Vec<Vec<u8>> = script
            .reports
            .iter()
            .map(|(t, pq)| {
                let mut moved = *pq;
                moved.position[0] += 1000.0;
                moved.sensor = 0;
                wire::encode_message(*t, SENDER_ID, POS_QUAT_ID, 0, &moved.encode())
            })
            .collect();
        let mut forged = 0usize;
        let forge = |forged: &mut usize| -> Result<(), String> {
            if let (Some(f), false) = (&forger, forged_reports.is_empty()) {
                let m = &forged_reports[*forged % forged_reports.len()];
                f.send(m).map_err(|e| format!("forger: {e}"))?;
                *forged += 1;
            }
            Ok(())
        };
        for _ in 0..hostile.forged_before {
            forge(&mut forged)?;
        }
        let mut script = script;
        let mut sent = 0;
        if hostile.tcp_report_first && script.reports.len() >= 2 {
            let (t, pq) = script.reports.remove(1);
            s.write_all(&wire::encode_message(
                t,
                SENDER_ID,
                POS_QUAT_ID,
                1,
                &pq.encode(),
            ))
            .map_err(|e| e.to_string())?;
            sent += 1;
            // The TCP report is read before the UDP ones that follow.
            std::thread::sleep(Duration::from_millis(50));
        }
        sent += send_batches(
            &script,
            |b| {
                out.send(b).map_err(|e| e.to_string())?;
                forge(&mut forged)
            },
            &mut s,
        )?;
        Ok(HostileReport { sent, forged })
    });
    (port, h)
}

fn send_batches(
    script: &VrpnScript,
    mut send: impl FnMut(&[u8]) -> Result<(), String>,
    tcp: &mut TcpStream,
) -> Result<usize, String> {
    let mut sent = 0;
    for b in batches(script) {
        let in_batch = script.per_datagram.max(1).min(script.reports.len() - sent);
        if let Some(cut) = script.cut_after {
            if sent + in_batch > cut {
                // Whole messages up to the cut, then half a message, then close.
                let whole = cut - sent;
                let msg_len = wire::MESSAGE_HEADER_SIZE + wire::POS_QUAT_SIZE;
                tcp.write_all(&b[..whole * msg_len + msg_len / 2])
                    .map_err(|e| e.to_string())?;
                sent += whole;
                let _ = close(tcp.try_clone().map_err(|e| e.to_string())?);
                return Ok(sent);
            }
        }
        send(&b)?;
        sent += in_batch;
        std::thread::sleep(Duration::from_micros(300));
    }
    std::thread::sleep(Duration::from_millis(100));
    let _ = close(tcp.try_clone().map_err(|e| e.to_string())?);
    Ok(sent)
}

/// Poses pivoting about `pivot` with the tool tip at `tip`: a deterministic sweep of
/// tilts (up to about 35 deg) and spins, as a user pivoting the tool would make.
pub fn pivoting_poses(n: usize, tip: [f64; 3], pivot: [f64; 3]) -> Vec<Pose<Tool, Tracker>> {
    use nalgebra::{UnitQuaternion, Vector3};
    (0..n)
        .map(|i| {
            let s = i as f64 / n.max(1) as f64;
            let azimuth = 2.0 * std::f64::consts::PI * 7.0 * s;
            let tilt =
                (35f64).to_radians() * (0.3 + 0.7 * (3.0 * std::f64::consts::PI * s).sin().abs());
            let spin = 2.0 * std::f64::consts::PI * 3.0 * s;
            let axis = Vector3::new(azimuth.cos(), azimuth.sin(), 0.0);
            let q = UnitQuaternion::from_scaled_axis(axis * tilt)
                * UnitQuaternion::from_scaled_axis(Vector3::z() * spin);
            let r = q.to_rotation_matrix();
            let t = Vector3::from(pivot) - r * Vector3::from(tip);
            Pose::from_rotation(&r, t).expect("finite")
        })
        .collect()
}

/// A protocol's fake server, for tests written once for every protocol.
pub trait FakeServer: Protocol {
    /// What the server is told to send.
    type Script;
    /// What the server's thread returns once it has served the script.
    type Report;

    /// A script that sends `poses` of one tool (time in seconds, pose), in order,
    /// then closes the connection.
    fn poses_script(poses: &[(f64, Pose<Tool, Tracker>)]) -> Self::Script;

    /// Serves `script` to one client on an ephemeral loopback port; returns a source
    /// string for the server (naming the tool of [`FakeServer::poses_script`]) and the
    /// server's thread.
    fn serve(script: Self::Script) -> (String, JoinHandle<Result<Self::Report, String>>);
}

/// TRANSFORM messages of device `Stylus`; the report is the bytes the client sent.
impl FakeServer for IgtlClient {
    type Script = Vec<Vec<Step>>;
    type Report = Vec<Vec<u8>>;

    fn poses_script(poses: &[(f64, Pose<Tool, Tracker>)]) -> Self::Script {
        let bytes = poses
            .iter()
            .flat_map(|(t, p)| {
                let content = transform_content(&twelve_from_pose(p));
                encode_message(1, "TRANSFORM", "Stylus", *t, &content, &[])
            })
            .collect();
        vec![vec![Step::Write(bytes)]]
    }

    fn serve(script: Self::Script) -> (String, JoinHandle<Result<Self::Report, String>>) {
        let (port, thread) = serve_tcp_scripts(script);
        (format!("igtl://127.0.0.1:{port}/Stylus"), thread)
    }
}

/// Pos_Quat reports of `Tracker0` sensor 0 with decoys, over UDP or TCP only; the
/// report is the number of reports sent.
impl FakeServer for VrpnClient {
    type Script = (Mode, VrpnScript);
    type Report = usize;

    fn poses_script(poses: &[(f64, Pose<Tool, Tracker>)]) -> Self::Script {
        let reports = poses
            .iter()
            .map(|(t, p)| (*t, PosQuat::from_pose(0, p)))
            .collect();
        let script = VrpnScript {
            tracker: "Tracker0".into(),
            reports,
            per_datagram: 4,
            decoys: true,
            cut_after: None,
        };
        (Mode::Udp, script)
    }

    fn serve((mode, script): Self::Script) -> (String, JoinHandle<Result<usize, String>>) {
        let scheme = match mode {
            Mode::Udp => "vrpn",
            Mode::TcpOnly => "vrpn+tcp",
        };
        let tracker = script.tracker.clone();
        let (port, thread) = serve_vrpn(mode, script);
        (format!("{scheme}://{tracker}@127.0.0.1:{port}"), thread)
    }
}
