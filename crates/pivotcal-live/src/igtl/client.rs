//! The OpenIGTLink TCP client: connects, asks for tracking data, and turns messages
//! into poses of the selected tool.
//!
//! Servers push TRANSFORM and POSITION messages unasked (PLUS, TrackerServer), while
//! TDATA streams start only after a STT_TDATA request (TrackingDataServer, Slicer), so
//! the client always sends STT_TDATA on connecting (servers skip types they do not
//! handle) and STP_TDATA when closing.

use super::body::{encode_message, pose_from_twelve, stt_tdata_content, transform_status};
use super::body::{Body, Content};
use super::header::Header;
use super::reader::{Item, MessageReader, Stats, StreamError};
use super::source::IgtlSource;
use crate::event::{unix_now, DropReason};
use crate::net::{self, ConnectError, ReadTimeout};
use crate::protocol::{EventSink, Protocol};
use crate::url::{SourceError, SourceUrl};
use pivotcal_core::{Pose, SkipReason};
use std::collections::BTreeSet;
use std::io::{self, Write};
use std::net::{Shutdown, SocketAddr, TcpStream};
use std::time::Duration;

/// Why an OpenIGTLink connection failed or ended.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IgtlError {
    /// No TCP connection to the server.
    #[error(transparent)]
    Connect(#[from] ConnectError),
    /// Connected, but the tracking-data request could not be sent.
    #[error("cannot ask the OpenIGTLink server {server} for tracking data: {error}")]
    Request {
        /// The server's address.
        server: SocketAddr,
        /// The socket's error.
        error: io::Error,
    },
    /// The stream ended or cannot go on; every message before it was delivered.
    #[error(transparent)]
    Stream(#[from] StreamError),
}

/// Most kinds of skipped or undecodable messages named in notices.
const MAX_TOLD: usize = 256;

/// One connection to an OpenIGTLink server.
pub struct IgtlClient {
    reader: MessageReader<TcpStream>,
    peer: String,
    wait: ReadTimeout,
    told: BTreeSet<String>,
}

impl IgtlClient {
    /// The reader's counters (CRC errors, skipped messages).
    pub fn stats(&self) -> Stats {
        self.reader.stats()
    }

    /// Whether to give the notice keyed `key`: the first time, while there is room
    /// (a peer that sends endless distinct types must not grow memory); one last
    /// notice says that no more are given.
    fn tell(&mut self, key: &str, sink: &mut EventSink) -> bool {
        if self.told.len() > MAX_TOLD || self.told.contains(key) {
            return false;
        }
        if self.told.len() == MAX_TOLD {
            // Full: the empty key marks that the last notice was given.
            self.told.insert(String::new());
            sink.notice(format!(
                "more than {MAX_TOLD} kinds of messages skipped; no more are named"
            ));
            return false;
        }
        self.told.insert(key.to_string())
    }

    fn handle(&mut self, item: Item, sink: &mut EventSink) {
        match item {
            Item::Message { header, body } => offer(&header, body, sink),
            Item::Skipped { header } => {
                let t = header.type_name;
                if self.tell(&t, sink) {
                    sink.notice(format!("skipping {t} messages (not tracking data)"));
                }
            }
            Item::CrcMismatch { header, computed } => sink.dropped(DropReason::CrcMismatch {
                message_type: header.type_name,
                device: header.device_name,
                stated: header.crc,
                computed,
            }),
            Item::Undecodable { header, error } => {
                let (t, d) = (&header.type_name, &header.device_name);
                if self.tell(&format!("{t}\0{d}"), sink) {
                    sink.notice(format!(
                        "cannot decode {t} messages from {d:?}: {error}; they are skipped"
                    ));
                }
            }
        }
    }
}

/// The poses (or why there are none) of one message.
fn offer(header: &Header, body: Body, sink: &mut EventSink) {
    let received = unix_now();
    let time = if header.timestamp == 0 {
        received
    } else {
        header.time_seconds()
    };
    let status = match transform_status(&body.metadata) {
        Some(Err(status)) => Some(SkipReason::Status { tool: None, status }),
        _ => None,
    };
    let invalid = |e: pivotcal_core::PoseError| SkipReason::InvalidPose {
        tool: None,
        problem: e.summary(),
    };
    match body.content {
        Content::Transform(v) => {
            let pose = match status {
                Some(reason) => Err(reason),
                None => pose_from_twelve(&v).map_err(invalid),
            };
            sink.pose(&header.device_name, time, received, pose);
        }
        Content::Position {
            position,
            quaternion,
        } => {
            let pose = match (status, quaternion) {
                (Some(reason), _) => Err(reason),
                (None, None) => Err(SkipReason::NoOrientation { tool: None }),
                (None, Some([x, y, z, w])) => {
                    Pose::from_quaternion(position.map(f64::from), [w, x, y, z].map(f64::from))
                        .map_err(invalid)
                }
            };
            sink.pose(&header.device_name, time, received, pose);
        }
        Content::TrackingData(elements) => {
            for e in elements {
                let pose = match (&status, e.kind) {
                    (Some(reason), _) => Err(reason.clone()),
                    (None, 3) => Err(SkipReason::NoOrientation { tool: None }),
                    (None, _) => pose_from_twelve(&e.values).map_err(invalid),
                };
                sink.pose(&e.name, time, received, pose);
            }
        }
        Content::Other => {}
    }
}

impl Protocol for IgtlClient {
    const NAME: &'static str = "OpenIGTLink";
    const SCHEMES: &'static [&'static str] = &["igtl"];
    const SYNTAX: &'static str = "igtl://HOST[:PORT][/DEVICE[,DEVICE]][?reference=DEVICE]";
    const EXAMPLES: &'static [&'static str] = &["igtl://localhost:18944/StylusToTracker"];
    const SERVER_HINT: &'static str =
        "is PLUS Server / Slicer's OpenIGTLink connector running, on that port?";
    type Source = IgtlSource;
    type Error = IgtlError;

    fn address(source: &IgtlSource) -> String {
        crate::url::host_port(source.host(), source.port())
    }

    fn parse(url: &mut SourceUrl<'_>) -> Result<IgtlSource, SourceError> {
        IgtlSource::parse(url)
    }

    fn tool(source: &IgtlSource) -> Option<&str> {
        source.device()
    }

    fn tools(source: &IgtlSource) -> Vec<String> {
        source.devices().to_vec()
    }

    fn reference(source: &IgtlSource) -> Option<(&str, f64)> {
        source.reference().map(|r| (r, source.max_gap()))
    }

    fn set_reference(source: &mut IgtlSource, name: &str) -> Result<(), SourceError> {
        let given = source.to_string();
        source.set_reference(name.to_string(), &given)
    }

    /// Connects within `timeout` and sends STT_TDATA.
    fn connect(source: &IgtlSource, timeout: Duration) -> Result<Self, IgtlError> {
        let (host, port) = (source.host(), source.port());
        let addrs = net::resolve(Self::NAME, host, port, false)?;
        let (mut stream, server) = net::connect_tcp(Self::NAME, host, port, &addrs, timeout)?;
        let request = stt_tdata_content(source.resolution_ms(), "");
        stream
            .write_all(&encode_message(1, "STT_TDATA", "", 0.0, &request, &[]))
            .map_err(|error| IgtlError::Request { server, error })?;
        Ok(IgtlClient {
            reader: MessageReader::new(stream),
            peer: format!("OpenIGTLink server {server}"),
            wait: ReadTimeout::default(),
            told: BTreeSet::new(),
        })
    }

    fn poll(&mut self, wait: Duration, sink: &mut EventSink) -> Result<(), IgtlError> {
        let stream = self.reader.get_mut();
        self.wait
            .apply(wait, |t| stream.set_read_timeout(t))
            .map_err(StreamError::Io)?;
        // Wait for one item at most, then deliver what is already buffered: a server
        // that streams without pause must not keep this call from returning.
        if let Some(item) = self.reader.poll()? {
            self.handle(item, sink);
            while let Some(item) = self.reader.poll_buffered()? {
                self.handle(item, sink);
            }
        }
        Ok(())
    }

    /// Says STP_TDATA, then closes the socket.
    fn close(&mut self) {
        let stream = self.reader.get_mut();
        let _ = stream.write_all(&encode_message(1, "STP_TDATA", "", 0.0, &[], &[]));
        let _ = stream.shutdown(Shutdown::Both);
    }

    fn peer(&self) -> &str {
        &self.peer
    }
}
