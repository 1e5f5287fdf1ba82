//! The OpenIGTLink TCP client: connects, asks for tracking data, and turns messages
//! into poses of the selected tool.
//!
//! Servers push TRANSFORM and POSITION messages unasked (PLUS, TrackerServer), while
//! TDATA streams start only after a STT_TDATA request (TrackingDataServer, Slicer), so
//! the client always sends STT_TDATA on connecting (servers skip types they do not
//! handle) and STP_TDATA when stopping.

use super::body::{pose_from_twelve, stt_tdata_content, transform_status, Content};
use super::encode_message;
use super::reader::{Item, MessageReader, StreamError};
use crate::event::{unix_now, LiveEvent};
use crate::select::Selector;
use pivotcal_core::{Pose, SkipReason};
use std::collections::{BTreeSet, VecDeque};
use std::io::{self, Write};
use std::net::{Shutdown, TcpStream, ToSocketAddrs};
use std::time::Duration;

/// How long one read waits before the caller gets to check its stop flag.
pub const POLL_INTERVAL: Duration = Duration::from_millis(50);

/// Connection options.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct IgtlOptions {
    /// STT_TDATA resolution: minimum milliseconds between TDATA frames (0: as fast as
    /// the tracker reports).
    pub tdata_resolution_ms: i32,
    /// Whether to send STT_TDATA on connecting.
    pub start_tdata: bool,
}

impl Default for IgtlOptions {
    fn default() -> Self {
        IgtlOptions {
            tdata_resolution_ms: 0,
            start_tdata: true,
        }
    }
}

/// One connection to an OpenIGTLink server.
pub struct IgtlClient {
    reader: MessageReader<TcpStream>,
    peer: String,
    started_tdata: bool,
    told: BTreeSet<String>,
}

impl IgtlClient {
    /// Connects to `host:port` within `timeout` and requests tracking data.
    pub fn connect(
        host: &str,
        port: u16,
        options: &IgtlOptions,
        timeout: Duration,
    ) -> io::Result<Self> {
        let mut last = io::Error::new(
            io::ErrorKind::NotFound,
            format!("{host} did not resolve to an address"),
        );
        for addr in (host, port).to_socket_addrs()? {
            match TcpStream::connect_timeout(&addr, timeout) {
                Ok(mut stream) => {
                    stream.set_read_timeout(Some(POLL_INTERVAL))?;
                    stream.set_write_timeout(Some(Duration::from_secs(2)))?;
                    stream.set_nodelay(true)?;
                    if options.start_tdata {
                        let content = stt_tdata_content(options.tdata_resolution_ms, "");
                        stream.write_all(&encode_message(
                            1,
                            "STT_TDATA",
                            "",
                            0.0,
                            &content,
                            &[],
                        ))?;
                    }
                    return Ok(IgtlClient {
                        reader: MessageReader::new(stream),
                        peer: format!("OpenIGTLink server {addr}"),
                        started_tdata: options.start_tdata,
                        told: BTreeSet::new(),
                    });
                }
                Err(e) => last = e,
            }
        }
        Err(last)
    }

    /// Who this is connected to.
    pub fn peer(&self) -> &str {
        &self.peer
    }

    /// The reader's counters (CRC errors, skipped messages).
    pub fn stats(&self) -> super::reader::Stats {
        self.reader.stats()
    }

    /// Reads what arrived (waiting at most about [`POLL_INTERVAL`]) and pushes the
    /// resulting events.
    pub fn poll(
        &mut self,
        selector: &mut Selector,
        out: &mut VecDeque<LiveEvent>,
    ) -> Result<(), StreamError> {
        // Wait for one item at most, then deliver what is already buffered: a server
        // that streams without pause must not keep this call from returning.
        if let Some(item) = self.reader.poll()? {
            self.handle(item, selector, out);
            while let Some(item) = self.reader.poll_buffered()? {
                self.handle(item, selector, out);
            }
        }
        Ok(())
    }

    fn tell_once(&mut self, key: String, message: String, out: &mut VecDeque<LiveEvent>) {
        if self.told.insert(key) {
            out.push_back(LiveEvent::Notice(message));
        }
    }

    fn handle(&mut self, item: Item, selector: &mut Selector, out: &mut VecDeque<LiveEvent>) {
        let received = unix_now();
        match item {
            Item::Message { header, body } => {
                let time = if header.timestamp == 0 {
                    received
                } else {
                    header.time_seconds()
                };
                let status = transform_status(&body.metadata);
                let invalid = |e: pivotcal_core::PoseError| SkipReason::InvalidPose {
                    tool: None,
                    problem: e.summary(),
                };
                let bad_status = |s: &Option<Result<(), String>>| match s {
                    Some(Err(v)) => Some(SkipReason::Status {
                        tool: None,
                        status: v.clone(),
                    }),
                    _ => None,
                };
                match body.content {
                    Content::Transform(v) => {
                        let pose = match bad_status(&status) {
                            Some(reason) => Err(reason),
                            None => pose_from_twelve(&v).map_err(invalid),
                        };
                        selector.offer(&header.device_name, time, received, pose, out);
                    }
                    Content::Position {
                        position,
                        quaternion,
                    } => {
                        let pose = match (bad_status(&status), quaternion) {
                            (Some(reason), _) => Err(reason),
                            (None, None) => Err(SkipReason::NoOrientation { tool: None }),
                            (None, Some([x, y, z, w])) => Pose::from_quaternion(
                                [position[0] as f64, position[1] as f64, position[2] as f64],
                                [w as f64, x as f64, y as f64, z as f64],
                            )
                            .map_err(invalid),
                        };
                        selector.offer(&header.device_name, time, received, pose, out);
                    }
                    Content::TrackingData(elements) => {
                        for e in elements {
                            let pose = match (bad_status(&status), e.kind) {
                                (Some(reason), _) => Err(reason),
                                (None, 3) => Err(SkipReason::NoOrientation { tool: None }),
                                (None, _) => pose_from_twelve(&e.values).map_err(invalid),
                            };
                            selector.offer(&e.name, time, received, pose, out);
                        }
                    }
                    Content::Other => {}
                }
            }
            Item::Skipped { header } => {
                let t = header.type_name.clone();
                self.tell_once(
                    format!("skip {t}"),
                    format!("skipping {t} messages (not tracking data)"),
                    out,
                );
            }
            Item::CrcMismatch { header, computed } => {
                let n = self.reader.stats().crc_errors;
                if n == 1 || n.is_multiple_of(100) {
                    out.push_back(LiveEvent::Notice(format!(
                        "dropped a {} message from {:?}: CRC mismatch (header says {:016x}, body gives {:016x}); {} dropped so far",
                        header.type_name, header.device_name, header.crc, computed, n
                    )));
                }
            }
            Item::Undecodable { header, error } => {
                self.tell_once(
                    format!("bad {} {}", header.type_name, header.device_name),
                    format!(
                        "cannot decode {} messages from {:?}: {error}; they are skipped",
                        header.type_name, header.device_name
                    ),
                    out,
                );
            }
        }
    }

    /// Says goodbye: STP_TDATA when TDATA was requested, then closes the socket.
    pub fn close(&mut self) {
        let stream = self.reader.get_mut();
        if self.started_tdata {
            let _ = stream.write_all(&encode_message(1, "STP_TDATA", "", 0.0, &[], &[]));
        }
        let _ = stream.shutdown(Shutdown::Both);
    }
}
