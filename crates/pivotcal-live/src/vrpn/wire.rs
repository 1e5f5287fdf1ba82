//! The VRPN wire format (`vrpn_Connection.C`, `vrpn_Tracker.C`), big-endian.
//!
//! After a 24-byte cookie each way, every message is a 24-byte header — length
//! (header + unpadded payload), seconds, microseconds, sender id, type id, sequence
//! number — and a payload padded to a multiple of 8. Ids are per connection and per
//! direction: the sender announces them with SENDER_DESCRIPTION (-1) and
//! TYPE_DESCRIPTION (-2) messages, which map them to names such as `Tracker0` and
//! `vrpn_Tracker Pos_Quat`.

use pivotcal_core::{Pose, Tool, Tracker};

/// Size of the cookie on the wire.
pub const COOKIE_SIZE: usize = 24;
/// Size of a message header.
pub const MESSAGE_HEADER_SIZE: usize = 24;
/// The cookie this client sends: version 07.35, no remote logging.
pub const COOKIE_VERSION: &str = "vrpn: ver. 07.35";
/// Type id of a sender description.
pub const SENDER_DESCRIPTION: i32 = -1;
/// Type id of a type description.
pub const TYPE_DESCRIPTION: i32 = -2;
/// Type id of a UDP description (client's UDP port in the sender field).
pub const UDP_DESCRIPTION: i32 = -3;
/// Type id of a log description.
pub const LOG_DESCRIPTION: i32 = -4;
/// Type id of a disconnect message.
pub const DISCONNECT_MESSAGE: i32 = -5;
/// Name of the tracker pose message type.
pub const POS_QUAT_TYPE: &str = "vrpn_Tracker Pos_Quat";
/// Size of a Pos_Quat payload: sensor, padding, 3 + 4 f64.
pub const POS_QUAT_SIZE: usize = 64;
/// Largest message accepted; VRPN's own TCP buffers are 64 kB. A larger length is
/// corruption, refused without allocating.
pub const MAX_MESSAGE: usize = 1 << 20;

/// Why bytes are not VRPN.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum WireError {
    /// The peer's cookie is not a VRPN 07.xx cookie.
    #[error("the server's cookie {0:?} is not a VRPN 07.xx cookie; is this a VRPN server, and of a compatible version?")]
    Cookie(String),
    /// A message length outside what VRPN can send.
    #[error("a VRPN message claims a length of {0} bytes (must be 24..{MAX_MESSAGE}); the stream is garbage or out of step")]
    Length(u32),
    /// A payload too short for its type.
    #[error("a {what} payload of {found} bytes is too short (need {needed})")]
    Short {
        /// The message type.
        what: &'static str,
        /// Bytes present.
        found: usize,
        /// Bytes needed.
        needed: usize,
    },
}

/// The cookie bytes this client sends.
pub fn cookie() -> [u8; COOKIE_SIZE] {
    let mut c = [0u8; COOKIE_SIZE];
    let s = format!("{COOKIE_VERSION}  0");
    c[..s.len()].copy_from_slice(s.as_bytes());
    c
}

/// Checks a peer's cookie: any `vrpn: ver. 07.xx` is accepted (minor versions
/// interoperate, as VRPN itself allows).
pub fn check_cookie(c: &[u8]) -> Result<(), WireError> {
    let text: String = c
        .iter()
        .take_while(|&&b| b != 0)
        .map(|&b| {
            if b.is_ascii_graphic() || b == b' ' {
                b as char
            } else {
                '?'
            }
        })
        .collect();
    let ok = c.len() >= 16
        && &c[..11] == b"vrpn: ver. "
        && &c[11..14] == b"07."
        && c[14].is_ascii_digit()
        && c[15].is_ascii_digit();
    if ok {
        Ok(())
    } else {
        Err(WireError::Cookie(text))
    }
}

/// A message header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MessageHeader {
    /// Header + unpadded payload length.
    pub length: u32,
    /// Seconds of the timestamp.
    pub seconds: u32,
    /// Microseconds of the timestamp.
    pub microseconds: u32,
    /// Sender id (or, for descriptions, the id described / the UDP port).
    pub sender: i32,
    /// Type id (negative for system messages).
    pub type_id: i32,
    /// Sequence number.
    pub sequence: u32,
}

fn be_u32(b: &[u8]) -> u32 {
    u32::from_be_bytes([b[0], b[1], b[2], b[3]])
}
fn be_f64(b: &[u8]) -> f64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[..8]);
    f64::from_be_bytes(a)
}

/// `n` rounded up to a multiple of 8 (`vrpn_ALIGN`).
pub fn padded(n: usize) -> usize {
    n.div_ceil(8) * 8
}

impl MessageHeader {
    /// Decodes a header and checks its length.
    pub fn decode(b: &[u8; MESSAGE_HEADER_SIZE]) -> Result<Self, WireError> {
        let h = MessageHeader {
            length: be_u32(b),
            seconds: be_u32(&b[4..]),
            microseconds: be_u32(&b[8..]),
            sender: be_u32(&b[12..]) as i32,
            type_id: be_u32(&b[16..]) as i32,
            sequence: be_u32(&b[20..]),
        };
        if (h.length as usize) < MESSAGE_HEADER_SIZE || h.length as usize > MAX_MESSAGE {
            return Err(WireError::Length(h.length));
        }
        Ok(h)
    }

    /// Payload length (unpadded).
    pub fn payload_len(&self) -> usize {
        self.length as usize - MESSAGE_HEADER_SIZE
    }

    /// Bytes the whole message takes on the wire, padding included.
    pub fn wire_len(&self) -> usize {
        MESSAGE_HEADER_SIZE + padded(self.payload_len())
    }

    /// The timestamp in seconds.
    pub fn time_seconds(&self) -> f64 {
        self.seconds as f64 + self.microseconds as f64 * 1e-6
    }
}

/// Encodes one message, padded.
pub fn encode_message(
    time: f64,
    sender: i32,
    type_id: i32,
    sequence: u32,
    payload: &[u8],
) -> Vec<u8> {
    let mut out = Vec::with_capacity(MESSAGE_HEADER_SIZE + padded(payload.len()));
    let secs = time.max(0.0).floor();
    let usec = ((time.max(0.0) - secs) * 1e6).round().min(999_999.0);
    out.extend_from_slice(&((MESSAGE_HEADER_SIZE + payload.len()) as u32).to_be_bytes());
    out.extend_from_slice(&(secs as u32).to_be_bytes());
    out.extend_from_slice(&(usec as u32).to_be_bytes());
    out.extend_from_slice(&sender.to_be_bytes());
    out.extend_from_slice(&type_id.to_be_bytes());
    out.extend_from_slice(&sequence.to_be_bytes());
    out.extend_from_slice(payload);
    out.resize(MESSAGE_HEADER_SIZE + padded(payload.len()), 0);
    out
}

/// Payload of a sender or type description: u32 length including the NUL, the name,
/// NUL.
pub fn description_payload(name: &str) -> Vec<u8> {
    let mut p = ((name.len() + 1) as u32).to_be_bytes().to_vec();
    p.extend_from_slice(name.as_bytes());
    p.push(0);
    p
}

/// The name in a description payload.
pub fn decode_description(p: &[u8]) -> Result<String, WireError> {
    if p.len() < 4 {
        return Err(WireError::Short {
            what: "description",
            found: p.len(),
            needed: 4,
        });
    }
    let n = (be_u32(p) as usize).min(p.len() - 4);
    let name = &p[4..4 + n];
    let end = name.iter().position(|&b| b == 0).unwrap_or(name.len());
    Ok(String::from_utf8_lossy(&name[..end]).into_owned())
}

/// A tracker report.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PosQuat {
    /// Sensor number.
    pub sensor: i32,
    /// Position.
    pub position: [f64; 3],
    /// Quaternion in VRPN's (quatlib's) order x, y, z, w.
    pub quaternion_xyzw: [f64; 4],
}

impl PosQuat {
    /// Decodes a Pos_Quat payload.
    pub fn decode(p: &[u8]) -> Result<Self, WireError> {
        if p.len() < POS_QUAT_SIZE {
            return Err(WireError::Short {
                what: POS_QUAT_TYPE,
                found: p.len(),
                needed: POS_QUAT_SIZE,
            });
        }
        let f = |i: usize| be_f64(&p[8 + 8 * i..]);
        Ok(PosQuat {
            sensor: be_u32(p) as i32,
            position: [f(0), f(1), f(2)],
            quaternion_xyzw: [f(3), f(4), f(5), f(6)],
        })
    }

    /// The report of `sensor` at `pose`.
    pub fn from_pose(sensor: i32, pose: &Pose<Tool, Tracker>) -> Self {
        let q = pose.quaternion();
        let t = pose.translation();
        PosQuat {
            sensor,
            position: [t.x, t.y, t.z],
            quaternion_xyzw: [q.i, q.j, q.k, q.w],
        }
    }

    /// Encodes a Pos_Quat payload.
    pub fn encode(&self) -> Vec<u8> {
        let mut p = Vec::with_capacity(POS_QUAT_SIZE);
        p.extend_from_slice(&self.sensor.to_be_bytes());
        p.extend_from_slice(&[0u8; 4]);
        for v in self.position.iter().chain(self.quaternion_xyzw.iter()) {
            p.extend_from_slice(&v.to_be_bytes());
        }
        p
    }
}

/// A message framed out of a buffer: its header and (unpadded) payload.
pub type Framed<'a> = (MessageHeader, &'a [u8]);

/// The whole messages at the start of a buffer (a UDP datagram, or TCP bytes), in
/// order; a trailing partial message is left for [`Messages::used`] to exclude. A
/// header with an impossible length ends the iteration with its error.
pub fn messages(buf: &[u8]) -> Messages<'_> {
    Messages {
        buf,
        at: 0,
        failed: false,
        stream: false,
    }
}

/// Like [`messages`], for a TCP stream: a message is whole only with its padding, which
/// may arrive in a later read (a datagram's last message may come without it).
pub fn stream_messages(buf: &[u8]) -> Messages<'_> {
    Messages {
        buf,
        at: 0,
        failed: false,
        stream: true,
    }
}

/// Iterator of [`messages`].
#[derive(Clone, Debug)]
pub struct Messages<'a> {
    buf: &'a [u8],
    at: usize,
    failed: bool,
    stream: bool,
}

impl Messages<'_> {
    /// Bytes taken by the messages yielded so far.
    pub fn used(&self) -> usize {
        self.at
    }
}

impl<'a> Iterator for Messages<'a> {
    type Item = Result<Framed<'a>, WireError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let rest = &self.buf[self.at..];
        let raw = rest.first_chunk::<MESSAGE_HEADER_SIZE>()?;
        let h = match MessageHeader::decode(raw) {
            Ok(h) => h,
            Err(e) => {
                self.failed = true;
                return Some(Err(e));
            }
        };
        let payload = rest.get(MESSAGE_HEADER_SIZE..MESSAGE_HEADER_SIZE + h.payload_len())?;
        if self.stream && rest.len() < h.wire_len() {
            return None;
        }
        // The last message of a datagram may come without its padding.
        self.at += h.wire_len().min(rest.len());
        Some(Ok((h, payload)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(s: &str) -> Vec<u8> {
        let s: String = s.split_whitespace().collect();
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }

    /// An 88-byte Pos_Quat message as a VRPN tracker server sends it: sender 1, type 4,
    /// sequence 29, position 0, a rotation of about 99 degrees about -y.
    pub(crate) fn real_message() -> Vec<u8> {
        let mut m = hex("00000058 6b1eae40 000a0b33 00000001 00000004 0000001d");
        m.extend(hex("00000000 00000000"));
        m.extend([0u8; 24]);
        m.extend(hex(
            "8000000000000000 bfe847ebdb3db561 8000000000000000 3fe4d7d6fc2f4994",
        ));
        m
    }

    #[test]
    fn decodes_the_real_88_byte_message() {
        let m = real_message();
        assert_eq!(m.len(), 88);
        let mut it = messages(&m);
        let msgs: Vec<_> = it.by_ref().map(Result::unwrap).collect();
        assert_eq!(it.used(), 88);
        assert_eq!(msgs.len(), 1);
        let (h, p) = msgs[0];
        assert_eq!(h.length, 88);
        assert_eq!(h.seconds, 0x6b1e_ae40);
        assert_eq!(h.microseconds, 0x000a_0b33);
        assert_eq!((h.sender, h.type_id, h.sequence), (1, 4, 29));
        assert!((h.time_seconds() - (1_797_172_800.0 + 658_227e-6)).abs() < 1e-6);
        let pq = PosQuat::decode(p).unwrap();
        assert_eq!(pq.sensor, 0);
        assert_eq!(pq.position, [0.0; 3]);
        let q = pq.quaternion_xyzw;
        assert!(q[0] == 0.0 && q[0].is_sign_negative());
        assert!((q[1] + 0.758_8).abs() < 1e-4, "{}", q[1]);
        assert!(q[2] == 0.0 && q[2].is_sign_negative());
        assert!((q[3] - 0.651_3).abs() < 1e-4, "{}", q[3]);
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-9);
        // Re-encoding gives the same bytes.
        assert_eq!(encode_message(h.time_seconds(), 1, 4, 29, &pq.encode()), m);
    }

    #[test]
    fn a_partial_message_is_left_for_later() {
        let mut m = real_message();
        m.extend_from_slice(&real_message()[..50]);
        let mut it = messages(&m);
        assert_eq!(it.by_ref().count(), 1);
        assert_eq!(it.used(), 88);
    }

    #[test]
    fn several_messages_per_datagram_with_padding() {
        let mut d = encode_message(
            1.0,
            0,
            SENDER_DESCRIPTION,
            0,
            &description_payload("Tracker0"),
        );
        assert_eq!(d.len(), 24 + 16); // 4 + 9 = 13 payload bytes, padded to 16
        d.extend(real_message());
        d.extend(real_message());
        let mut it = messages(&d);
        let msgs: Vec<_> = it.by_ref().map(Result::unwrap).collect();
        assert_eq!(it.used(), d.len());
        assert_eq!(msgs.len(), 3);
        assert_eq!(decode_description(msgs[0].1).unwrap(), "Tracker0");
        assert_eq!(msgs[2].0.sequence, 29);
    }

    #[test]
    fn cookies() {
        let c = cookie();
        assert_eq!(&c[..19], b"vrpn: ver. 07.35  0");
        assert!(c[19..].iter().all(|&b| b == 0));
        assert!(check_cookie(&c).is_ok());
        let mut other = c;
        other[14..16].copy_from_slice(b"22");
        assert!(check_cookie(&other).is_ok());
        other[11..13].copy_from_slice(b"06");
        assert!(matches!(check_cookie(&other), Err(WireError::Cookie(_))));
        assert!(check_cookie(b"HTTP/1.1 400 Bad Request").is_err());
    }

    #[test]
    fn bad_lengths_are_refused() {
        let mut m = real_message();
        let mut two = real_message();
        two.extend(&m);
        two[88..92].copy_from_slice(&0xFFFF_FFF0u32.to_be_bytes());
        let got: Vec<_> = messages(&two).collect();
        assert!(
            matches!(got[..], [Ok(_), Err(WireError::Length(_))]),
            "{got:?}"
        );
        m[0..4].copy_from_slice(&3u32.to_be_bytes());
        assert!(matches!(
            messages(&m).next(),
            Some(Err(WireError::Length(3)))
        ));
        assert!(PosQuat::decode(&[0u8; 10]).is_err());
    }
}
