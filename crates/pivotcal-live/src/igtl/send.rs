//! One TRANSFORM sent to an OpenIGTLink server, then the connection closed: how a
//! calibration reaches 3D Slicer's OpenIGTLinkIF connector in server mode (which creates
//! or updates a linear transform of the message's device name) or a PLUS Server (a
//! transform update).
//!
//! The message is built whole before connecting and written in one call, so a server
//! that cannot be reached receives nothing, never part of a message.

use super::body::{encode_message, transform_content};
use super::{IgtlClient, IgtlSource};
use crate::net::{self, ConnectError};
use crate::protocol::Protocol;
use crate::protocol::SourceSpec;
use crate::url::SourceError;
use std::fmt;
use std::io::{self, ErrorKind, Read, Write};
use std::net::Shutdown;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// The device name a calibration is sent under when the destination names none
/// (PLUS's name of the tip-to-stylus transform).
pub const DEFAULT_TRANSFORM_NAME: &str = "StylusTipToStylus";

/// Longest device name of the OpenIGTLink header (bytes).
const MAX_DEVICE_NAME: usize = 20;

/// How long a sender waits after writing for the server to close or reset the
/// connection: a reset in that time means the message was not taken.
const LINGER: Duration = Duration::from_millis(250);

/// Where to send a transform: `igtl://HOST[:PORT][/NAME]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Destination {
    host: String,
    port: u16,
    device: String,
}

impl Destination {
    /// Parses `igtl://HOST[:PORT][/NAME]`; `default_device` names the transform when
    /// the string names none.
    pub fn parse(given: &str, default_device: &str) -> Result<Self, SendError> {
        let spec: SourceSpec = given.parse()?;
        let source = spec
            .source::<IgtlClient>()
            .ok_or_else(|| SendError::NotIgtl {
                given: given.to_string(),
            })?;
        if source.to_string().contains('?') {
            return Err(SendError::Options {
                given: given.to_string(),
            });
        }
        Self::new(
            source.host(),
            source.port(),
            source.device().unwrap_or(default_device),
        )
    }

    /// The server of a live OpenIGTLink source, with the transform named `device`.
    pub fn on_server_of(source: &IgtlSource, device: &str) -> Result<Self, SendError> {
        Self::new(source.host(), source.port(), device)
    }

    fn new(host: &str, port: u16, device: &str) -> Result<Self, SendError> {
        if device.is_empty() || device.len() > MAX_DEVICE_NAME || !device.is_ascii() {
            return Err(SendError::DeviceName {
                name: device.to_string(),
            });
        }
        Ok(Destination {
            host: host.to_string(),
            port,
            device: device.to_string(),
        })
    }

    /// Host name or address.
    pub fn host(&self) -> &str {
        &self.host
    }

    /// TCP port.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// The transform's device name.
    pub fn device(&self) -> &str {
        &self.device
    }
}

impl fmt::Display for Destination {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let host = if self.host.contains(':') {
            format!("[{}]", self.host)
        } else {
            self.host.clone()
        };
        write!(f, "igtl://{host}:{}/{}", self.port, self.device)
    }
}

/// Why a transform was not sent.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SendError {
    /// The destination string does not parse.
    #[error(transparent)]
    Parse(#[from] SourceError),
    /// The destination is not an OpenIGTLink one.
    #[error("{given:?}: a transform is sent to an OpenIGTLink server, igtl://HOST[:PORT]/NAME")]
    NotIgtl {
        /// The destination as given.
        given: String,
    },
    /// The destination carries source options.
    #[error("{given:?}: a destination takes no ?options, only igtl://HOST[:PORT]/NAME")]
    Options {
        /// The destination as given.
        given: String,
    },
    /// The device name does not fit the OpenIGTLink header.
    #[error("the transform name {name:?} must be 1 to 20 ASCII characters (the OpenIGTLink device name)")]
    DeviceName {
        /// The name given.
        name: String,
    },
    /// The matrix holds a number that is not finite.
    #[error("the transform holds a number that is not finite")]
    NotFinite,
    /// No connection could be opened.
    #[error(transparent)]
    Connect(#[from] ConnectError),
    /// The connection failed while writing the message.
    #[error("{destination}: sending failed: {error}")]
    Write {
        /// Where the message was going.
        destination: String,
        /// The I/O error.
        error: io::Error,
    },
    /// The server reset the connection instead of taking the message.
    #[error("{destination}: the server reset the connection; the transform may not have arrived")]
    Reset {
        /// Where the message was going.
        destination: String,
    },
}

/// Sends `matrix` (row-major 4x4 homogeneous, rotation and translation) as one
/// OpenIGTLink version 1 TRANSFORM message named by the destination, connecting within
/// `timeout`, then closes the connection.
pub fn send_transform(
    destination: &Destination,
    matrix: &[[f64; 4]; 4],
    timeout: Duration,
) -> Result<(), SendError> {
    if matrix.iter().flatten().any(|v| !v.is_finite()) {
        return Err(SendError::NotFinite);
    }
    // TRANSFORM holds the rotation column by column, then the translation.
    let mut values = [0f32; 12];
    for c in 0..3 {
        for r in 0..3 {
            values[3 * c + r] = matrix[r][c] as f32;
        }
        values[9 + c] = matrix[c][3] as f32;
    }
    let now = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0);
    let message = encode_message(
        1,
        "TRANSFORM",
        &destination.device,
        now,
        &transform_content(&values),
        &[],
    );
    let (host, port) = (destination.host.as_str(), destination.port);
    let addrs = net::resolve(IgtlClient::NAME, host, port, false)?;
    let (mut stream, _) = net::connect_tcp(IgtlClient::NAME, host, port, &addrs, timeout)?;
    let failed = |error| SendError::Write {
        destination: destination.to_string(),
        error,
    };
    stream.write_all(&message).map_err(failed)?;
    stream.flush().map_err(failed)?;
    // Close the sending side (the message, then the end of the stream), then wait
    // briefly: a server that refuses the message resets the connection, one that took
    // it closes its side or keeps it open (Slicer, PLUS); what it sends is ignored.
    stream.shutdown(Shutdown::Write).map_err(failed)?;
    let start = Instant::now();
    let mut buf = [0u8; 4096];
    while let Some(left) = LINGER.checked_sub(start.elapsed()) {
        if left.is_zero() || stream.set_read_timeout(Some(left)).is_err() {
            break;
        }
        match stream.read(&mut buf) {
            Ok(0) => break,
            Ok(_) => continue,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => break,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) if e.kind() == ErrorKind::ConnectionReset => {
                return Err(SendError::Reset {
                    destination: destination.to_string(),
                })
            }
            Err(_) => break,
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::igtl::body::{decode_body, Content};
    use crate::igtl::header::{Header, HEADER_SIZE};
    use std::net::TcpListener;

    #[test]
    fn destinations_parse_with_the_default_name() {
        let d = Destination::parse("igtl://localhost", DEFAULT_TRANSFORM_NAME).unwrap();
        assert_eq!(
            (d.host(), d.port(), d.device()),
            ("localhost", 18944, "StylusTipToStylus")
        );
        let d = Destination::parse("igtl://10.0.0.2:1234/TipToPointer", "X").unwrap();
        assert_eq!(
            (d.host(), d.port(), d.device()),
            ("10.0.0.2", 1234, "TipToPointer")
        );
        assert_eq!(d.to_string(), "igtl://10.0.0.2:1234/TipToPointer");
        for bad in [
            "vrpn://Tracker0@localhost",
            "igtl://localhost/X?reference=Y",
            "igtl://localhost/ThisNameIsLongerThanTwenty",
            "localhost",
            "igtl://:99999/X",
        ] {
            assert!(Destination::parse(bad, "X").is_err(), "{bad}");
        }
    }

    #[test]
    fn one_whole_transform_message_reaches_a_listener() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let server = std::thread::spawn(move || {
            let (mut s, _) = listener.accept().unwrap();
            let mut all = Vec::new();
            s.read_to_end(&mut all).unwrap();
            all
        });
        let d = Destination::parse(&format!("igtl://127.0.0.1:{port}/Tip"), "X").unwrap();
        let m = [
            [1.0, 0.0, 0.0, 1.5],
            [0.0, 1.0, 0.0, -2.0],
            [0.0, 0.0, 1.0, 160.25],
            [0.0, 0.0, 0.0, 1.0],
        ];
        send_transform(&d, &m, Duration::from_secs(2)).unwrap();
        let bytes = server.join().unwrap();
        assert_eq!(bytes.len(), HEADER_SIZE + 48);
        let h = Header::decode(bytes[..HEADER_SIZE].try_into().unwrap()).unwrap();
        assert_eq!(
            (h.type_name.as_str(), h.device_name.as_str()),
            ("TRANSFORM", "Tip")
        );
        match decode_body(&h, &bytes[HEADER_SIZE..]).unwrap().content {
            Content::Transform(v) => assert_eq!(
                v,
                [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.5, -2.0, 160.25]
            ),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn nothing_is_sent_to_a_closed_port_and_the_error_says_where() {
        let port = TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let d = Destination::parse(&format!("igtl://127.0.0.1:{port}"), "Tip").unwrap();
        let e = send_transform(&d, &[[0.0; 4]; 4], Duration::from_secs(1)).unwrap_err();
        assert!(matches!(e, SendError::Connect(_)), "{e}");
        assert!(e.to_string().contains(&port.to_string()), "{e}");
        let e = send_transform(&d, &[[f64::NAN; 4]; 4], Duration::from_secs(1)).unwrap_err();
        assert!(matches!(e, SendError::NotFinite), "{e}");
    }
}
