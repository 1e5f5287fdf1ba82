//! `igtl://HOST[:PORT][/DEVICE][?reference=DEVICE&max_gap=S&resolution=MS]`.

use super::DEFAULT_PORT;
use crate::select::DEFAULT_MAX_REFERENCE_GAP;
use crate::url::{percent_encode, write_host_port, SourceError, SourceUrl};
use std::fmt;

/// An OpenIGTLink source, as parsed from its string (the only way to make one).
#[derive(Clone, Debug, PartialEq)]
pub struct IgtlSource {
    host: String,
    port: u16,
    /// The tools' devices, in the order named; any single device when empty.
    devices: Vec<String>,
    reference: Option<String>,
    max_gap: f64,
    resolution_ms: i32,
}

impl IgtlSource {
    /// Host name or address.
    pub fn host(&self) -> &str {
        &self.host
    }

    /// TCP port.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// The tool's device (or TDATA element) name; any single device when `None`.
    pub fn device(&self) -> Option<&str> {
        self.devices.first().map(String::as_str)
    }

    /// Every tool's device, where the source names several (`/A,B`), each calibrated on
    /// its own; empty when it names none.
    pub fn devices(&self) -> &[String] {
        &self.devices
    }

    /// A moving reference's device name, to pair each tool pose with.
    pub fn reference(&self) -> Option<&str> {
        self.reference.as_deref()
    }

    /// Largest time gap to the paired reference pose, seconds.
    pub fn max_gap(&self) -> f64 {
        self.max_gap
    }

    /// STT_TDATA resolution in milliseconds (0: as fast as the tracker reports).
    pub fn resolution_ms(&self) -> i32 {
        self.resolution_ms
    }

    pub(crate) fn parse(url: &mut SourceUrl<'_>) -> Result<Self, SourceError> {
        let body = url.body();
        let (host_port, devices) = match body.split_once('/') {
            // Split before decoding: a name holding a comma writes it as %2C.
            Some((hp, d)) if !d.is_empty() => {
                let given = url.given();
                let devices = crate::url::parse_list(given, "device", d, |item| {
                    url.decode(item).map_err(|e| e.to_string())
                })?;
                (hp, devices)
            }
            Some((hp, _)) => (hp, Vec::new()),
            None => (body, Vec::new()),
        };
        let (host, port) = url.host_port(host_port, DEFAULT_PORT)?;
        let reference = url.take("reference").filter(|r| !r.is_empty());
        let max_gap = url
            .take_parsed("max_gap", "a number of seconds", |g: &f64| {
                g.is_finite() && *g >= 0.0
            })?
            .unwrap_or(DEFAULT_MAX_REFERENCE_GAP);
        let resolution_ms = url
            .take_parsed("resolution", "a number of milliseconds", |r: &i32| *r >= 0)?
            .unwrap_or(0);
        let mut source = IgtlSource {
            host,
            port,
            devices,
            reference: None,
            max_gap,
            resolution_ms,
        };
        if let Some(name) = reference {
            source.set_reference(name, url.given())?;
        }
        Ok(source)
    }

    /// Pairs the tool with `name`, as `?reference=NAME` does; `given` is the source
    /// string, for the error.
    pub(crate) fn set_reference(&mut self, name: String, given: &str) -> Result<(), SourceError> {
        if name.is_empty() {
            return Err(SourceError::BadValue {
                given: given.to_string(),
                option: "reference",
                value: name,
                expected: "a device name",
            });
        }
        if self.devices.contains(&name) {
            return Err(SourceError::ReferenceIsTool {
                given: given.to_string(),
                device: name,
            });
        }
        match &self.reference {
            Some(named) if *named != name => Err(SourceError::ReferenceConflict {
                given: given.to_string(),
                named: named.clone(),
                requested: name,
            }),
            _ => {
                self.reference = Some(name);
                Ok(())
            }
        }
    }
}

impl fmt::Display for IgtlSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("igtl://")?;
        write_host_port(f, &self.host, self.port)?;
        if !self.devices.is_empty() {
            let names: Vec<String> = self.devices.iter().map(|d| percent_encode(d)).collect();
            write!(f, "/{}", names.join(","))?;
        }
        let mut sep = '?';
        if let Some(r) = &self.reference {
            write!(f, "{sep}reference={}", percent_encode(r))?;
            sep = '&';
        }
        if self.max_gap != DEFAULT_MAX_REFERENCE_GAP {
            write!(f, "{sep}max_gap={}", self.max_gap)?;
            sep = '&';
        }
        if self.resolution_ms != 0 {
            write!(f, "{sep}resolution={}", self.resolution_ms)?;
        }
        Ok(())
    }
}
