//! Network plumbing shared by the protocols: resolving and connecting with a timeout,
//! and a read buffer that frames messages across partial reads and read timeouts.

use std::io::{self, ErrorKind, Read};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::Duration;

/// Why a connection to a server could not be opened.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConnectError {
    /// The host name did not resolve.
    #[error("cannot resolve the {protocol} server's host {host:?}: {error}")]
    Resolve {
        /// Protocol name.
        protocol: &'static str,
        /// Host as given.
        host: String,
        /// Port.
        port: u16,
        /// What the resolver said.
        error: io::Error,
    },
    /// The host resolved, but to no address the protocol can use.
    #[error("the {protocol} server's host {host:?} has no {family} address")]
    NoAddress {
        /// Protocol name.
        protocol: &'static str,
        /// Host as given.
        host: String,
        /// Port.
        port: u16,
        /// The address family needed (`IPv4`, or `IP` for any).
        family: &'static str,
    },
    /// No address of the host accepted a TCP connection.
    #[error("cannot connect to the {protocol} server {host}:{port}: {error}")]
    Connect {
        /// Protocol name.
        protocol: &'static str,
        /// Host as given.
        host: String,
        /// Port.
        port: u16,
        /// The error of the last address tried.
        error: io::Error,
    },
}

/// The addresses of `host:port`; only IPv4 ones when `ipv4_only`.
pub(crate) fn resolve(
    protocol: &'static str,
    host: &str,
    port: u16,
    ipv4_only: bool,
) -> Result<Vec<SocketAddr>, ConnectError> {
    let addrs: Vec<SocketAddr> = (host, port)
        .to_socket_addrs()
        .map_err(|error| ConnectError::Resolve {
            protocol,
            host: host.to_string(),
            port,
            error,
        })?
        .filter(|a| !ipv4_only || a.is_ipv4())
        .collect();
    if addrs.is_empty() {
        return Err(ConnectError::NoAddress {
            protocol,
            host: host.to_string(),
            port,
            family: if ipv4_only { "IPv4" } else { "IP" },
        });
    }
    Ok(addrs)
}

/// A TCP connection to the first of `addrs` that accepts within `timeout`, set up for
/// small messages (no Nagle delay) and a bounded write wait.
pub(crate) fn connect_tcp(
    protocol: &'static str,
    host: &str,
    port: u16,
    addrs: &[SocketAddr],
    timeout: Duration,
) -> Result<(TcpStream, SocketAddr), ConnectError> {
    let fail = |error| ConnectError::Connect {
        protocol,
        host: host.to_string(),
        port,
        error,
    };
    let mut last = None;
    for addr in addrs {
        match TcpStream::connect_timeout(addr, timeout) {
            Ok(stream) => {
                stream.set_nodelay(true).map_err(fail)?;
                stream
                    .set_write_timeout(Some(Duration::from_secs(2)))
                    .map_err(fail)?;
                return Ok((stream, *addr));
            }
            Err(e) => last = Some(e),
        }
    }
    Err(fail(last.unwrap_or_else(|| ErrorKind::NotFound.into())))
}

/// The read timeout last set on a socket, so that a poll changes it only when the
/// wait asked for changes.
#[derive(Debug, Default)]
pub(crate) struct ReadTimeout(Option<Duration>);

impl ReadTimeout {
    /// Sets the timeout to `wait` (at least 1 ms: zero would mean "block forever")
    /// through `set` when it differs from the last one set.
    pub(crate) fn apply(
        &mut self,
        wait: Duration,
        set: impl FnOnce(Option<Duration>) -> io::Result<()>,
    ) -> io::Result<()> {
        let wait = wait.max(Duration::from_millis(1));
        if self.0 != Some(wait) {
            set(Some(wait))?;
            self.0 = Some(wait);
        }
        Ok(())
    }
}

/// Bytes read per call.
pub(crate) const CHUNK_SIZE: usize = 64 * 1024;

/// What one read gave.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Fill {
    /// This many bytes arrived (some may have been dropped, see [`ReadBuffer::fill`]).
    Read(usize),
    /// Nothing arrived before the read timeout (or the socket would block).
    Idle,
    /// The peer closed the stream.
    Eof,
}

/// Bytes received and not yet framed into messages.
pub(crate) struct ReadBuffer {
    data: Vec<u8>,
    pos: usize,
    chunk: Box<[u8]>,
}

impl ReadBuffer {
    pub(crate) fn new() -> Self {
        ReadBuffer {
            data: Vec::with_capacity(CHUNK_SIZE),
            pos: 0,
            chunk: vec![0u8; CHUNK_SIZE].into_boxed_slice(),
        }
    }

    /// The bytes not yet consumed.
    pub(crate) fn pending(&self) -> &[u8] {
        &self.data[self.pos..]
    }

    /// Marks the first `n` pending bytes as framed.
    pub(crate) fn consume(&mut self, n: usize) {
        self.pos += n;
        if self.pos == self.data.len() {
            self.data.clear();
            self.pos = 0;
        } else if self.pos > CHUNK_SIZE / 2 && self.pos * 2 > self.data.len() {
            self.data.drain(..self.pos);
            self.pos = 0;
        }
    }

    /// Reads once from `source` (again when interrupted by a signal). The first
    /// `discard` bytes that arrive are dropped without entering the buffer (the rest of
    /// a message being skipped); the others are appended to the pending bytes.
    pub(crate) fn fill(&mut self, source: &mut impl Read, discard: u64) -> io::Result<Fill> {
        loop {
            match source.read(&mut self.chunk) {
                Ok(0) => return Ok(Fill::Eof),
                Ok(n) => {
                    let dropped = (n as u64).min(discard) as usize;
                    self.data.extend_from_slice(&self.chunk[dropped..n]);
                    return Ok(Fill::Read(n));
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    return Ok(Fill::Idle)
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fill_keeps_what_is_not_discarded_and_consume_compacts() {
        let bytes: Vec<u8> = (0..200u8).collect();
        let mut source = &bytes[..];
        let mut b = ReadBuffer::new();
        assert_eq!(b.fill(&mut source, 50).unwrap(), Fill::Read(200));
        assert_eq!(b.pending(), &bytes[50..]);
        b.consume(100);
        assert_eq!(b.pending(), &bytes[150..]);
        b.consume(50);
        assert!(b.pending().is_empty());
        assert_eq!(b.fill(&mut source, 0).unwrap(), Fill::Eof);
    }

    #[test]
    fn unresolvable_and_unusable_hosts_are_told_apart() {
        let e = resolve("Test", "host.invalid", 1, false).unwrap_err();
        assert!(matches!(e, ConnectError::Resolve { .. }), "{e}");
        let e = resolve("Test", "::1", 1, true).unwrap_err();
        assert!(
            matches!(e, ConnectError::NoAddress { family: "IPv4", .. }),
            "{e}"
        );
        assert!(e.to_string().contains("no IPv4 address"), "{e}");
    }
}
