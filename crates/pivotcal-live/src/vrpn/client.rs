//! The VRPN client: cookie handshake, id registration, Pos_Quat reports, in TCP-only
//! or the default UDP mode.
//!
//! In UDP mode (VRPN's default) the client listens on a TCP port and sends the server
//! a UDP datagram `"<ip> <port>\0"` on its port; the server connects back, the
//! cookies are exchanged over that TCP connection, and the client announces its own
//! UDP port in a UDP_DESCRIPTION message. Reports then arrive as UDP datagrams holding
//! several messages each. In TCP-only mode (`vrpn+tcp://`) the client connects to the
//! server's TCP port and everything flows over it.
//!
//! Only the server's datagrams are read: one from any other address (the server's is
//! the one asked to connect back, and the TCP peer's) is dropped and reported
//! ([`DropReason::ForeignDatagram`]), so nobody else who reaches the UDP port can
//! steer the poses. The tool's reports are delivered in time order: one older than
//! the report delivered before it on the connection (the first report after a connect
//! can come over TCP ahead of an older one still on its way over UDP) is dropped and
//! reported ([`DropReason::OutOfOrder`]), not reordered, so a pose is never held back
//! waiting for an older one. A new connection starts the order afresh. A report
//! without a timestamp (zero) takes its time of arrival and is not compared with the
//! server's times.

use super::source::{label, VrpnSource};
use super::wire::{
    self, check_cookie, cookie, decode_description, MessageHeader, PosQuat, WireError, COOKIE_SIZE,
    POS_QUAT_TYPE, SENDER_DESCRIPTION, TYPE_DESCRIPTION, UDP_DESCRIPTION,
};
use crate::event::{unix_now, DropReason};
use crate::net::{self, ConnectError, Fill, ReadBuffer, ReadTimeout, CHUNK_SIZE};
use crate::protocol::{EventSink, Protocol};
use crate::url::{SourceError, SourceUrl};
use pivotcal_core::{Pose, SkipReason};
use std::collections::{HashMap, HashSet};
use std::io::{self, ErrorKind, Write};
use std::net::{IpAddr, Shutdown, SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::time::{Duration, Instant};

/// Which transport carries the reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Reports over UDP, set up by the connect-back handshake (VRPN's default).
    Udp,
    /// Everything over one TCP connection.
    TcpOnly,
}

/// Why a VRPN connection failed or ended.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VrpnError {
    /// No TCP connection to the server.
    #[error(transparent)]
    Connect(#[from] ConnectError),
    /// The connection was made, but the handshake on it failed.
    #[error("the VRPN handshake with {server} failed: {error}")]
    Handshake {
        /// The server's address.
        server: SocketAddr,
        /// The socket's error.
        error: io::Error,
    },
    /// The server did not connect back in UDP mode.
    #[error("the VRPN server at {server} did not connect back within {seconds:.1} s (is it running, and is UDP port {} reachable? vrpn+tcp:// connects over TCP only)", server.port())]
    NoConnectBack {
        /// The server's address.
        server: SocketAddr,
        /// The time allowed.
        seconds: f64,
    },
    /// The server sent no cookie in time.
    #[error("the VRPN server at {server} sent no cookie within {seconds:.1} s")]
    NoCookie {
        /// The server's address.
        server: SocketAddr,
        /// The time allowed.
        seconds: f64,
    },
    /// Not VRPN, or corrupt.
    #[error(transparent)]
    Wire(#[from] WireError),
    /// The peer closed the connection.
    #[error("the server closed the connection")]
    Closed,
    /// The peer closed the connection in the middle of a message.
    #[error("the connection closed in the middle of a message ({got} bytes of it received); that message is lost, all before it were kept")]
    Truncated {
        /// Bytes of the message received.
        got: usize,
    },
    /// A socket error while reading.
    #[error("network error: {0}")]
    Io(#[from] io::Error),
}

/// How long the TCP read of a UDP-mode poll waits (descriptions only; the rest of the
/// wait goes to the UDP socket, where the reports arrive).
const TCP_WAIT_IN_UDP_MODE: Duration = Duration::from_millis(5);

/// One connection to a VRPN server, reading one tracker's sensors (each a tool).
pub struct VrpnClient {
    tcp: TcpStream,
    udp: Option<UdpSocket>,
    /// The server's addresses: the one asked to connect back, and the TCP peer's.
    /// UDP datagrams from any other are dropped.
    server_ips: [IpAddr; 2],
    peer: String,
    buffer: ReadBuffer,
    datagram: Box<[u8]>,
    decoder: Decoder,
    tcp_wait: ReadTimeout,
    udp_wait: ReadTimeout,
}

/// Most ids of senders and types remembered by name, and most (sender, sensor) pairs
/// named in notices: a server describes a handful, and a hostile one that describes
/// millions must not grow memory. The tracker's and Pos_Quat's ids are always kept.
const MAX_NAMED: usize = 256;

/// What the server's ids mean, and which reports are the tool's.
struct Decoder {
    tracker: String,
    /// The tools' sensors, their device names and the server's timestamp of each one's
    /// last report delivered on this connection.
    sensors: Vec<(i32, String, Option<f64>)>,
    /// The first sensor's device name, for notices.
    label: String,
    senders: HashMap<i32, String>,
    types: HashMap<i32, String>,
    /// (sender id, sensor) already named in a notice; no sensor for undecodable reports.
    told: HashSet<(i32, Option<i32>)>,
}

/// Remembers `id` as `name` when it is a name the client needs, an id already known,
/// or there is room.
fn remember(map: &mut HashMap<i32, String>, id: i32, name: String, needed: bool) {
    if needed || map.contains_key(&id) || map.len() < MAX_NAMED {
        map.insert(id, name);
    }
}

/// Whether to name `key` in a notice: the first time it is seen, while there is room
/// in `told`; one last notice says that no more are named.
fn tell(
    told: &mut HashSet<(i32, Option<i32>)>,
    key: (i32, Option<i32>),
    using: &str,
    sink: &mut EventSink,
) -> bool {
    if told.len() > MAX_NAMED || told.contains(&key) {
        return false;
    }
    if told.len() == MAX_NAMED {
        told.insert((i32::MIN, Some(i32::MIN)));
        sink.notice(format!(
            "more than {MAX_NAMED} other senders or sensors; no more are named (using {using:?})"
        ));
        return false;
    }
    told.insert(key)
}

impl Decoder {
    fn handle(&mut self, h: MessageHeader, payload: &[u8], sink: &mut EventSink) {
        match h.type_id {
            SENDER_DESCRIPTION => {
                if let Ok(name) = decode_description(payload) {
                    let needed = name == self.tracker;
                    remember(&mut self.senders, h.sender, name, needed);
                }
            }
            TYPE_DESCRIPTION => {
                if let Ok(name) = decode_description(payload) {
                    let needed = name == POS_QUAT_TYPE;
                    remember(&mut self.types, h.sender, name, needed);
                }
            }
            t if t < 0 => {}
            t => {
                if self.types.get(&t).map(String::as_str) != Some(POS_QUAT_TYPE) {
                    return;
                }
                let sender = self.senders.get(&h.sender).map(String::as_str);
                let pq = match PosQuat::decode(payload) {
                    Ok(pq) => pq,
                    Err(e) => {
                        if tell(&mut self.told, (h.sender, None), &self.label, sink) {
                            sink.notice(format!(
                                "cannot decode a report of {:?}: {e}",
                                sender_name(sender, h.sender)
                            ));
                        }
                        return;
                    }
                };
                let tool = self.sensors.iter().position(|s| s.0 == pq.sensor);
                let Some(k) = tool.filter(|_| sender == Some(self.tracker.as_str())) else {
                    if tell(
                        &mut self.told,
                        (h.sender, Some(pq.sensor)),
                        &self.label,
                        sink,
                    ) {
                        let other = label(&sender_name(sender, h.sender), pq.sensor);
                        sink.notice(format!(
                            "also receiving {other:?}, ignored (using {:?})",
                            self.label
                        ));
                    }
                    return;
                };
                let [x, y, z, w] = pq.quaternion_xyzw;
                let pose = Pose::from_quaternion(pq.position, [w, x, y, z]).map_err(|e| {
                    SkipReason::InvalidPose {
                        tool: None,
                        problem: e.summary(),
                    }
                });
                let received = unix_now();
                let time = if h.seconds == 0 && h.microseconds == 0 {
                    // No timestamp: the time of arrival, not compared with the server's.
                    received
                } else {
                    let time = h.time_seconds();
                    let last_time = &mut self.sensors[k].2;
                    if let Some(last) = last_time.filter(|&last| time < last) {
                        sink.dropped(DropReason::OutOfOrder {
                            behind_seconds: last - time,
                        });
                        return;
                    }
                    *last_time = Some(time);
                    time
                };
                sink.pose(&self.sensors[k].1, time, received, pose);
            }
        }
    }
}

fn sender_name(name: Option<&str>, id: i32) -> String {
    name.map_or_else(|| format!("sender #{id}"), str::to_string)
}

/// The UDP connect-back handshake: asks the server (by UDP) to connect to a TCP port
/// of ours, and waits for it within `timeout`.
fn connect_back(
    server: SocketAddr,
    timeout: Duration,
) -> Result<(TcpStream, UdpSocket), VrpnError> {
    let setup = |error| VrpnError::Handshake { server, error };
    // The interface that reaches the server is the one to be called back on.
    let probe = UdpSocket::bind((
        if server.ip().is_loopback() {
            "127.0.0.1"
        } else {
            "0.0.0.0"
        },
        0,
    ))
    .map_err(setup)?;
    probe.connect(server).map_err(setup)?;
    let ip: IpAddr = probe.local_addr().map_err(setup)?.ip();
    let listener = TcpListener::bind((ip, 0)).map_err(setup)?;
    listener.set_nonblocking(true).map_err(setup)?;
    let port = listener.local_addr().map_err(setup)?.port();
    let mut request = format!("{ip} {port}").into_bytes();
    request.push(0);
    let start = Instant::now();
    let mut last_sent: Option<Instant> = None;
    loop {
        if last_sent.is_none_or(|t| t.elapsed() >= Duration::from_millis(500)) {
            // A refused datagram (no server yet) is not fatal: keep asking.
            let _ = probe.send(&request);
            last_sent = Some(Instant::now());
        }
        match listener.accept() {
            Ok((stream, _)) => {
                stream.set_nonblocking(false).map_err(setup)?;
                stream.set_nodelay(true).map_err(setup)?;
                stream
                    .set_write_timeout(Some(Duration::from_secs(2)))
                    .map_err(setup)?;
                let udp = UdpSocket::bind((ip, 0)).map_err(setup)?;
                return Ok((stream, udp));
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {}
            Err(e) => return Err(setup(e)),
        }
        if start.elapsed() > timeout {
            return Err(VrpnError::NoConnectBack {
                server,
                seconds: timeout.as_secs_f64(),
            });
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Exchanges cookies on `tcp` before `deadline`; bytes the server sent after its
/// cookie stay in `buffer`.
fn exchange_cookies(
    tcp: &mut TcpStream,
    buffer: &mut ReadBuffer,
    server: SocketAddr,
    timeout: Duration,
    deadline: Instant,
) -> Result<(), VrpnError> {
    let setup = |error| VrpnError::Handshake { server, error };
    tcp.write_all(&cookie()).map_err(setup)?;
    tcp.set_read_timeout(Some(Duration::from_millis(20)))
        .map_err(setup)?;
    while buffer.pending().len() < COOKIE_SIZE {
        match buffer.fill(tcp, 0).map_err(setup)? {
            Fill::Read(_) => {}
            Fill::Idle if Instant::now() > deadline => {
                return Err(VrpnError::NoCookie {
                    server,
                    seconds: timeout.as_secs_f64(),
                })
            }
            Fill::Idle => {}
            Fill::Eof => return Err(VrpnError::Closed),
        }
    }
    check_cookie(&buffer.pending()[..COOKIE_SIZE])?;
    buffer.consume(COOKIE_SIZE);
    Ok(())
}

impl VrpnClient {
    /// Frames and handles the whole messages received on TCP so far.
    fn frame_tcp(&mut self, sink: &mut EventSink) -> Result<(), VrpnError> {
        let mut messages = wire::stream_messages(self.buffer.pending());
        for m in &mut messages {
            let (h, p) = m?;
            self.decoder.handle(h, p, sink);
        }
        let used = messages.used();
        self.buffer.consume(used);
        Ok(())
    }

    fn poll_tcp(&mut self, sink: &mut EventSink) -> Result<(), VrpnError> {
        loop {
            self.frame_tcp(sink)?;
            match self.buffer.fill(&mut self.tcp, 0)? {
                // A full chunk: more may be waiting.
                Fill::Read(n) if n == CHUNK_SIZE => {}
                Fill::Read(_) => return self.frame_tcp(sink),
                Fill::Idle => return Ok(()),
                Fill::Eof => {
                    let got = self.buffer.pending().len();
                    return Err(if got == 0 {
                        VrpnError::Closed
                    } else {
                        VrpnError::Truncated { got }
                    });
                }
            }
        }
    }

    /// Waits for the first datagram, then drains what else is queued without waiting.
    fn poll_udp(&mut self, udp: &UdpSocket, sink: &mut EventSink) -> Result<(), VrpnError> {
        udp.set_nonblocking(false)?;
        for _ in 0..4096 {
            match udp.recv_from(&mut self.datagram) {
                Ok((_, from)) if !self.server_ips.contains(&from.ip()) => {
                    sink.dropped(DropReason::ForeignDatagram {
                        from: from.ip(),
                        server: self.server_ips[1],
                    });
                    udp.set_nonblocking(true)?;
                }
                Ok((n, _)) => {
                    for m in wire::messages(&self.datagram[..n]) {
                        match m {
                            Ok((h, p)) => self.decoder.handle(h, p, sink),
                            // A bad datagram is dropped alone: UDP has no stream to lose
                            // step with.
                            Err(e) => sink.notice(format!(
                                "dropped the rest of a UDP datagram of {n} bytes: {e}"
                            )),
                        }
                    }
                    udp.set_nonblocking(true)?;
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => break,
                // ECONNREFUSED (an ICMP answer to an earlier datagram) or EINTR: go on.
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::Interrupted | ErrorKind::ConnectionRefused
                    ) => {}
                Err(e) => return Err(e.into()),
            }
        }
        Ok(())
    }
}

impl Protocol for VrpnClient {
    const NAME: &'static str = "VRPN";
    const SCHEMES: &'static [&'static str] = &["vrpn", "vrpn+tcp"];
    const SYNTAX: &'static str =
        "vrpn://TRACKER@HOST[:PORT][?sensor=N[,N]] (vrpn+tcp:// for TCP only)";
    const EXAMPLES: &'static [&'static str] = &[
        "vrpn://Tracker0@localhost?sensor=1",
        "vrpn+tcp://Tracker0@host:3883",
    ];
    const SERVER_HINT: &'static str =
        "is the VRPN server (vrpn_server, or the streaming of OptiTrack Motive or Vicon) running, on that port?";
    type Source = VrpnSource;
    type Error = VrpnError;

    fn address(source: &VrpnSource) -> String {
        crate::url::host_port(source.host(), source.port())
    }

    fn parse(url: &mut SourceUrl<'_>) -> Result<VrpnSource, SourceError> {
        VrpnSource::parse(url)
    }

    fn tool(source: &VrpnSource) -> Option<&str> {
        Some(source.label())
    }

    fn tools(source: &VrpnSource) -> Vec<String> {
        source.labels().to_vec()
    }

    /// Connects (UDP mode: asks the server to connect back) within `timeout`, exchanges
    /// cookies, and announces the tracker and Pos_Quat names, as `vrpn_Tracker_Remote`
    /// does.
    fn connect(source: &VrpnSource, timeout: Duration) -> Result<Self, VrpnError> {
        let (host, port) = (source.host(), source.port());
        let deadline = Instant::now() + timeout;
        // The connect-back request names an IPv4 address, so both modes use IPv4.
        let addrs = net::resolve(Self::NAME, host, port, true)?;
        let (mut tcp, server, udp) = match source.mode() {
            Mode::TcpOnly => {
                let (tcp, server) = net::connect_tcp(Self::NAME, host, port, &addrs, timeout)?;
                (tcp, server, None)
            }
            Mode::Udp => {
                let (tcp, udp) = connect_back(addrs[0], timeout)?;
                (tcp, addrs[0], Some(udp))
            }
        };
        let mut buffer = ReadBuffer::new();
        exchange_cookies(&mut tcp, &mut buffer, server, timeout, deadline)?;
        let setup = |error| VrpnError::Handshake { server, error };
        let now = unix_now();
        let mut hello = Vec::new();
        if let Some(u) = &udp {
            let local = u.local_addr().map_err(setup)?;
            let mut ip = local.ip().to_string().into_bytes();
            ip.push(0);
            hello.extend(wire::encode_message(
                now,
                local.port() as i32,
                UDP_DESCRIPTION,
                0,
                &ip,
            ));
        }
        for (kind, name) in [
            (SENDER_DESCRIPTION, source.tracker()),
            (TYPE_DESCRIPTION, POS_QUAT_TYPE),
        ] {
            hello.extend(wire::encode_message(
                now,
                0,
                kind,
                0,
                &wire::description_payload(name),
            ));
        }
        tcp.write_all(&hello).map_err(setup)?;
        let peer_ip = tcp.peer_addr().map_err(setup)?.ip();
        let transport = match source.mode() {
            Mode::Udp => "UDP",
            Mode::TcpOnly => "TCP only",
        };
        Ok(VrpnClient {
            tcp,
            udp,
            server_ips: [server.ip(), peer_ip],
            peer: format!("VRPN server {server} ({transport})"),
            buffer,
            datagram: vec![0u8; 65_536].into_boxed_slice(),
            decoder: Decoder {
                tracker: source.tracker().to_string(),
                sensors: source
                    .sensors()
                    .iter()
                    .zip(source.labels())
                    .map(|(&s, l)| (s, l.clone(), None))
                    .collect(),
                label: source.label().to_string(),
                senders: HashMap::new(),
                types: HashMap::new(),
                told: HashSet::new(),
            },
            tcp_wait: ReadTimeout::default(),
            udp_wait: ReadTimeout::default(),
        })
    }

    fn poll(&mut self, wait: Duration, sink: &mut EventSink) -> Result<(), VrpnError> {
        let tcp_wait = match self.udp {
            Some(_) => wait.min(TCP_WAIT_IN_UDP_MODE),
            None => wait,
        };
        let tcp = &self.tcp;
        self.tcp_wait.apply(tcp_wait, |t| tcp.set_read_timeout(t))?;
        // TCP: descriptions always, reports too in TCP-only mode.
        let tcp = self.poll_tcp(sink);
        // Reports already queued on UDP are delivered even when TCP just closed.
        if let Some(udp) = self.udp.take() {
            let result = self
                .udp_wait
                .apply(wait.saturating_sub(tcp_wait), |t| udp.set_read_timeout(t))
                .map_err(VrpnError::from)
                .and_then(|()| self.poll_udp(&udp, sink));
            self.udp = Some(udp);
            result?;
        }
        tcp
    }

    fn close(&mut self) {
        let _ = self.tcp.shutdown(Shutdown::Both);
    }

    fn peer(&self) -> &str {
        &self.peer
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::event::LiveEvent;
    use crate::protocol::SourceSpec;

    fn decoder() -> Decoder {
        Decoder {
            tracker: "Tracker0".into(),
            sensors: vec![(0, label("Tracker0", 0), None)],
            label: label("Tracker0", 0),
            senders: HashMap::new(),
            types: HashMap::new(),
            told: HashSet::new(),
        }
    }

    fn header(sender: i32, type_id: i32, time: f64) -> MessageHeader {
        let m = wire::encode_message(time, sender, type_id, 0, &[]);
        MessageHeader::decode(m[..24].try_into().unwrap()).unwrap()
    }

    #[test]
    fn a_million_sender_names_and_sensors_stay_bounded_and_the_tool_still_reads() {
        let spec: SourceSpec = "vrpn://Tracker0@localhost".parse().unwrap();
        let mut sink = EventSink::new(&spec);
        let mut d = decoder();
        for id in 0..1_000_000 {
            let name = wire::description_payload(&format!("Sender{id}"));
            d.handle(header(id, SENDER_DESCRIPTION, 0.0), &name, &mut sink);
        }
        // Described last, after the flood: still known.
        let tracker = wire::description_payload("Tracker0");
        d.handle(
            header(2_000_000, SENDER_DESCRIPTION, 0.0),
            &tracker,
            &mut sink,
        );
        let pos_quat = wire::description_payload(POS_QUAT_TYPE);
        d.handle(header(77, TYPE_DESCRIPTION, 0.0), &pos_quat, &mut sink);
        assert!(d.senders.len() <= MAX_NAMED + 1, "{}", d.senders.len());
        // Reports of a million other sensors: a bounded number of notices.
        let pose = Pose::from_quaternion([1.0, 2.0, 3.0], [1.0, 0.0, 0.0, 0.0]).unwrap();
        for sensor in 1..1_000_000 {
            let pq = PosQuat::from_pose(sensor, &pose).encode();
            d.handle(header(2_000_000, 77, 5.0), &pq, &mut sink);
        }
        let pq = PosQuat::from_pose(0, &pose).encode();
        d.handle(header(2_000_000, 77, 5.0), &pq, &mut sink);
        assert!(d.told.len() <= MAX_NAMED + 1, "{}", d.told.len());
        let mut notices = 0;
        let mut poses = Vec::new();
        while let Some(e) = sink.pop() {
            match e {
                LiveEvent::Notice(_) => notices += 1,
                LiveEvent::Pose(p) => poses.push(p),
                other => panic!("{other:?}"),
            }
        }
        assert_eq!(notices, MAX_NAMED + 1);
        assert_eq!(poses.len(), 1);
        assert_eq!(poses[0].pose.translation().x, 1.0);
        assert_eq!(poses[0].time, 5.0);
    }

    #[test]
    fn a_report_older_than_the_last_is_dropped_and_equal_times_pass() {
        let spec: SourceSpec = "vrpn://Tracker0@localhost".parse().unwrap();
        let mut sink = EventSink::new(&spec);
        let mut d = decoder();
        d.handle(
            header(3, SENDER_DESCRIPTION, 0.0),
            &wire::description_payload("Tracker0"),
            &mut sink,
        );
        d.handle(
            header(7, TYPE_DESCRIPTION, 0.0),
            &wire::description_payload(POS_QUAT_TYPE),
            &mut sink,
        );
        let pose = Pose::from_quaternion([1.0, 2.0, 3.0], [1.0, 0.0, 0.0, 0.0]).unwrap();
        let pq = PosQuat::from_pose(0, &pose).encode();
        for t in [10.005, 10.0, 10.005, 10.01] {
            d.handle(header(3, 7, t), &pq, &mut sink);
        }
        let mut got = Vec::new();
        while let Some(e) = sink.pop() {
            got.push(match e {
                LiveEvent::Pose(p) => format!("pose {}", p.time),
                LiveEvent::Dropped(DropReason::OutOfOrder { behind_seconds }) => {
                    format!("dropped {:.4}", behind_seconds)
                }
                other => panic!("{other:?}"),
            });
        }
        assert_eq!(
            got,
            ["pose 10.005", "dropped 0.0050", "pose 10.005", "pose 10.01"]
        );
        // A report without a timestamp takes its arrival time, and the server's
        // times after it are compared with the server's before it, not with that.
        for t in [0.0, 10.02] {
            d.handle(header(3, 7, t), &pq, &mut sink);
        }
        let times: Vec<f64> = std::iter::from_fn(|| sink.pop())
            .map(|e| match e {
                LiveEvent::Pose(p) => p.time,
                other => panic!("{other:?}"),
            })
            .collect();
        assert!(
            times.len() == 2 && times[0] > 1e9 && times[1] == 10.02,
            "{times:?}"
        );
    }
}
