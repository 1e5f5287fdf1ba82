//! The registry of live protocols: the one place that names every client, in the
//! order help lists them, and the parsing of a source string by its scheme
//! ([`SourceSpec`]'s `FromStr`). How to add a protocol is in the crate documentation.

use crate::igtl::IgtlClient;
use crate::protocol::{Protocol, SourceSpec};
use crate::url::{or_list, SourceError, SourceUrl};
use crate::vrpn::VrpnClient;
use std::str::FromStr;

/// One protocol of the registry ([`protocols`]).
pub struct Registered {
    name: &'static str,
    schemes: &'static [&'static str],
    syntax: &'static str,
    examples: &'static [&'static str],
    parse: fn(&mut SourceUrl<'_>) -> Result<SourceSpec, SourceError>,
}

impl Registered {
    /// The protocol's name ([`Protocol::NAME`]).
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// The schemes of its source strings ([`Protocol::SCHEMES`]).
    pub fn schemes(&self) -> &'static [&'static str] {
        self.schemes
    }

    /// How its source strings are written ([`Protocol::SYNTAX`]).
    pub fn syntax(&self) -> &'static str {
        self.syntax
    }

    /// Source strings that parse ([`Protocol::EXAMPLES`]).
    pub fn examples(&self) -> &'static [&'static str] {
        self.examples
    }
}

const fn register<P: Protocol>() -> Registered {
    Registered {
        name: P::NAME,
        schemes: P::SCHEMES,
        syntax: P::SYNTAX,
        examples: P::EXAMPLES,
        parse: SourceSpec::parse_as::<P>,
    }
}

/// The registry: every protocol a source string can name, found by its scheme, in the
/// order help lists them. Adding a protocol is one line here.
const PROTOCOLS: &[Registered] = &[register::<IgtlClient>(), register::<VrpnClient>()];

/// The registered protocols, in the order help lists them.
pub fn protocols() -> &'static [Registered] {
    PROTOCOLS
}

/// The protocol whose schemes hold `scheme` (lower case).
pub(crate) fn by_scheme(scheme: &str) -> Option<&'static Registered> {
    PROTOCOLS.iter().find(|p| p.schemes.contains(&scheme))
}

/// The schemes of the registry, for messages.
fn known_schemes() -> Vec<&'static str> {
    PROTOCOLS.iter().flat_map(|p| p.schemes).copied().collect()
}

/// Every protocol's examples, for messages.
fn examples() -> Vec<&'static str> {
    PROTOCOLS.iter().flat_map(|p| p.examples).copied().collect()
}

/// How source strings of every protocol are written, for help:
/// `igtl://HOST[:PORT][/DEVICE] or vrpn://TRACKER@HOST[:PORT]`.
pub fn source_syntax() -> String {
    let all: Vec<String> = PROTOCOLS.iter().map(|p| p.syntax.to_string()).collect();
    or_list(&all)
}

impl FromStr for SourceSpec {
    type Err = SourceError;

    /// A source string of any registered protocol, found by its scheme.
    fn from_str(given: &str) -> Result<Self, SourceError> {
        let text = given.trim();
        let (scheme, rest) = text
            .split_once("://")
            .ok_or_else(|| SourceError::NoScheme {
                given: given.to_string(),
                known: known_schemes(),
                examples: examples(),
            })?;
        let scheme = scheme.to_ascii_lowercase();
        let protocol = by_scheme(&scheme).ok_or_else(|| SourceError::UnknownScheme {
            given: given.to_string(),
            scheme: scheme.clone(),
            known: known_schemes(),
            examples: examples(),
        })?;
        let mut url = SourceUrl::new(given, scheme, rest)?;
        let source = (protocol.parse)(&mut url)?;
        if let Some(option) = url.left_over() {
            return Err(SourceError::UnknownOption {
                given: given.to_string(),
                protocol: protocol.name(),
                option: option.to_string(),
            });
        }
        Ok(source)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vrpn::Mode;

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

#[cfg(test)]
mod list_tests {
    use crate::protocol::SourceSpec;

    #[test]
    fn device_and_sensor_lists_name_several_tools_and_read_back() {
        let s: SourceSpec = "igtl://h/StylusToTracker,Pointer%2CB".parse().unwrap();
        assert_eq!(s.tools(), ["StylusToTracker", "Pointer,B"]);
        assert_eq!(s.to_string().parse::<SourceSpec>().unwrap(), s);
        let v: SourceSpec = "vrpn://Tracker0@h?sensor=0,2".parse().unwrap();
        assert_eq!(v.tools(), ["Tracker0 sensor 0", "Tracker0 sensor 2"]);
        assert_eq!(v.to_string().parse::<SourceSpec>().unwrap(), v);
        for (bad, says) in [
            ("igtl://h/A,,B", "empty item"),
            ("igtl://h/A,B,A", "names \"A\" twice"),
            (
                "vrpn://T@h?sensor=0,x",
                "\"x\", which is not a sensor number",
            ),
            ("vrpn://T@h?sensor=1,1", "twice"),
            ("vrpn://T@h?sensor=0,", "empty item"),
        ] {
            let e = bad.parse::<SourceSpec>().unwrap_err().to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }
}
