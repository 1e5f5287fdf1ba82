//! The [`Protocol`] trait that each live protocol implements, the [`EventSink`] a
//! protocol reads into, and a source of any protocol ([`SourceSpec`]). It names no
//! protocol, so that every protocol can use it; the registry that maps a source
//! string's scheme to its protocol is `crate::registry`. How to add a protocol is in
//! the crate documentation.

use crate::event::{DropReason, LiveEvent};
use crate::select::Selector;
use crate::url::{SourceError, SourceUrl};
use pivotcal_core::{Pose, SkipReason, Tool, Tracker};
use std::any::Any;
use std::collections::VecDeque;
use std::fmt;
use std::time::Duration;

/// A live protocol: how its sources are written, and a connection to one of its
/// servers that reads poses. [`crate::LiveSource`] drives any protocol listed in the
/// registry (connecting, polling, reconnecting, closing); the protocol only speaks
/// its wire format.
pub trait Protocol: Sized + Send + 'static {
    /// Name in messages, e.g. `OpenIGTLink`.
    const NAME: &'static str;
    /// The schemes of its source strings, in lower case (`igtl` for `igtl://...`).
    const SCHEMES: &'static [&'static str];
    /// How its source strings are written, for help: `igtl://HOST[:PORT][/DEVICE]`.
    const SYNTAX: &'static str;
    /// Source strings that parse, for messages about one that does not.
    const EXAMPLES: &'static [&'static str];
    /// A parsed, validated source.
    type Source: Clone + PartialEq + fmt::Debug + fmt::Display + Send + Sync + 'static;
    /// Why connecting or reading failed; its message is what the user is told.
    type Error: std::error::Error + Send + Sync + 'static;

    /// Parses a source string whose scheme is one of [`Protocol::SCHEMES`]; the
    /// source's `Display` must give back a string that parses to the same source.
    fn parse(url: &mut SourceUrl<'_>) -> Result<Self::Source, SourceError>;

    /// The device whose poses are used, when the source names one (the first, when
    /// it names several).
    fn tool(source: &Self::Source) -> Option<&str>;

    /// Every device whose poses are used, when the source names several (each tool
    /// calibrated on its own); the one of [`Protocol::tool`] otherwise.
    fn tools(source: &Self::Source) -> Vec<String> {
        Self::tool(source).map(str::to_string).into_iter().collect()
    }

    /// The reference device and the largest time gap in seconds to pair with, when
    /// the source pairs one.
    fn reference(source: &Self::Source) -> Option<(&str, f64)> {
        let _ = source;
        None
    }

    /// Pairs the tool with reference device `name`, as the protocol's own source
    /// option does; a protocol that cannot pair refuses (the default).
    fn set_reference(source: &mut Self::Source, name: &str) -> Result<(), SourceError> {
        let _ = name;
        Err(SourceError::ReferenceUnsupported {
            given: source.to_string(),
            protocol: Self::NAME,
        })
    }

    /// What to ask a user whose server never answered, naming the servers that speak
    /// the protocol (a question ending in `?`).
    const SERVER_HINT: &'static str = "is the server running, on that port?";

    /// The server's address as people write it, `host:port`.
    fn address(source: &Self::Source) -> String {
        source.to_string()
    }

    /// Connects to the source's server, giving up after about `timeout`.
    fn connect(source: &Self::Source, timeout: Duration) -> Result<Self, Self::Error>;

    /// Reads what arrived, waiting at most about `wait` for the first bytes, and
    /// puts the resulting poses, skipped messages and notices into `sink`. An error
    /// ends the connection; everything read before it is in `sink`.
    fn poll(&mut self, wait: Duration, sink: &mut EventSink) -> Result<(), Self::Error>;

    /// Says goodbye to the server, as the protocol does, and closes the connection.
    fn close(&mut self);

    /// Who this is connected to, for "connected to ..." messages: the protocol's
    /// name, the server's address, and the transport when it has a choice.
    fn peer(&self) -> &str;
}

/// Where a protocol's [`Protocol::poll`] puts what it read: poses go through the
/// source's device selection (the tool picked out of the devices of the stream,
/// paired with the reference when there is one), notices straight to the queue.
pub struct EventSink {
    selector: Selector,
    events: VecDeque<LiveEvent>,
}

impl EventSink {
    /// An empty sink that selects the poses `spec` asks for.
    pub fn new(spec: &SourceSpec) -> Self {
        let (reference, max_gap) = match (spec.reference(), spec.max_gap()) {
            (Some(r), Some(gap)) => (Some(r.to_string()), gap),
            _ => (None, 0.0),
        };
        EventSink {
            selector: Selector::new(spec.tools(), reference, max_gap),
            events: VecDeque::new(),
        }
    }

    /// One device's pose at `time` (seconds: the sender's timestamp when it sent one,
    /// otherwise `received`), received at `received` (Unix seconds), or why the
    /// message holds none.
    #[inline]
    pub fn pose(
        &mut self,
        device: &str,
        time: f64,
        received: f64,
        pose: Result<Pose<Tool, Tracker>, SkipReason>,
    ) {
        self.selector
            .offer(device, time, received, pose, &mut self.events);
    }

    /// Something the user should know.
    pub fn notice(&mut self, message: String) {
        self.events.push_back(LiveEvent::Notice(message));
    }

    /// A datagram or report dropped before it could be used.
    pub fn dropped(&mut self, reason: DropReason) {
        self.events.push_back(LiveEvent::Dropped(reason));
    }

    /// The oldest event not yet taken.
    pub fn pop(&mut self) -> Option<LiveEvent> {
        self.events.pop_front()
    }

    /// The device whose poses are used, once known.
    pub fn tool(&self) -> Option<&str> {
        self.selector.tool()
    }

    pub(crate) fn push(&mut self, event: LiveEvent) {
        self.events.push_back(event);
    }

    /// A new connection: a reference pose of the last one must not be paired (tool
    /// poses the last one left waiting for a reference pose are pushed first).
    pub(crate) fn connected(&mut self) {
        self.selector.reset(&mut self.events);
    }

    /// The connection ended: tool poses waiting for a reference pose are pushed with
    /// what is known.
    pub(crate) fn disconnected(&mut self) {
        self.selector.flush(&mut self.events);
    }
}

/// A connection of any protocol, as [`crate::LiveSource`] drives it.
pub(crate) trait Connection: Send {
    fn poll(&mut self, wait: Duration, sink: &mut EventSink) -> Result<(), String>;
    fn close(&mut self);
    fn peer(&self) -> &str;
}

impl<P: Protocol> Connection for P {
    fn poll(&mut self, wait: Duration, sink: &mut EventSink) -> Result<(), String> {
        Protocol::poll(self, wait, sink).map_err(|e| e.to_string())
    }

    fn close(&mut self) {
        Protocol::close(self)
    }

    fn peer(&self) -> &str {
        Protocol::peer(self)
    }
}

/// A source of any protocol, as [`SourceSpec`] holds it.
pub(crate) trait AnySource: fmt::Debug + fmt::Display + Send + Sync {
    fn protocol(&self) -> &'static str;
    fn tool(&self) -> Option<&str>;
    fn tools(&self) -> Vec<String>;
    fn reference(&self) -> Option<(&str, f64)>;
    fn set_reference(&mut self, name: &str) -> Result<(), SourceError>;
    fn connect(&self, timeout: Duration) -> Result<Box<dyn Connection>, String>;
    fn address(&self) -> String;
    fn server_hint(&self) -> &'static str;
    fn boxed_clone(&self) -> Box<dyn AnySource>;
    /// The protocol's own source type, to downcast.
    fn as_any(&self) -> &dyn Any;
    fn same_as(&self, other: &dyn Any) -> bool;
}

/// A source of protocol `P`.
struct Typed<P: Protocol>(P::Source);

impl<P: Protocol> AnySource for Typed<P> {
    fn protocol(&self) -> &'static str {
        P::NAME
    }

    fn tool(&self) -> Option<&str> {
        P::tool(&self.0)
    }

    fn tools(&self) -> Vec<String> {
        P::tools(&self.0)
    }

    fn reference(&self) -> Option<(&str, f64)> {
        P::reference(&self.0)
    }

    fn set_reference(&mut self, name: &str) -> Result<(), SourceError> {
        P::set_reference(&mut self.0, name)
    }

    fn connect(&self, timeout: Duration) -> Result<Box<dyn Connection>, String> {
        match P::connect(&self.0, timeout) {
            Ok(c) => Ok(Box::new(c)),
            Err(e) => Err(e.to_string()),
        }
    }

    fn address(&self) -> String {
        P::address(&self.0)
    }

    fn server_hint(&self) -> &'static str {
        P::SERVER_HINT
    }

    fn boxed_clone(&self) -> Box<dyn AnySource> {
        Box::new(Typed::<P>(self.0.clone()))
    }

    fn as_any(&self) -> &dyn Any {
        &self.0
    }

    fn same_as(&self, other: &dyn Any) -> bool {
        other.downcast_ref::<P::Source>() == Some(&self.0)
    }
}

impl<P: Protocol> fmt::Debug for Typed<P> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(&self.0, f)
    }
}

impl<P: Protocol> fmt::Display for Typed<P> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.0, f)
    }
}

/// A parsed, validated source of any protocol. Made by parsing a source string
/// (`"igtl://localhost/StylusToTracker".parse()`); [`SourceSpec::set_reference`] is
/// the only change it allows afterwards.
pub struct SourceSpec(Box<dyn AnySource>);

impl SourceSpec {
    /// The protocol's name: `OpenIGTLink`, `VRPN`.
    pub fn protocol(&self) -> &'static str {
        self.0.protocol()
    }

    /// The device whose poses are used, when the source names it (a VRPN source
    /// always does: `Tracker0 sensor 0`); otherwise the first device seen is used.
    pub fn tool(&self) -> Option<&str> {
        self.0.tool()
    }

    /// Every device whose poses are used: several where the source names a list
    /// (`igtl://host/StylusToTracker,PointerToTracker`, `vrpn://Tracker0@host?sensor=0,1`),
    /// each to be calibrated on its own; one, or none (the first device seen), otherwise.
    pub fn tools(&self) -> Vec<String> {
        self.0.tools()
    }

    /// The moving reference each tool pose is paired with, when there is one.
    pub fn reference(&self) -> Option<&str> {
        self.0.reference().map(|(name, _)| name)
    }

    /// The largest time gap, in seconds, between a tool pose and the reference pose it
    /// is paired with; `None` when no reference is paired.
    pub fn max_gap(&self) -> Option<f64> {
        self.0.reference().map(|(_, gap)| gap)
    }

    /// Pairs each tool pose with the latest pose of device `name`, exactly as
    /// `?reference=NAME` in an OpenIGTLink source does (same pairing, same largest
    /// gap). Naming the reference the source already names is no change; a protocol
    /// that cannot pair a reference (VRPN), a different reference than the source's,
    /// or the tool itself are refused.
    pub fn set_reference(&mut self, name: &str) -> Result<(), SourceError> {
        self.0.set_reference(name)
    }

    /// The protocol's own view of the source (host, port, options), when it is a
    /// source of protocol `P`: `spec.source::<pivotcal_live::igtl::IgtlClient>()`.
    pub fn source<P: Protocol>(&self) -> Option<&P::Source> {
        self.0.as_any().downcast_ref::<P::Source>()
    }

    /// The server's address, `host:port` (an IPv6 address in brackets).
    pub fn address(&self) -> String {
        self.0.address()
    }

    /// What to ask a user whose server never answered: whether the servers that speak
    /// this protocol are running, on that port.
    pub fn server_hint(&self) -> &'static str {
        self.0.server_hint()
    }

    /// Parses a source string of protocol `P` (its scheme is one of `P`'s).
    pub(crate) fn parse_as<P: Protocol>(
        url: &mut SourceUrl<'_>,
    ) -> Result<SourceSpec, SourceError> {
        Ok(SourceSpec(Box::new(Typed::<P>(P::parse(url)?))))
    }

    /// Connects to the source's server within `timeout`.
    pub(crate) fn connect(&self, timeout: Duration) -> Result<Box<dyn Connection>, String> {
        self.0.connect(timeout)
    }
}

impl Clone for SourceSpec {
    fn clone(&self) -> Self {
        SourceSpec(self.0.boxed_clone())
    }
}

impl PartialEq for SourceSpec {
    fn eq(&self, other: &Self) -> bool {
        self.0.same_as(other.0.as_any())
    }
}

impl fmt::Debug for SourceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_tuple("SourceSpec").field(&self.0).finish()
    }
}

/// The canonical source string: parsing it gives the same source.
impl fmt::Display for SourceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.0, f)
    }
}
