//! OpenIGTLink, written from the protocol description and checked against the
//! reference implementation (`libOpenIGTLink`) and pyigtl.
//!
//! [`crc`] and [`header`] are the wire primitives, [`body`] the message contents and
//! [`reader`] the framing of a byte stream; [`IgtlClient`] is the TCP client that
//! turns messages into poses of one tool, for sources written [`IgtlSource`]'s way;
//! [`send_transform`] sends one TRANSFORM (a calibration) to a server.

pub mod body;
mod client;
pub mod crc;
pub mod header;
pub mod reader;
mod send;
mod source;

pub use client::{IgtlClient, IgtlError};
pub use send::{send_transform, Destination, SendError, DEFAULT_TRANSFORM_NAME};
pub use source::IgtlSource;

/// Default OpenIGTLink port (3D Slicer, PLUS Server).
pub const DEFAULT_PORT: u16 = 18944;
