//! Source names: the URL-like strings every live subcommand takes.
//!
//! - `igtl://HOST[:PORT][/DEVICE][?reference=DEVICE&max_gap=S&resolution=MS]`
//!   (default port 18944). DEVICE is the OpenIGTLink device name of TRANSFORM and
//!   POSITION messages, or the element name inside TDATA messages; `%20` and other
//!   percent escapes are decoded (TDATA names often hold spaces).
//! - `vrpn://TRACKER@HOST[:PORT][?sensor=N]` (default port 3883, sensor 0), e.g.
//!   `vrpn://Tracker0@localhost`; a number in place of the tracker name picks that
//!   sensor of `Tracker0` (`vrpn://1@localhost`). `vrpn+tcp://` forces a TCP-only
//!   connection instead of VRPN's default UDP mode.

use crate::select::DEFAULT_MAX_REFERENCE_GAP;
use crate::vrpn::Mode;
use std::fmt;
use std::str::FromStr;

/// A parsed source.
#[derive(Clone, Debug, PartialEq)]
pub enum SourceSpec {
    /// An OpenIGTLink server.
    Igtl {
        /// Host name or address.
        host: String,
        /// TCP port.
        port: u16,
        /// The tool's device (or TDATA element) name; any single device when `None`.
        device: Option<String>,
        /// A moving reference's device name, to pair each tool pose with.
        reference: Option<String>,
        /// Largest time gap to the paired reference pose, seconds.
        max_gap: f64,
        /// STT_TDATA resolution in milliseconds (0: as fast as possible).
        resolution_ms: i32,
    },
    /// A VRPN server.
    Vrpn {
        /// Host name or address.
        host: String,
        /// Port (TCP and UDP).
        port: u16,
        /// Tracker (sender) name, e.g. `Tracker0`.
        tracker: String,
        /// Sensor number.
        sensor: i32,
        /// UDP (default) or TCP only.
        mode: Mode,
    },
}

/// A source string that cannot be used.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("bad source {given:?}: {problem} (examples: igtl://localhost:18944/StylusToTracker, vrpn://Tracker0@localhost?sensor=1, vrpn+tcp://Tracker0@host:3883)")]
pub struct SourceError {
    /// The string given.
    pub given: String,
    /// What is wrong.
    pub problem: String,
}

fn percent_decode(s: &str) -> Result<String, String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = s.get(i + 1..i + 3).ok_or("incomplete % escape")?;
            out.push(u8::from_str_radix(hex, 16).map_err(|_| format!("bad % escape %{hex}"))?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| "% escapes do not form UTF-8".to_string())
}

fn host_port(s: &str, default_port: u16) -> Result<(String, u16), String> {
    let (host, port) = if let Some(rest) = s.strip_prefix('[') {
        let end = rest.find(']').ok_or("unclosed [ in the host")?;
        let host = &rest[..end];
        let after = &rest[end + 1..];
        let port = match after.strip_prefix(':') {
            Some(p) => Some(p),
            None if after.is_empty() => None,
            None => return Err(format!("unexpected {after:?} after the host")),
        };
        (host.to_string(), port)
    } else {
        match s.rsplit_once(':') {
            Some((h, p)) => (h.to_string(), Some(p)),
            None => (s.to_string(), None),
        }
    };
    if host.is_empty() {
        return Err("no host".into());
    }
    let port = match port {
        None => default_port,
        Some(p) => p
            .parse::<u16>()
            .ok()
            .filter(|&p| p > 0)
            .ok_or_else(|| format!("port {p:?} is not a number from 1 to 65535"))?,
    };
    Ok((host, port))
}

fn parse(s: &str) -> Result<SourceSpec, String> {
    let (scheme, rest) = s
        .split_once("://")
        .ok_or("no scheme (igtl://, vrpn:// or vrpn+tcp://)")?;
    let (rest, query) = match rest.split_once('?') {
        Some((r, q)) => (r, q),
        None => (rest, ""),
    };
    let mut params: Vec<(String, String)> = Vec::new();
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        let (k, v) = pair
            .split_once('=')
            .ok_or_else(|| format!("query item {pair:?} has no ="))?;
        params.push((k.to_string(), percent_decode(v)?));
    }
    let take = |params: &mut Vec<(String, String)>, key: &str| -> Option<String> {
        let i = params.iter().position(|(k, _)| k == key)?;
        Some(params.remove(i).1)
    };
    let spec = match scheme.to_ascii_lowercase().as_str() {
        "igtl" => {
            let (hp, device) = match rest.split_once('/') {
                Some((hp, d)) if !d.is_empty() => (hp, Some(percent_decode(d)?)),
                Some((hp, _)) => (hp, None),
                None => (rest, None),
            };
            let (host, port) = host_port(hp, crate::igtl::DEFAULT_PORT)?;
            let reference = take(&mut params, "reference").filter(|r| !r.is_empty());
            let max_gap = match take(&mut params, "max_gap") {
                None => DEFAULT_MAX_REFERENCE_GAP,
                Some(v) => v
                    .parse::<f64>()
                    .ok()
                    .filter(|g| g.is_finite() && *g >= 0.0)
                    .ok_or_else(|| format!("max_gap={v:?} is not a number of seconds"))?,
            };
            let resolution_ms =
                match take(&mut params, "resolution") {
                    None => 0,
                    Some(v) => v.parse::<i32>().ok().filter(|r| *r >= 0).ok_or_else(|| {
                        format!("resolution={v:?} is not a number of milliseconds")
                    })?,
                };
            if reference.is_some() && reference == device {
                return Err("the reference is the tool itself".into());
            }
            SourceSpec::Igtl {
                host,
                port,
                device,
                reference,
                max_gap,
                resolution_ms,
            }
        }
        "vrpn" | "vrpn+tcp" => {
            let mode = if scheme.eq_ignore_ascii_case("vrpn") {
                Mode::Udp
            } else {
                Mode::TcpOnly
            };
            let (name, hp) = match rest.split_once('@') {
                Some((n, hp)) => (percent_decode(n)?, hp),
                None => ("Tracker0".to_string(), rest),
            };
            if hp.contains('/') {
                return Err("a VRPN source names the tracker before the @, not after a /".into());
            }
            let (host, port) = host_port(hp, crate::vrpn::DEFAULT_PORT)?;
            let sensor_param = take(&mut params, "sensor")
                .map(|v| {
                    v.parse::<i32>()
                        .ok()
                        .filter(|s| *s >= 0)
                        .ok_or_else(|| format!("sensor={v:?} is not a sensor number"))
                })
                .transpose()?;
            let (tracker, sensor) = if !name.is_empty() && name.bytes().all(|b| b.is_ascii_digit())
            {
                if sensor_param.is_some() {
                    return Err("the sensor is given twice (before the @ and as ?sensor=)".into());
                }
                (
                    "Tracker0".to_string(),
                    name.parse::<i32>().map_err(|_| "sensor number too large")?,
                )
            } else if name.is_empty() {
                return Err("no tracker name before the @".into());
            } else {
                (name, sensor_param.unwrap_or(0))
            };
            SourceSpec::Vrpn {
                host,
                port,
                tracker,
                sensor,
                mode,
            }
        }
        other => return Err(format!("unknown scheme {other:?}")),
    };
    if let Some((k, _)) = params.first() {
        return Err(format!("unknown option {k:?}"));
    }
    Ok(spec)
}

impl FromStr for SourceSpec {
    type Err = SourceError;
    fn from_str(s: &str) -> Result<Self, SourceError> {
        parse(s.trim()).map_err(|problem| SourceError {
            given: s.to_string(),
            problem,
        })
    }
}

impl fmt::Display for SourceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SourceSpec::Igtl {
                host,
                port,
                device,
                reference,
                ..
            } => {
                write!(f, "igtl://{host}:{port}")?;
                if let Some(d) = device {
                    write!(f, "/{}", d.replace('%', "%25").replace(' ', "%20"))?;
                }
                if let Some(r) = reference {
                    write!(
                        f,
                        "?reference={}",
                        r.replace('%', "%25").replace(' ', "%20")
                    )?;
                }
                Ok(())
            }
            SourceSpec::Vrpn {
                host,
                port,
                tracker,
                sensor,
                mode,
            } => {
                let scheme = if *mode == Mode::Udp {
                    "vrpn"
                } else {
                    "vrpn+tcp"
                };
                write!(f, "{scheme}://{tracker}@{host}:{port}?sensor={sensor}")
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> SourceSpec {
        s.parse().unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn igtl_forms() {
        assert_eq!(
            p("igtl://localhost"),
            SourceSpec::Igtl {
                host: "localhost".into(),
                port: 18944,
                device: None,
                reference: None,
                max_gap: 0.1,
                resolution_ms: 0
            }
        );
        let SourceSpec::Igtl {
            host, port, device, ..
        } = p("igtl://10.0.0.5:18945/Channel%201")
        else {
            panic!()
        };
        assert_eq!(
            (host.as_str(), port, device.as_deref()),
            ("10.0.0.5", 18945, Some("Channel 1"))
        );
        let SourceSpec::Igtl {
            device,
            reference,
            max_gap,
            ..
        } = p("igtl://host/StylusToTracker?reference=ReferenceToTracker&max_gap=0.05")
        else {
            panic!()
        };
        assert_eq!(device.as_deref(), Some("StylusToTracker"));
        assert_eq!(reference.as_deref(), Some("ReferenceToTracker"));
        assert_eq!(max_gap, 0.05);
        let SourceSpec::Igtl { host, port, .. } = p("igtl://[::1]:5000/X") else {
            panic!()
        };
        assert_eq!((host.as_str(), port), ("::1", 5000));
    }

    #[test]
    fn vrpn_forms() {
        assert_eq!(
            p("vrpn://Tracker0@localhost"),
            SourceSpec::Vrpn {
                host: "localhost".into(),
                port: 3883,
                tracker: "Tracker0".into(),
                sensor: 0,
                mode: Mode::Udp
            }
        );
        let SourceSpec::Vrpn {
            tracker,
            sensor,
            mode,
            port,
            ..
        } = p("vrpn+tcp://Wand@host:4000?sensor=2")
        else {
            panic!()
        };
        assert_eq!(
            (tracker.as_str(), sensor, mode, port),
            ("Wand", 2, Mode::TcpOnly, 4000)
        );
        let SourceSpec::Vrpn {
            tracker, sensor, ..
        } = p("vrpn://3@host")
        else {
            panic!()
        };
        assert_eq!((tracker.as_str(), sensor), ("Tracker0", 3));
    }

    #[test]
    fn display_round_trips() {
        for s in [
            "igtl://h:1/Channel%201?reference=Ref",
            "vrpn+tcp://Wand@host:4000?sensor=2",
            "vrpn://Tracker0@localhost:3883?sensor=0",
        ] {
            let spec = p(s);
            assert_eq!(p(&spec.to_string()), spec, "{s}");
        }
    }

    #[test]
    fn bad_sources_say_why() {
        for (s, why) in [
            ("localhost:18944", "no scheme"),
            ("http://x", "unknown scheme"),
            ("igtl://host:99999", "port"),
            ("igtl://:5/X", "no host"),
            ("igtl://h/X?colour=red", "unknown option"),
            ("igtl://h/X?reference=X", "reference is the tool"),
            ("vrpn://1@h?sensor=2", "sensor is given twice"),
            ("vrpn://@h", "no tracker name"),
            ("vrpn://h/Tracker0", "before the @"),
            ("igtl://h/%zz", "bad % escape"),
        ] {
            let e = s.parse::<SourceSpec>().unwrap_err();
            assert!(e.to_string().contains(why), "{s}: {e}");
        }
    }
}
