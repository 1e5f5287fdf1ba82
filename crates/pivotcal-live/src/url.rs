//! Source strings: the URL-like strings every live subcommand takes, split for the
//! protocol's parser ([`SourceUrl`]), and why one cannot be used ([`SourceError`]).
//! The scheme picks the protocol (in the registry, `crate::registry`); the protocol
//! parses the rest:
//!
//! - `igtl://HOST[:PORT][/DEVICE][?reference=DEVICE&max_gap=S&resolution=MS]`
//!   (default port 18944). DEVICE is the OpenIGTLink device name of TRANSFORM and
//!   POSITION messages, or the element name inside TDATA messages; `%20` and other
//!   percent escapes are decoded (TDATA names often hold spaces).
//!   `/DEVICE,DEVICE` names several tools, each calibrated on its own.
//! - `vrpn://TRACKER@HOST[:PORT][?sensor=N]` (default port 3883, sensor 0), e.g.
//!   `vrpn://Tracker0@localhost`; a number in place of the tracker name picks that
//!   sensor of `Tracker0` (`vrpn://1@localhost`). `vrpn+tcp://` forces a TCP-only
//!   connection instead of VRPN's default UDP mode. `?sensor=0,1` names several
//!   sensors, each a tool of its own.
//!
//! This module names no protocol, so that every protocol can use it.

use std::fmt;
use std::str::FromStr;

/// A source string that cannot be used, or a change a source cannot take.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SourceError {
    /// No `SCHEME://` at the start.
    #[error(
        "bad source {given:?}: no scheme ({}); for example {}",
        schemes(known),
        examples.join(", ")
    )]
    NoScheme {
        /// The source as given.
        given: String,
        /// The schemes of the registered protocols.
        known: Vec<&'static str>,
        /// Source strings that parse.
        examples: Vec<&'static str>,
    },
    /// A scheme no protocol answers to.
    #[error(
        "bad source {given:?}: unknown scheme {scheme:?} (known: {}); for example {}",
        schemes(known),
        examples.join(", ")
    )]
    UnknownScheme {
        /// The source as given.
        given: String,
        /// The scheme, in lower case.
        scheme: String,
        /// The schemes of the registered protocols.
        known: Vec<&'static str>,
        /// Source strings that parse.
        examples: Vec<&'static str>,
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
    /// A list of devices or sensors with an empty item, a repeated one, or (sensors)
    /// an item that is not a sensor number.
    #[error("bad source {given:?}: the {what} list {list:?} {problem}")]
    BadList {
        /// The source as given.
        given: String,
        /// `device` or `sensor`.
        what: &'static str,
        /// The list as written.
        list: String,
        /// What is wrong with it, in words.
        problem: String,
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
    /// The source string `given` with `scheme` (lower case) and what follows its
    /// `://`, whose `?key=value&...` options are split off and decoded.
    pub(crate) fn new(
        given: &'a str,
        scheme: String,
        rest: &'a str,
    ) -> Result<SourceUrl<'a>, SourceError> {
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
                        given: given.to_string(),
                        item: item.to_string(),
                    })?;
            if url.options.iter().any(|(k, _)| *k == key) {
                return Err(SourceError::OptionTwice {
                    given: given.to_string(),
                    option: key.to_string(),
                });
            }
            let value = url.decode(value)?;
            url.options.push((key, value));
        }
        Ok(url)
    }

    /// The first option the protocol's parser did not take.
    pub(crate) fn left_over(&self) -> Option<&'a str> {
        self.options.first().map(|(k, _)| *k)
    }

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

/// `a, b or c`.
pub(crate) fn or_list(all: &[String]) -> String {
    match all.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    }
}

/// Schemes for messages: `igtl://, vrpn:// or vrpn+tcp://`.
fn schemes(all: &[&str]) -> String {
    let all: Vec<String> = all.iter().map(|s| format!("{s}://")).collect();
    or_list(&all)
}

/// The items of a comma-separated list of devices or sensors (`what`), each checked by
/// `item`: no empty item, none twice.
pub(crate) fn parse_list<T: PartialEq>(
    given: &str,
    what: &'static str,
    list: &str,
    mut item: impl FnMut(&str) -> Result<T, String>,
) -> Result<Vec<T>, SourceError> {
    let bad = |problem: String| SourceError::BadList {
        given: given.to_string(),
        what,
        list: list.to_string(),
        problem,
    };
    let mut items: Vec<T> = Vec::new();
    for (k, text) in list.split(',').enumerate() {
        if text.trim().is_empty() {
            return Err(bad(format!(
                "has an empty item (item {}): name each {what} once, separated by commas",
                k + 1
            )));
        }
        let value = item(text).map_err(bad)?;
        if items.contains(&value) {
            return Err(bad(format!(
                "names {text:?} twice: each {what} is one tool"
            )));
        }
        items.push(value);
    }
    Ok(items)
}
