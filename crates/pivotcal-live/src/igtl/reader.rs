//! Framing of an OpenIGTLink byte stream into messages, robust to what a network and
//! a buggy peer can do: partial reads and read timeouts (the reader resumes where it
//! stopped), unknown types (skipped by their body size, never allocated), CRC
//! mismatches (dropped and counted), absurd body sizes (refused before allocating),
//! garbage (refused with a clear message: OpenIGTLink has no resynchronisation marker,
//! so the connection must be re-established).

use super::body::{decode_body, Body, BodyError};
use super::crc::crc64;
use super::header::{Header, HeaderError, HEADER_SIZE};
use crate::net::{Fill, ReadBuffer};
use std::io::Read;

/// Largest body accepted for a type this client decodes (TRANSFORM, POSITION, TDATA):
/// 1 MiB holds a TDATA of 15,000 tools. A larger claim is corruption, refused without
/// allocating it.
pub const MAX_DECODED_BODY: u64 = 1 << 20;

/// Largest body skipped for other types (IMAGE volumes can be hundreds of MiB). Skipped
/// bodies are read through a small buffer, never allocated; a claim beyond this bound is
/// taken as corruption.
pub const MAX_SKIPPED_BODY: u64 = 1 << 32;

/// Message types whose bodies are decoded.
pub const DECODED_TYPES: [&str; 3] = ["TRANSFORM", "POSITION", "TDATA"];

/// One framed message, or what happened to it.
#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    /// A message of a decoded type whose CRC matched.
    Message {
        /// The header.
        header: Header,
        /// The decoded body.
        body: Body,
    },
    /// A message of another type, skipped by its body size.
    Skipped {
        /// Its header.
        header: Header,
    },
    /// The CRC did not match: the message was dropped.
    CrcMismatch {
        /// The header.
        header: Header,
        /// The CRC of the bytes received.
        computed: u64,
    },
    /// The CRC matched but the body does not fit its type's layout.
    Undecodable {
        /// The header.
        header: Header,
        /// What is wrong.
        error: BodyError,
    },
}

/// Why the stream cannot go on. Everything before it was delivered.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StreamError {
    /// The peer closed the connection between two messages.
    #[error("the server closed the connection")]
    Closed,
    /// The peer closed the connection in the middle of a message.
    #[error("the connection closed in the middle of a message ({context}: {got} of {needed} bytes received); that message is lost, all before it were kept")]
    Truncated {
        /// Header or which message's body.
        context: String,
        /// Bytes received.
        got: u64,
        /// Bytes the message needed.
        needed: u64,
    },
    /// 58 bytes that are not a header: garbage or a stream out of step.
    #[error("garbage in the stream: {0}")]
    BadHeader(#[from] HeaderError),
    /// A body size beyond the sane bound.
    #[error("a {type_name} message from device {device:?} claims a body of {size} bytes (limit {limit}); refused as corrupt")]
    BodyTooLarge {
        /// Message type.
        type_name: String,
        /// Device name.
        device: String,
        /// Claimed size.
        size: u64,
        /// The bound.
        limit: u64,
    },
    /// A socket error.
    #[error("network error: {0}")]
    Io(#[from] std::io::Error),
}

/// Counters of what the reader saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Messages of decoded types delivered.
    pub messages: u64,
    /// Messages of other types skipped.
    pub skipped: u64,
    /// Messages dropped for a CRC mismatch.
    pub crc_errors: u64,
    /// Messages whose body did not fit the layout.
    pub undecodable: u64,
    /// Bytes read.
    pub bytes: u64,
}

enum State {
    Header,
    Body(Header),
    Skip { header: Header, remaining: u64 },
}

/// Frames messages from any byte source (a `TcpStream` with a read timeout, a file, a
/// byte slice in tests).
pub struct MessageReader<R> {
    inner: R,
    buf: ReadBuffer,
    state: State,
    stats: Stats,
}

impl<R: Read> MessageReader<R> {
    /// A reader over `inner`.
    pub fn new(inner: R) -> Self {
        MessageReader {
            inner,
            buf: ReadBuffer::new(),
            state: State::Header,
            stats: Stats::default(),
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// The underlying source (to write requests to a socket).
    pub fn get_mut(&mut self) -> &mut R {
        &mut self.inner
    }

    /// The next item from what is already buffered, without reading.
    pub fn poll_buffered(&mut self) -> Result<Option<Item>, StreamError> {
        loop {
            match std::mem::replace(&mut self.state, State::Header) {
                State::Header => {
                    let Some(raw) = self.buf.pending().first_chunk::<HEADER_SIZE>() else {
                        return Ok(None);
                    };
                    let header = Header::decode(raw)?;
                    self.buf.consume(HEADER_SIZE);
                    let decoded = DECODED_TYPES.contains(&header.type_name.as_str());
                    let limit = if decoded {
                        MAX_DECODED_BODY
                    } else {
                        MAX_SKIPPED_BODY
                    };
                    if header.body_size > limit {
                        return Err(StreamError::BodyTooLarge {
                            type_name: header.type_name,
                            device: header.device_name,
                            size: header.body_size,
                            limit,
                        });
                    }
                    self.state = if decoded {
                        State::Body(header)
                    } else {
                        let remaining = header.body_size;
                        State::Skip { header, remaining }
                    };
                }
                State::Body(header) => {
                    let n = header.body_size as usize;
                    let Some(body) = self.buf.pending().get(..n) else {
                        self.state = State::Body(header);
                        return Ok(None);
                    };
                    let computed = crc64(body);
                    let item = if computed != header.crc {
                        self.stats.crc_errors += 1;
                        Item::CrcMismatch { header, computed }
                    } else {
                        match decode_body(&header, body) {
                            Ok(body) => {
                                self.stats.messages += 1;
                                Item::Message { header, body }
                            }
                            Err(error) => {
                                self.stats.undecodable += 1;
                                Item::Undecodable { header, error }
                            }
                        }
                    };
                    self.buf.consume(n);
                    return Ok(Some(item));
                }
                State::Skip { header, remaining } => {
                    let take = (self.buf.pending().len() as u64).min(remaining) as usize;
                    self.buf.consume(take);
                    let remaining = remaining - take as u64;
                    if remaining > 0 {
                        self.state = State::Skip { header, remaining };
                        return Ok(None);
                    }
                    self.stats.skipped += 1;
                    return Ok(Some(Item::Skipped { header }));
                }
            }
        }
    }

    /// The next item. `Ok(None)` means no whole message is there yet and the source
    /// timed out or would block: call again (after checking a stop flag).
    pub fn poll(&mut self) -> Result<Option<Item>, StreamError> {
        loop {
            if let Some(item) = self.poll_buffered()? {
                return Ok(Some(item));
            }
            // The rest of a skipped body is dropped as it arrives: it never enters the
            // buffer.
            let skipping = match self.state {
                State::Skip { remaining, .. } => remaining,
                _ => 0,
            };
            match self.buf.fill(&mut self.inner, skipping)? {
                Fill::Read(n) => {
                    self.stats.bytes += n as u64;
                    if let State::Skip { remaining, .. } = &mut self.state {
                        *remaining -= (n as u64).min(*remaining);
                    }
                }
                Fill::Idle => return Ok(None),
                Fill::Eof => return Err(self.eof_error()),
            }
        }
    }

    fn eof_error(&self) -> StreamError {
        let have = self.buf.pending().len() as u64;
        match &self.state {
            State::Header if have == 0 => StreamError::Closed,
            State::Header => StreamError::Truncated {
                context: "message header".into(),
                got: have,
                needed: HEADER_SIZE as u64,
            },
            State::Body(h) => StreamError::Truncated {
                context: format!("{} body from {:?}", h.type_name, h.device_name),
                got: have,
                needed: h.body_size,
            },
            State::Skip { header, remaining } => StreamError::Truncated {
                context: format!(
                    "skipped {} body from {:?}",
                    header.type_name, header.device_name
                ),
                got: header.body_size - remaining,
                needed: header.body_size,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::igtl::body::{encode_message, transform_content, Content};
    use std::io::ErrorKind;

    const IDENT: [f32; 12] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 2.0, 3.0];

    /// Yields its bytes in small pieces, with a "timeout" between pieces.
    struct Trickle {
        data: Vec<u8>,
        at: usize,
        step: usize,
        tick: bool,
    }
    impl Read for Trickle {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            self.tick = !self.tick;
            if self.tick {
                return Err(ErrorKind::WouldBlock.into());
            }
            let n = self.step.min(buf.len()).min(self.data.len() - self.at);
            buf[..n].copy_from_slice(&self.data[self.at..self.at + n]);
            self.at += n;
            Ok(n)
        }
    }

    fn all(r: &mut MessageReader<impl Read>) -> (Vec<Item>, StreamError) {
        let mut items = Vec::new();
        loop {
            match r.poll() {
                Ok(Some(i)) => items.push(i),
                Ok(None) => continue,
                Err(e) => return (items, e),
            }
        }
    }

    fn transform(device: &str) -> Vec<u8> {
        encode_message(1, "TRANSFORM", device, 0.0, &transform_content(&IDENT), &[])
    }

    #[test]
    fn frames_across_partial_reads_and_timeouts() {
        let mut bytes = transform("A");
        bytes.extend(encode_message(
            1,
            "IMAGE",
            "Img",
            0.0,
            &vec![7u8; 5000],
            &[],
        ));
        bytes.extend(transform("B"));
        let mut r = MessageReader::new(Trickle {
            data: bytes,
            at: 0,
            step: 7,
            tick: false,
        });
        let (items, end) = all(&mut r);
        assert!(matches!(end, StreamError::Closed), "{end}");
        assert_eq!(items.len(), 3);
        assert!(
            matches!(&items[0], Item::Message { header, body } if header.device_name == "A" && matches!(body.content, Content::Transform(_)))
        );
        assert!(matches!(&items[1], Item::Skipped { header } if header.type_name == "IMAGE"));
        assert!(matches!(&items[2], Item::Message { header, .. } if header.device_name == "B"));
        assert_eq!(r.stats().skipped, 1);
        assert_eq!(r.stats().messages, 2);
    }

    #[test]
    fn crc_mismatch_is_dropped_and_counted_and_the_stream_goes_on() {
        let mut bad = transform("A");
        let last = bad.len() - 1;
        bad[last] ^= 0x40;
        let mut bytes = bad;
        bytes.extend(transform("B"));
        let mut r = MessageReader::new(&bytes[..]);
        let (items, end) = all(&mut r);
        assert!(matches!(end, StreamError::Closed));
        assert!(matches!(&items[0], Item::CrcMismatch { header, .. } if header.device_name == "A"));
        assert!(matches!(&items[1], Item::Message { header, .. } if header.device_name == "B"));
        assert_eq!(r.stats().crc_errors, 1);
    }

    #[test]
    fn truncated_message_keeps_what_came_before() {
        let mut bytes = transform("A");
        let second = transform("B");
        bytes.extend_from_slice(&second[..70]);
        let mut r = MessageReader::new(&bytes[..]);
        let (items, end) = all(&mut r);
        assert_eq!(items.len(), 1);
        match end {
            StreamError::Truncated { got, needed, .. } => assert_eq!((got, needed), (12, 48)),
            e => panic!("{e}"),
        }
        let mut r = MessageReader::new(&second[..30]);
        let (_, end) = all(&mut r);
        assert!(matches!(
            end,
            StreamError::Truncated {
                got: 30,
                needed: 58,
                ..
            }
        ));
    }

    #[test]
    fn huge_body_claim_is_refused_before_allocating() {
        let mut msg = transform("A");
        msg[42..50].copy_from_slice(&(u64::MAX / 2).to_be_bytes());
        let mut r = MessageReader::new(&msg[..]);
        let (items, end) = all(&mut r);
        assert!(items.is_empty());
        assert!(
            matches!(end, StreamError::BodyTooLarge { size, .. } if size == u64::MAX / 2),
            "{end}"
        );
        // A skipped type may be large, but not absurd.
        let mut msg = encode_message(1, "IMAGE", "I", 0.0, &[], &[]);
        msg[42..50].copy_from_slice(&(1u64 << 40).to_be_bytes());
        let (_, end) = all(&mut MessageReader::new(&msg[..]));
        assert!(matches!(end, StreamError::BodyTooLarge { .. }));
    }

    #[test]
    fn garbage_is_refused_with_a_message() {
        let mut bytes = transform("A");
        bytes.extend((0..200u32).map(|i| (i * 37 + 11) as u8));
        let mut r = MessageReader::new(&bytes[..]);
        let (items, end) = all(&mut r);
        assert_eq!(items.len(), 1);
        assert!(matches!(end, StreamError::BadHeader(_)));
        assert!(end.to_string().contains("garbage"));
    }
}
