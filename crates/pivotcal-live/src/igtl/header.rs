//! The 58-byte OpenIGTLink message header (`igtl_header.h`), big-endian:
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 2 | header version (1 for protocol v1/v2, 2 for v3 with extended header) |
//! | 2 | 12 | type name, NUL-padded ASCII (`TRANSFORM`, `TDATA`, ...) |
//! | 14 | 20 | device name, NUL-padded |
//! | 34 | 8 | timestamp: seconds in the high 32 bits, fraction x 2^-32 in the low |
//! | 42 | 8 | body size |
//! | 50 | 8 | CRC-64 of the body |

/// Size of the header on the wire.
pub const HEADER_SIZE: usize = 58;

/// A decoded message header.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Header {
    /// Header version: 1 (protocol v1/v2) or 2 (v3, extended header in the body).
    pub version: u16,
    /// Message type, e.g. `TRANSFORM`.
    pub type_name: String,
    /// Device name, e.g. `StylusToTracker`.
    pub device_name: String,
    /// Raw 64-bit timestamp (see [`Header::time_seconds`]).
    pub timestamp: u64,
    /// Body size in bytes, as claimed by the sender.
    pub body_size: u64,
    /// CRC-64 of the body, as claimed by the sender.
    pub crc: u64,
}

/// Why 58 bytes are not a plausible header: the stream is garbage or out of step.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum HeaderError {
    /// The version is neither 1 nor 2 (3 is tolerated as a future v3 revision).
    #[error("header version {0} is not an OpenIGTLink header version (1 or 2); the stream is not OpenIGTLink or is out of step")]
    Version(u16),
    /// The type name holds bytes that are not printable ASCII.
    #[error("message type name {0:?} is not printable ASCII; the stream is not OpenIGTLink or is out of step")]
    TypeName(String),
}

fn fixed_str(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

fn be_u64(b: &[u8]) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[..8]);
    u64::from_be_bytes(a)
}

impl Header {
    /// Decodes and sanity-checks a header.
    pub fn decode(b: &[u8; HEADER_SIZE]) -> Result<Header, HeaderError> {
        let version = u16::from_be_bytes([b[0], b[1]]);
        if !(1..=3).contains(&version) {
            return Err(HeaderError::Version(version));
        }
        let type_bytes = &b[2..14];
        let end = type_bytes.iter().position(|&c| c == 0).unwrap_or(12);
        if end == 0 || !type_bytes[..end].iter().all(|c| c.is_ascii_graphic()) {
            return Err(HeaderError::TypeName(
                String::from_utf8_lossy(&type_bytes[..end]).into_owned(),
            ));
        }
        Ok(Header {
            version,
            type_name: fixed_str(type_bytes),
            device_name: fixed_str(&b[14..34]),
            timestamp: be_u64(&b[34..42]),
            body_size: be_u64(&b[42..50]),
            crc: be_u64(&b[50..58]),
        })
    }

    /// Encodes the header (names longer than their fields are cut).
    pub fn encode(&self) -> [u8; HEADER_SIZE] {
        let mut b = [0u8; HEADER_SIZE];
        b[0..2].copy_from_slice(&self.version.to_be_bytes());
        let t = self.type_name.as_bytes();
        b[2..2 + t.len().min(12)].copy_from_slice(&t[..t.len().min(12)]);
        let d = self.device_name.as_bytes();
        b[14..14 + d.len().min(20)].copy_from_slice(&d[..d.len().min(20)]);
        b[34..42].copy_from_slice(&self.timestamp.to_be_bytes());
        b[42..50].copy_from_slice(&self.body_size.to_be_bytes());
        b[50..58].copy_from_slice(&self.crc.to_be_bytes());
        b
    }

    /// The timestamp in seconds (seconds + fraction / 2^32). Zero means the sender did
    /// not set one.
    pub fn time_seconds(&self) -> f64 {
        (self.timestamp >> 32) as f64 + (self.timestamp & 0xFFFF_FFFF) as f64 / 4_294_967_296.0
    }

    /// The 64-bit timestamp for a time in seconds.
    pub fn timestamp_from_seconds(t: f64) -> u64 {
        let t = t.max(0.0);
        let secs = t.floor();
        let frac = ((t - secs) * 4_294_967_296.0).floor().min(4_294_967_295.0);
        ((secs as u64) << 32) | frac as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_field_offsets() {
        let h = Header {
            version: 1,
            type_name: "TRANSFORM".into(),
            device_name: "StylusToTracker".into(),
            timestamp: Header::timestamp_from_seconds(1_700_000_000.25),
            body_size: 48,
            crc: 0x0123_4567_89AB_CDEF,
        };
        let b = h.encode();
        assert_eq!(&b[0..2], &[0, 1]);
        assert_eq!(&b[2..11], b"TRANSFORM");
        assert_eq!(b[11], 0);
        assert_eq!(&b[14..29], b"StylusToTracker");
        assert_eq!(&b[34..38], &1_700_000_000u32.to_be_bytes());
        assert_eq!(&b[38..42], &0x4000_0000u32.to_be_bytes());
        assert_eq!(&b[42..50], &48u64.to_be_bytes());
        assert_eq!(b[57], 0xEF);
        let back = Header::decode(&b).unwrap();
        assert_eq!(back, h);
        assert_eq!(back.time_seconds(), 1_700_000_000.25);
    }

    #[test]
    fn full_length_names_without_terminator() {
        let h = Header {
            version: 2,
            type_name: "ABCDEFGHIJKL".into(),
            device_name: "01234567890123456789".into(),
            timestamp: 0,
            body_size: 0,
            crc: 0,
        };
        assert_eq!(Header::decode(&h.encode()).unwrap(), h);
    }

    #[test]
    fn garbage_is_refused() {
        let mut b = [0xFFu8; HEADER_SIZE];
        assert_eq!(Header::decode(&b), Err(HeaderError::Version(0xFFFF)));
        b[0] = 0;
        b[1] = 1;
        assert!(matches!(Header::decode(&b), Err(HeaderError::TypeName(_))));
        b[2..14].fill(0);
        assert!(matches!(Header::decode(&b), Err(HeaderError::TypeName(_))));
    }
}
