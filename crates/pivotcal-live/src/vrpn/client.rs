//! The VRPN client: cookie handshake, id registration, Pos_Quat reports, in TCP-only
//! or the default UDP mode.
//!
//! In UDP mode (VRPN's default) the client listens on a TCP port and sends the server
//! a UDP datagram `"<ip> <port>\0"` on its port; the server connects back, the
//! cookies are exchanged over that TCP connection, and the client announces its own
//! UDP port in a UDP_DESCRIPTION message. Reports then arrive as UDP datagrams holding
//! several messages each. In TCP-only mode (`vrpn+tcp://`) the client connects to the
//! server's TCP port and everything flows over it.

use super::wire::{
    self, check_cookie, cookie, decode_description, MessageHeader, PosQuat, WireError, COOKIE_SIZE,
    DISCONNECT_MESSAGE, POS_QUAT_TYPE, SENDER_DESCRIPTION, TYPE_DESCRIPTION, UDP_DESCRIPTION,
};
use crate::event::{unix_now, LiveEvent};
use crate::select::Selector;
use pivotcal_core::{Pose, SkipReason};
use std::collections::{BTreeSet, HashMap, VecDeque};
use std::io::{self, ErrorKind, Read, Write};
use std::net::{IpAddr, Shutdown, SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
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
pub enum VrpnError {
    /// Network error.
    #[error("network error: {0}")]
    Io(#[from] io::Error),
    /// Not VRPN, or corrupt.
    #[error("{0}")]
    Wire(#[from] WireError),
    /// The server did not connect back in UDP mode.
    #[error("the VRPN server at {0} did not connect back within {1:.1} s (is it running, and is UDP port {2} reachable? try vrpn+tcp:// for a TCP-only connection)")]
    NoConnectBack(String, f64, u16),
    /// The peer closed the connection.
    #[error("the server closed the connection")]
    Closed,
    /// The peer closed the connection in the middle of a message.
    #[error("the connection closed in the middle of a message ({0} bytes of it received); that message is lost, all before it were kept")]
    Truncated(usize),
}

/// One connection to a VRPN server, reading one tracker's sensor.
pub struct VrpnClient {
    tcp: TcpStream,
    udp: Option<UdpSocket>,
    peer: String,
    tracker: String,
    sensor: i32,
    label: String,
    senders: HashMap<i32, String>,
    types: HashMap<i32, String>,
    buf: Vec<u8>,
    chunk: Box<[u8]>,
    datagram: Box<[u8]>,
    told: BTreeSet<String>,
}

fn read_exact_within(
    s: &mut TcpStream,
    buf: &mut [u8],
    deadline: Instant,
) -> Result<(), VrpnError> {
    let mut at = 0;
    while at < buf.len() {
        match s.read(&mut buf[at..]) {
            Ok(0) => return Err(VrpnError::Closed),
            Ok(n) => at += n,
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) =>
            {
                if Instant::now() > deadline {
                    return Err(VrpnError::Io(io::Error::new(
                        ErrorKind::TimedOut,
                        "no VRPN cookie from the server",
                    )));
                }
            }
            Err(e) => return Err(e.into()),
        }
    }
    Ok(())
}

impl VrpnClient {
    /// Connects to the VRPN server at `host:port` and reads sensor `sensor` of tracker
    /// `tracker` (e.g. `Tracker0`).
    pub fn connect(
        host: &str,
        port: u16,
        tracker: &str,
        sensor: i32,
        mode: Mode,
        timeout: Duration,
    ) -> Result<Self, VrpnError> {
        let server = (host, port)
            .to_socket_addrs()?
            .find(|a| a.is_ipv4())
            .ok_or_else(|| {
                io::Error::new(ErrorKind::NotFound, format!("{host} has no IPv4 address"))
            })?;
        let deadline = Instant::now() + timeout;
        let (mut tcp, udp) = match mode {
            Mode::TcpOnly => (TcpStream::connect_timeout(&server, timeout)?, None),
            Mode::Udp => {
                let (tcp, udp) = Self::connect_back(server, timeout)?;
                (tcp, Some(udp))
            }
        };
        tcp.set_nodelay(true)?;
        tcp.set_read_timeout(Some(Duration::from_millis(20)))?;
        tcp.set_write_timeout(Some(Duration::from_secs(2)))?;
        tcp.write_all(&cookie())?;
        let mut theirs = [0u8; COOKIE_SIZE];
        read_exact_within(&mut tcp, &mut theirs, deadline)?;
        check_cookie(&theirs)?;
        let now = unix_now();
        let mut hello = Vec::new();
        if let Some(u) = &udp {
            let local = u.local_addr()?;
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
        // Announce our own names, as vrpn_Tracker_Remote does.
        hello.extend(wire::encode_message(
            now,
            0,
            SENDER_DESCRIPTION,
            0,
            &wire::description_payload(tracker),
        ));
        hello.extend(wire::encode_message(
            now,
            0,
            TYPE_DESCRIPTION,
            0,
            &wire::description_payload(POS_QUAT_TYPE),
        ));
        tcp.write_all(&hello)?;
        let read_wait = if udp.is_some() { 5 } else { 50 };
        tcp.set_read_timeout(Some(Duration::from_millis(read_wait)))?;
        if let Some(u) = &udp {
            u.set_read_timeout(Some(Duration::from_millis(45)))?;
        }
        Ok(VrpnClient {
            tcp,
            udp,
            peer: format!(
                "VRPN server {server} ({})",
                if mode == Mode::Udp { "UDP" } else { "TCP only" }
            ),
            tracker: tracker.to_string(),
            sensor,
            label: Self::label(tracker, sensor),
            senders: HashMap::new(),
            types: HashMap::new(),
            buf: Vec::new(),
            chunk: vec![0u8; 64 * 1024].into_boxed_slice(),
            datagram: vec![0u8; 65_536].into_boxed_slice(),
            told: BTreeSet::new(),
        })
    }

    /// The device label the client reports poses under: `Tracker0 sensor 0`.
    pub fn label(tracker: &str, sensor: i32) -> String {
        format!("{tracker} sensor {sensor}")
    }

    /// The UDP connect-back handshake.
    fn connect_back(
        server: SocketAddr,
        timeout: Duration,
    ) -> Result<(TcpStream, UdpSocket), VrpnError> {
        // The interface that reaches the server is the one to be called back on.
        let probe = UdpSocket::bind((
            if server.ip().is_loopback() {
                "127.0.0.1"
            } else {
                "0.0.0.0"
            },
            0,
        ))?;
        probe.connect(server)?;
        let ip: IpAddr = probe.local_addr()?.ip();
        let listener = TcpListener::bind((ip, 0))?;
        listener.set_nonblocking(true)?;
        let port = listener.local_addr()?.port();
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
                    stream.set_nonblocking(false)?;
                    let udp = UdpSocket::bind((ip, 0))?;
                    return Ok((stream, udp));
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => {}
                Err(e) => return Err(e.into()),
            }
            if start.elapsed() > timeout {
                return Err(VrpnError::NoConnectBack(
                    server.to_string(),
                    timeout.as_secs_f64(),
                    server.port(),
                ));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Who this is connected to.
    pub fn peer(&self) -> &str {
        &self.peer
    }

    /// Reads what arrived (waiting about 50 ms at most) and pushes events.
    pub fn poll(
        &mut self,
        selector: &mut Selector,
        out: &mut VecDeque<LiveEvent>,
    ) -> Result<(), VrpnError> {
        // TCP: descriptions always, reports too in TCP-only mode.
        let tcp = self.poll_tcp(selector, out);
        // Reports already queued on UDP are delivered even when TCP just closed.
        if let Some(udp) = self.udp.take() {
            let result = self.poll_udp(&udp, selector, out);
            self.udp = Some(udp);
            result?;
        }
        tcp
    }

    fn poll_tcp(
        &mut self,
        selector: &mut Selector,
        out: &mut VecDeque<LiveEvent>,
    ) -> Result<(), VrpnError> {
        loop {
            match self.tcp.read(&mut self.chunk) {
                Ok(0) => {
                    return Err(if self.buf.is_empty() {
                        VrpnError::Closed
                    } else {
                        VrpnError::Truncated(self.buf.len())
                    })
                }
                Ok(n) => {
                    self.buf.extend_from_slice(&self.chunk[..n]);
                    let buf = std::mem::take(&mut self.buf);
                    let (msgs, used) = wire::split_messages(&buf)?;
                    for (h, p) in msgs {
                        self.handle(h, p, selector, out);
                    }
                    self.buf = buf[used..].to_vec();
                    if n < self.chunk.len() {
                        return Ok(());
                    }
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    return Ok(())
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => return Err(e.into()),
            }
        }
    }

    fn poll_udp(
        &mut self,
        udp: &UdpSocket,
        selector: &mut Selector,
        out: &mut VecDeque<LiveEvent>,
    ) -> Result<(), VrpnError> {
        let mut datagram = std::mem::take(&mut self.datagram);
        // Wait for the first datagram, then drain what else is queued without waiting.
        udp.set_nonblocking(false)?;
        let mut budget = 4096;
        let result = loop {
            budget -= 1;
            if budget == 0 {
                break Ok(());
            }
            match udp.recv(&mut datagram) {
                Ok(n) => {
                    match wire::split_messages(&datagram[..n]) {
                        Ok((msgs, _)) => {
                            for (h, p) in msgs {
                                self.handle(h, p, selector, out);
                            }
                        }
                        // A bad datagram is dropped alone: UDP has no stream to lose step.
                        Err(e) => out.push_back(LiveEvent::Notice(format!(
                            "dropped a UDP datagram of {n} bytes: {e}"
                        ))),
                    }
                    if let Err(e) = udp.set_nonblocking(true) {
                        break Err(e.into());
                    }
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    break Ok(())
                }
                // ECONNREFUSED (an ICMP answer to an earlier datagram) or EINTR: go on.
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::Interrupted | ErrorKind::ConnectionRefused
                    ) => {}
                Err(e) => break Err(e.into()),
            }
        };
        self.datagram = datagram;
        result
    }

    fn handle(
        &mut self,
        h: MessageHeader,
        payload: &[u8],
        selector: &mut Selector,
        out: &mut VecDeque<LiveEvent>,
    ) {
        match h.type_id {
            SENDER_DESCRIPTION => {
                if let Ok(name) = decode_description(payload) {
                    self.senders.insert(h.sender, name);
                }
            }
            TYPE_DESCRIPTION => {
                if let Ok(name) = decode_description(payload) {
                    self.types.insert(h.sender, name);
                }
            }
            DISCONNECT_MESSAGE => {}
            t if t < 0 => {}
            t => {
                if self.types.get(&t).map(String::as_str) != Some(POS_QUAT_TYPE) {
                    return;
                }
                let sender = self
                    .senders
                    .get(&h.sender)
                    .cloned()
                    .unwrap_or_else(|| format!("sender #{}", h.sender));
                let pq = match PosQuat::decode(payload) {
                    Ok(pq) => pq,
                    Err(e) => {
                        if self.told.insert(format!("bad {sender}")) {
                            out.push_back(LiveEvent::Notice(format!(
                                "cannot decode a report of {sender:?}: {e}"
                            )));
                        }
                        return;
                    }
                };
                if sender != self.tracker || pq.sensor != self.sensor {
                    let other = Self::label(&sender, pq.sensor);
                    if self.told.insert(other.clone()) {
                        out.push_back(LiveEvent::Notice(format!(
                            "also receiving {other:?}, ignored (using {:?})",
                            self.label
                        )));
                    }
                    return;
                }
                let [x, y, z, w] = pq.quaternion_xyzw;
                let pose = Pose::from_quaternion(pq.position, [w, x, y, z]).map_err(|e| {
                    SkipReason::InvalidPose {
                        tool: None,
                        problem: e.summary(),
                    }
                });
                let received = unix_now();
                let time = if h.seconds == 0 && h.microseconds == 0 {
                    received
                } else {
                    h.time_seconds()
                };
                selector.offer(&self.label, time, received, pose, out);
            }
        }
    }

    /// Closes the connection.
    pub fn close(&mut self) {
        let _ = self.tcp.shutdown(Shutdown::Both);
    }
}
