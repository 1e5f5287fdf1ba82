//! Source strings: the URL-like strings every live subcommand takes. The scheme picks
//! the protocol (through the registry of [`crate::protocol`]); the protocol parses the
//! rest.
//!
//! - `igtl://HOST[:PORT][/DEVICE][?reference=DEVICE&max_gap=S&resolution=MS]`
//!   (default port 18944). DEVICE is the OpenIGTLink device name of TRANSFORM and
//!   POSITION messages, or the element name inside TDATA messages; `%20` and other
//!   percent escapes are decoded (TDATA names often hold spaces).
//! - `vrpn://TRACKER@HOST[:PORT][?sensor=N]` (default port 3883, sensor 0), e.g.
//!   `vrpn://Tracker0@localhost`; a number in place of the tracker name picks that
//!   sensor of `Tracker0` (`vrpn://1@localhost`). `vrpn+tcp://` forces a TCP-only
//!   connection instead of VRPN's default UDP mode.

use crate::protocol::{by_scheme, examples, known_schemes, AnySource, Connection, Protocol};
use std::fmt;
use std::str::FromStr;
use std::time::Duration;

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

impl FromStr for SourceSpec {
    type Err = SourceError;

    fn from_str(given: &str) -> Result<Self, SourceError> {
        let text = given.trim();
        let owned = || given.to_string();
        let (scheme, rest) = text
            .split_once("://")
            .ok_or_else(|| SourceError::NoScheme { given: owned() })?;
        let scheme = scheme.to_ascii_lowercase();
        let protocol = by_scheme(&scheme).ok_or_else(|| SourceError::UnknownScheme {
            given: owned(),
            scheme: scheme.clone(),
        })?;
        let (body, query) = rest.split_once('?').unwrap_or((rest, ""));
        let mut url = SourceUrl {
            given,
            scheme,
            body,
            options: Vec::new(),
        };
        for item in query.split('&').filter(|p| !p.is_empty()) {
            let (key, value) =
                item.split_once('=')
                    .ok_or_else(|| SourceError::OptionWithoutValue {
                        given: owned(),
                        item: item.to_string(),
                    })?;
            if url.options.iter().any(|(k, _)| *k == key) {
                return Err(SourceError::OptionTwice {
                    given: owned(),
                    option: key.to_string(),
                });
            }
            let value = url.decode(value)?;
            url.options.push((key, value));
        }
        let source = (protocol.parse)(&mut url)?;
        if let Some((option, _)) = url.options.first() {
            return Err(SourceError::UnknownOption {
                given: owned(),
                protocol: protocol.name(),
                option: option.to_string(),
            });
        }
        Ok(SourceSpec(source))
    }
}

/// A source string that cannot be used, or a change a source cannot take.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SourceError {
    /// No `SCHEME://` at the start.
    #[error(
        "bad source {given:?}: no scheme ({}); for example {}",
        known_schemes(),
        examples()
    )]
    NoScheme {
        /// The source as given.
        given: String,
    },
    /// A scheme no protocol answers to.
    #[error(
        "bad source {given:?}: unknown scheme {scheme:?} (known: {}); for example {}",
        known_schemes(),
        examples()
    )]
    UnknownScheme {
        /// The source as given.
        given: String,
        /// The scheme, in lower case.
        scheme: String,
    },
    /// Nothing where the host should be.
    #[error("bad source {given:?}: no host")]
    NoHost {
        /// The source as given.
        given: String,
    },
    /// A host that cannot be read (an IPv6 address without its `]`, or text after it).
    #[error("bad source {given:?}: cannot read the host {host:?} (an IPv6 address goes in brackets: [::1]:18944)")]
    BadHost {
        /// The source as given.
        given: String,
        /// The host part.
        host: String,
    },
    /// A port that is not a number from 1 to 65535.
    #[error("bad source {given:?}: port {port:?} is not a number from 1 to 65535")]
    BadPort {
        /// The source as given.
        given: String,
        /// The port as written.
        port: String,
    },
    /// A `%` escape that is not two hex digits, or escapes that do not form UTF-8.
    #[error("bad source {given:?}: bad % escape in {text:?} (a % goes with two hex digits of a UTF-8 byte, e.g. %20 for a space)")]
    BadEscape {
        /// The source as given.
        given: String,
        /// The part with the escape.
        text: String,
    },
    /// A query item without `=`.
    #[error("bad source {given:?}: query item {item:?} has no =")]
    OptionWithoutValue {
        /// The source as given.
        given: String,
        /// The item.
        item: String,
    },
    /// An option given twice.
    #[error("bad source {given:?}: option {option:?} is given twice")]
    OptionTwice {
        /// The source as given.
        given: String,
        /// The option.
        option: String,
    },
    /// An option the protocol does not take.
    #[error("bad source {given:?}: unknown option {option:?} for a {protocol} source")]
    UnknownOption {
        /// The source as given.
        given: String,
        /// The protocol.
        protocol: &'static str,
        /// The option.
        option: String,
    },
    /// An option's value that does not fit it.
    #[error("bad source {given:?}: {option}={value:?} is not {expected}")]
    BadValue {
        /// The source as given.
        given: String,
        /// The option.
        option: &'static str,
        /// The value.
        value: String,
        /// What it should be.
        expected: &'static str,
    },
    /// The reference named is the tool itself.
    #[error("bad source {given:?}: the reference {device:?} is the tool itself")]
    ReferenceIsTool {
        /// The source.
        given: String,
        /// The device named as both.
        device: String,
    },
    /// A reference asked of a protocol that cannot pair one.
    #[error("source {given:?}: {protocol} sources cannot pair the tool with a reference")]
    ReferenceUnsupported {
        /// The source.
        given: String,
        /// The protocol.
        protocol: &'static str,
    },
    /// A reference asked of a source that already names another.
    #[error("source {given:?} already pairs the tool with {named:?}, not {requested:?}")]
    ReferenceConflict {
        /// The source.
        given: String,
        /// The reference the source names.
        named: String,
        /// The reference asked for.
        requested: String,
    },
    /// A VRPN source with nothing before the `@`.
    #[error("bad source {given:?}: no tracker name before the @")]
    NoTracker {
        /// The source as given.
        given: String,
    },
    /// A VRPN source with the tracker after a `/`.
    #[error("bad source {given:?}: a VRPN source names the tracker before the @ (vrpn://Tracker0@host), not after a /")]
    TrackerAfterSlash {
        /// The source as given.
        given: String,
    },
    /// A VRPN sensor given both as the name and as `?sensor=`.
    #[error("bad source {given:?}: the sensor is given twice (before the @ and as ?sensor=)")]
    SensorTwice {
        /// The source as given.
        given: String,
    },
}

/// A source string split for its protocol's parser: the scheme, the part between
/// `://` and `?`, and the decoded `?key=value` options. Options the parser does not
/// take are refused as unknown once it returns.
pub struct SourceUrl<'a> {
    given: &'a str,
    scheme: String,
    body: &'a str,
    options: Vec<(&'a str, String)>,
}

impl<'a> SourceUrl<'a> {
    /// The source string as given (for errors).
    pub fn given(&self) -> &'a str {
        self.given
    }

    /// The scheme, in lower case.
    pub fn scheme(&self) -> &str {
        &self.scheme
    }

    /// What lies between `://` and `?`, not yet decoded.
    pub fn body(&self) -> &'a str {
        self.body
    }

    /// Takes option `key`'s decoded value.
    pub fn take(&mut self, key: &str) -> Option<String> {
        let i = self.options.iter().position(|(k, _)| *k == key)?;
        Some(self.options.remove(i).1)
    }

    /// Takes option `key` as a `T` that passes `valid`; anything else is a
    /// [`SourceError::BadValue`] that says it should be `expected`.
    pub fn take_parsed<T: FromStr>(
        &mut self,
        key: &'static str,
        expected: &'static str,
        valid: impl Fn(&T) -> bool,
    ) -> Result<Option<T>, SourceError> {
        let Some(value) = self.take(key) else {
            return Ok(None);
        };
        match value.parse::<T>() {
            Ok(v) if valid(&v) => Ok(Some(v)),
            _ => Err(SourceError::BadValue {
                given: self.given.to_string(),
                option: key,
                value,
                expected,
            }),
        }
    }

    /// `text` with its `%` escapes decoded.
    pub fn decode(&self, text: &str) -> Result<String, SourceError> {
        percent_decode(text).ok_or_else(|| SourceError::BadEscape {
            given: self.given.to_string(),
            text: text.to_string(),
        })
    }

    /// Host and port from `HOST[:PORT]` or `[IPv6][:PORT]`.
    pub fn host_port(&self, text: &str, default_port: u16) -> Result<(String, u16), SourceError> {
        let bad_host = || SourceError::BadHost {
            given: self.given.to_string(),
            host: text.to_string(),
        };
        let (host, port) = if let Some(rest) = text.strip_prefix('[') {
            let (host, after) = rest.split_once(']').ok_or_else(bad_host)?;
            let port = match after.strip_prefix(':') {
                Some(p) => Some(p),
                None if after.is_empty() => None,
                None => return Err(bad_host()),
            };
            (host, port)
        } else {
            match text.rsplit_once(':') {
                Some((h, p)) => (h, Some(p)),
                None => (text, None),
            }
        };
        if host.is_empty() {
            return Err(SourceError::NoHost {
                given: self.given.to_string(),
            });
        }
        let port =
            match port {
                None => default_port,
                Some(p) => p.parse::<u16>().ok().filter(|&p| p > 0).ok_or_else(|| {
                    SourceError::BadPort {
                        given: self.given.to_string(),
                        port: p.to_string(),
                    }
                })?,
            };
        Ok((host.to_string(), port))
    }
}

fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = s.get(i + 1..i + 3)?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// `s` with every byte but letters, digits and `-._~` percent-escaped, so that it
/// reads back the same in any part of a source string.
pub(crate) fn percent_encode(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for &b in s.as_bytes() {
        if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

/// `host:port`, with an IPv6 address in brackets.
pub(crate) fn host_port(host: &str, port: u16) -> String {
    if host.contains(':') {
        format!("[{host}]:{port}")
    } else {
        format!("{host}:{port}")
    }
}

/// Writes `host:port`, with an IPv6 address in brackets.
pub(crate) fn write_host_port(f: &mut fmt::Formatter<'_>, host: &str, port: u16) -> fmt::Result {
    if host.contains(':') {
        write!(f, "[{host}]:{port}")
    } else {
        write!(f, "{host}:{port}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::igtl::IgtlClient;
    use crate::vrpn::{Mode, VrpnClient};

    fn p(s: &str) -> SourceSpec {
        s.parse().unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn igtl_forms() {
        let spec = p("igtl://localhost");
        let s = spec.source::<IgtlClient>().unwrap();
        assert_eq!(
            (s.host(), s.port(), s.device(), s.reference()),
            ("localhost", 18944, None, None)
        );
        assert_eq!((s.max_gap(), s.resolution_ms()), (0.1, 0));
        assert_eq!(spec.protocol(), "OpenIGTLink");
        assert!(spec.source::<VrpnClient>().is_none());
        let spec = p("igtl://10.0.0.5:18945/Channel%201?resolution=20");
        let s = spec.source::<IgtlClient>().unwrap();
        assert_eq!(
            (s.host(), s.port(), s.device(), s.resolution_ms()),
            ("10.0.0.5", 18945, Some("Channel 1"), 20)
        );
        assert_eq!(spec.tool(), Some("Channel 1"));
        let spec = p("igtl://host/StylusToTracker?reference=ReferenceToTracker&max_gap=0.05");
        assert_eq!(spec.tool(), Some("StylusToTracker"));
        assert_eq!(spec.reference(), Some("ReferenceToTracker"));
        assert_eq!(spec.max_gap(), Some(0.05));
        let spec = p("igtl://[::1]:5000/X");
        let s = spec.source::<IgtlClient>().unwrap();
        assert_eq!((s.host(), s.port()), ("::1", 5000));
        // No reference, no pairing gap.
        assert_eq!(p("igtl://h/X?max_gap=0.05").max_gap(), None);
    }

    #[test]
    fn vrpn_forms() {
        let spec = p("vrpn://Tracker0@localhost");
        let s = spec.source::<VrpnClient>().unwrap();
        assert_eq!(
            (s.host(), s.port(), s.tracker(), s.sensor(), s.mode()),
            ("localhost", 3883, "Tracker0", 0, Mode::Udp)
        );
        assert_eq!(spec.tool(), Some("Tracker0 sensor 0"));
        assert_eq!((spec.reference(), spec.max_gap()), (None, None));
        let spec = p("vrpn+tcp://Wand@host:4000?sensor=2");
        let s = spec.source::<VrpnClient>().unwrap();
        assert_eq!(
            (s.tracker(), s.sensor(), s.mode(), s.port()),
            ("Wand", 2, Mode::TcpOnly, 4000)
        );
        let spec = p("vrpn://3@host");
        let s = spec.source::<VrpnClient>().unwrap();
        assert_eq!((s.tracker(), s.sensor()), ("Tracker0", 3));
        assert_eq!(p("VRPN://host").tool(), Some("Tracker0 sensor 0"));
    }

    #[test]
    fn display_round_trips() {
        for s in [
            "igtl://h:1/Channel%201?reference=Ref",
            "igtl://h:1/A%3FB%26C?reference=R%20%25&max_gap=0.25&resolution=10",
            "igtl://[::1]:5000/X",
            "vrpn+tcp://Wand@host:4000?sensor=2",
            "vrpn://Tracker0@localhost:3883?sensor=0",
            "vrpn://My%20Tracker@[::1]:3883?sensor=1",
        ] {
            let spec = p(s);
            assert_eq!(p(&spec.to_string()), spec, "{s} -> {spec}");
        }
        assert_eq!(
            p("igtl://h/S?max_gap=0.2").to_string(),
            "igtl://h:18944/S?max_gap=0.2"
        );
        assert_ne!(p("igtl://h/A"), p("igtl://h/B"));
        assert_ne!(p("igtl://h"), p("vrpn://h"));
    }

    #[test]
    fn bad_sources_say_why() {
        for (s, why) in [
            ("localhost:18944", "no scheme"),
            ("http://x", "unknown scheme \"http\""),
            ("igtl://host:99999", "port \"99999\""),
            ("igtl://:5/X", "no host"),
            ("igtl://[::1/X", "cannot read the host"),
            ("igtl://h/X?colour=red", "unknown option \"colour\""),
            ("igtl://h/X?max_gap", "has no ="),
            (
                "igtl://h/X?max_gap=-1",
                "max_gap=\"-1\" is not a number of seconds",
            ),
            ("igtl://h/X?reference=A&reference=B", "given twice"),
            ("igtl://h/X?reference=X", "reference \"X\" is the tool"),
            ("vrpn://1@h?sensor=2", "sensor is given twice"),
            ("vrpn://@h", "no tracker name"),
            ("vrpn://h/Tracker0", "before the @"),
            (
                "vrpn://T@h?reference=R",
                "unknown option \"reference\" for a VRPN source",
            ),
            ("vrpn://99999999999@h", "sensor=\"99999999999\""),
            ("igtl://h/%zz", "bad % escape"),
        ] {
            let e = s.parse::<SourceSpec>().unwrap_err();
            assert!(e.to_string().contains(why), "{s}: {e}");
            assert!(e.to_string().contains(s), "{s}: {e}");
            assert!(!e.to_string().contains("--"), "{s}: {e}");
        }
        assert!(matches!(
            "ftp://x".parse::<SourceSpec>(),
            Err(SourceError::UnknownScheme { scheme, .. }) if scheme == "ftp"
        ));
        let e = "x".parse::<SourceSpec>().unwrap_err();
        assert!(
            e.to_string().contains("igtl://, vrpn:// or vrpn+tcp://"),
            "{e}"
        );
    }

    #[test]
    fn set_reference_is_the_url_option() {
        for (base, with) in [
            ("igtl://h/Stylus", "igtl://h/Stylus?reference=Ref%20A"),
            (
                "igtl://h:5/Stylus?max_gap=0.05",
                "igtl://h:5/Stylus?reference=Ref%20A&max_gap=0.05",
            ),
            ("igtl://h", "igtl://h?reference=Ref%20A"),
        ] {
            let mut spec = p(base);
            spec.set_reference("Ref A").unwrap();
            assert_eq!(spec, p(with), "{base}");
            assert_eq!(spec.reference(), Some("Ref A"));
            assert_eq!(spec.max_gap(), p(with).max_gap());
        }
        // The same reference again is no change.
        let mut spec = p("igtl://h/S?reference=R");
        spec.set_reference("R").unwrap();
        assert_eq!(spec, p("igtl://h/S?reference=R"));
    }

    #[test]
    fn set_reference_refusals_are_typed() {
        let mut spec = p("vrpn://Tracker0@h");
        let e = spec.set_reference("Reference").unwrap_err();
        assert!(
            matches!(
                &e,
                SourceError::ReferenceUnsupported {
                    protocol: "VRPN",
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("VRPN sources cannot pair"), "{e}");
        assert_eq!(spec, p("vrpn://Tracker0@h"), "unchanged");

        let mut spec = p("igtl://h/S?reference=R");
        let e = spec.set_reference("Other").unwrap_err();
        assert_eq!(
            e,
            SourceError::ReferenceConflict {
                given: "igtl://h:18944/S?reference=R".into(),
                named: "R".into(),
                requested: "Other".into(),
            }
        );
        assert_eq!(spec.reference(), Some("R"));

        let mut spec = p("igtl://h/S");
        assert!(matches!(
            spec.set_reference("S"),
            Err(SourceError::ReferenceIsTool { device, .. }) if device == "S"
        ));
        assert!(matches!(
            spec.set_reference(""),
            Err(SourceError::BadValue {
                option: "reference",
                ..
            })
        ));
        assert_eq!(spec.reference(), None);
    }
}
