//! # pivotcal-live
//!
//! Live pose sources for calibrating while the user pivots: an OpenIGTLink client
//! ([`igtl`]) and a VRPN client ([`vrpn`]), both written from the wire formats, behind
//! one [`LiveSource`] that yields timestamped `Pose<Tool, Tracker>`s of one tool,
//! reconnects when the server goes away (saying so), and stops cleanly on a flag.
//!
//! ```no_run
//! use pivotcal_live::{LiveEvent, LiveSource, ReconnectPolicy, SourceSpec};
//!
//! let mut spec: SourceSpec = "igtl://localhost:18944/StylusToTracker".parse().unwrap();
//! spec.set_reference("ReferenceToTracker").unwrap(); // as ?reference=ReferenceToTracker
//! let mut source = LiveSource::new(spec, ReconnectPolicy::default());
//! let stop = source.stop_flag(); // set it from a Ctrl-C handler
//! for event in source.by_ref().take(1000) {
//!     match event {
//!         LiveEvent::Pose(p) => println!("{} {:?}", p.time, p.in_reference()),
//!         other => eprintln!("{other:?}"),
//!     }
//! }
//! # drop(stop);
//! ```
//!
//! ## How a protocol fits in
//!
//! A protocol is one module (`igtl`, `vrpn`) with a client type that implements
//! [`Protocol`]: it parses the protocol's source strings (its schemes, host, port,
//! options) into its own source type, connects to a server, polls the connection
//! (waiting at most the time it is given) into an [`EventSink`], says goodbye on
//! closing, and describes its peer. [`SourceSpec`] finds the protocol of a source
//! string by its scheme in a registry; [`LiveSource`] drives any registered protocol
//! the same way: connect, poll, reconnect after a delay, close on the stop flag.
//!
//! ## How to add a protocol
//!
//! 1. Write the wire format in a new module, `src/NAME/`, from the protocol's
//!    description, with unit tests on bytes the real implementation sends.
//! 2. Give it a source type (private fields, accessors, and a `Display` that parses
//!    back to the same source) and a client type that implements [`Protocol`]:
//!    - `parse` reads the [`SourceUrl`] (`host_port`, `decode`, `take_parsed`) and
//!      refuses what does not fit with a [`SourceError`] that names the source;
//!    - `connect` uses the shared `net::resolve` and `net::connect_tcp` (which
//!      report a [`ConnectError`] with the protocol, host and port);
//!    - `poll` waits at most its `wait` (set read timeouts through
//!      `net::ReadTimeout`, frame TCP bytes from a `net::ReadBuffer`) and hands every
//!      pose, or why a message holds none, to [`EventSink::pose`]: the sink picks the
//!      tool out of the devices and pairs the reference;
//!    - `close` says goodbye as the protocol does; `peer` names the server.
//!
//!    Its errors are its own `#[non_exhaustive]` enum, whose messages carry the
//!    server, host, port or device they are about.
//! 3. List the client in `PROTOCOLS` in `src/registry.rs`: source strings with its
//!    schemes then parse, and [`LiveSource`] connects to them.
//! 4. Add a fake server that writes the exact wire format to `src/testing.rs` and
//!    implement `testing::FakeServer` for the client (feature `testing`); add the
//!    client to the protocol-generic tests in `tests/protocols.rs`.
#![deny(missing_docs)]

mod event;
#[doc(hidden)]
pub mod fuzzing;
pub mod igtl;
mod live;
mod net;
mod protocol;
mod registry;
mod select;
#[cfg(any(test, feature = "testing"))]
pub mod testing;
mod url;
pub mod vrpn;

pub use event::{DropReason, LiveEvent, LivePose, PairedReference};
pub use live::{LiveSource, ReconnectPolicy};
pub use net::ConnectError;
pub use protocol::{EventSink, Protocol, SourceSpec};
pub use registry::{protocols, source_syntax, Registered};
pub use select::DEFAULT_MAX_REFERENCE_GAP;
pub use url::{SourceError, SourceUrl};
