//! OpenIGTLink client, written from the protocol description and checked against the
//! reference implementation (`libOpenIGTLink`) and pyigtl.
//!
//! [`crc`] and [`header`] are the wire primitives, [`body`] the message contents,
//! [`reader`] the framing of a byte stream, and [`client`] the TCP client that turns
//! messages into poses of one tool.

pub mod body;
pub mod client;
pub mod crc;
pub mod header;
pub mod reader;

pub use body::{encode_message, Body, Content, TrackingElement};
pub use client::{IgtlClient, IgtlOptions};
pub use header::{Header, HEADER_SIZE};
pub use reader::{Item, MessageReader, StreamError};

/// Default OpenIGTLink port (3D Slicer, PLUS Server).
pub const DEFAULT_PORT: u16 = 18944;
