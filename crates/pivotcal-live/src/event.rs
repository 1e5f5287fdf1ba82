//! What a live source reports: poses, and plain-words news about the connection.

use pivotcal_core::{Pose, Reference, SkipReason, Tool, Tracker};
use std::fmt;
use std::net::IpAddr;
use std::time::{SystemTime, UNIX_EPOCH};

/// One pose of the selected tool as it arrived.
#[derive(Clone, Debug, PartialEq)]
pub struct LivePose {
    /// Time of the pose in seconds: the sender's timestamp when it sent one (OpenIGTLink
    /// header, VRPN message time), otherwise the local time of arrival (Unix seconds).
    pub time: f64,
    /// Local time of arrival, Unix seconds.
    pub received: f64,
    /// Which device (OpenIGTLink device or TDATA element, VRPN sender/sensor) it is.
    pub device: String,
    /// The tool's pose in the tracker frame.
    pub pose: Pose<Tool, Tracker>,
    /// The reference's pose paired with it, when a reference was asked for.
    pub reference: Option<PairedReference>,
}

/// The reference pose paired with a tool pose: the reference's pose at the tool pose's
/// time (same stream, within the stated limit; see the pairing rule of `select`).
#[derive(Clone, Debug, PartialEq)]
pub struct PairedReference {
    /// The reference's pose in the tracker frame.
    pub pose: Pose<Reference, Tracker>,
    /// How far in time the nearest reference pose used is from the tool pose, seconds
    /// (0 for a reference pose of the same time).
    pub gap: f64,
}

impl LivePose {
    /// The tool's pose in the reference frame,
    /// `inverse(ReferenceToTracker) * ToolToTracker`, when a reference is paired.
    pub fn in_reference(&self) -> Option<Pose<Tool, Reference>> {
        self.reference
            .as_ref()
            .map(|r| r.pose.inverse() * self.pose)
    }
}

/// An event of a live source.
#[derive(Clone, Debug, PartialEq)]
pub enum LiveEvent {
    /// Connected (or reconnected) to the server.
    Connected {
        /// `host:port` and protocol.
        peer: String,
    },
    /// A pose of the selected tool.
    Pose(LivePose),
    /// A message for the selected tool that holds no usable pose (status not OK,
    /// invalid matrix, no reference to pair with); counted, not an error.
    Skipped {
        /// Device.
        device: String,
        /// Why.
        reason: SkipReason,
    },
    /// Something the user should know (other devices seen, a message dropped for a CRC
    /// mismatch, an unusable layout).
    Notice(String),
    /// A datagram or report dropped before it could be used, one event each: from
    /// another host than the server, or older than the tool's report delivered before
    /// it. Not a pose and not a skipped message: the poses delivered are exactly those
    /// of the server, in time order.
    Dropped(DropReason),
    /// The connection was lost; the source will try again unless told to stop.
    Disconnected {
        /// Why, in plain words.
        reason: String,
    },
    /// Waiting before the next connection attempt.
    Reconnecting {
        /// 1-based attempt number.
        attempt: u32,
        /// Seconds until the attempt.
        delay_seconds: f64,
    },
    /// The source gave up (reconnection attempts exhausted); no more events follow.
    GaveUp {
        /// Why.
        reason: String,
    },
    /// Waiting for a server that has not answered yet (the policy waits for one).
    Waiting {
        /// The server, `host:port`.
        server: String,
        /// 1-based attempt number.
        attempt: u32,
        /// Seconds until the next attempt.
        delay_seconds: f64,
        /// Why the last attempt failed.
        reason: String,
    },
    /// The server never answered: no connection was ever made, and (unless the policy
    /// waits for one) none is tried again; no more events follow.
    Unreachable {
        /// The server, `host:port`.
        server: String,
        /// What to ask the user ([`crate::SourceSpec::server_hint`]).
        hint: &'static str,
        /// Why the last attempt failed.
        reason: String,
    },
}

/// Why a datagram or report was dropped ([`LiveEvent::Dropped`]).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum DropReason {
    /// A UDP datagram that did not come from the server's address (the TCP peer's):
    /// anyone who can reach the client's UDP port could otherwise steer the poses.
    ForeignDatagram {
        /// Where it came from.
        from: IpAddr,
        /// The server's address.
        server: IpAddr,
    },
    /// A report of the tool whose time is older than that of the report delivered
    /// before it on this connection (in UDP mode the first report after a connect may
    /// come over TCP ahead of an older one over UDP): dropped, so that the poses'
    /// times never go backwards.
    OutOfOrder {
        /// How much older, seconds.
        behind_seconds: f64,
    },
    /// An OpenIGTLink message whose body does not match the CRC-64 in its header: a
    /// damaged message, whose numbers cannot be trusted.
    CrcMismatch {
        /// The message type (`TRANSFORM`, `TDATA`, ...).
        message_type: String,
        /// The device name in its header.
        device: String,
        /// The CRC the header states.
        stated: u64,
        /// The CRC of the body as received.
        computed: u64,
    },
}

impl DropReason {
    /// What was dropped, for a count: `UDP datagram(s) from another host than the
    /// server` reads after a number.
    pub fn summary(&self) -> &'static str {
        match self {
            DropReason::ForeignDatagram { .. } => {
                "UDP datagram(s) from another host than the server"
            }
            DropReason::OutOfOrder { .. } => {
                "report(s) older than the one before (time order kept)"
            }
            DropReason::CrcMismatch { .. } => "message(s) failing their CRC check",
        }
    }
}

/// The sentence: what was dropped and why.
impl fmt::Display for DropReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DropReason::ForeignDatagram { from, server } => write!(
                f,
                "dropped a UDP datagram from {from}, which is not the server ({server}); only the server's datagrams are used"
            ),
            DropReason::OutOfOrder { behind_seconds } => write!(
                f,
                "dropped a report {:.1} ms older than the one before it, so that the times never go backwards",
                behind_seconds * 1e3
            ),
            DropReason::CrcMismatch {
                message_type,
                device,
                stated,
                computed,
            } => write!(
                f,
                "dropped a {message_type} message from {device:?}: CRC mismatch (header says {stated:016x}, body gives {computed:016x})"
            ),
        }
    }
}

/// Now, in Unix seconds.
pub(crate) fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}
