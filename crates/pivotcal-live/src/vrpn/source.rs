//! `vrpn://TRACKER@HOST[:PORT][?sensor=N]` and `vrpn+tcp://...`.

use super::{Mode, DEFAULT_PORT};
use crate::url::{percent_encode, write_host_port, SourceError, SourceUrl};
use std::fmt;

/// The tracker read when the source names none, or only a sensor number.
const DEFAULT_TRACKER: &str = "Tracker0";

/// A VRPN source, as parsed from its string (the only way to make one).
#[derive(Clone, Debug, PartialEq)]
pub struct VrpnSource {
    host: String,
    port: u16,
    tracker: String,
    /// The tools' sensors, in the order named (one at least).
    sensors: Vec<i32>,
    mode: Mode,
    /// The device names of the sensors, in the same order.
    labels: Vec<String>,
}

impl VrpnSource {
    /// Host name or address.
    pub fn host(&self) -> &str {
        &self.host
    }

    /// Port (TCP and UDP).
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Tracker (sender) name, e.g. `Tracker0`.
    pub fn tracker(&self) -> &str {
        &self.tracker
    }

    /// Sensor number (the first, where the source names several).
    pub fn sensor(&self) -> i32 {
        self.sensors[0]
    }

    /// Every sensor whose poses are used, each a tool calibrated on its own.
    pub fn sensors(&self) -> &[i32] {
        &self.sensors
    }

    /// UDP (`vrpn://`) or TCP only (`vrpn+tcp://`).
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The device name poses are reported under: `Tracker0 sensor 0` (the first
    /// sensor's).
    pub fn label(&self) -> &str {
        &self.labels[0]
    }

    /// The device names of every sensor, in the order named.
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    pub(crate) fn parse(url: &mut SourceUrl<'_>) -> Result<Self, SourceError> {
        let text = url.given();
        let given = || text.to_string();
        let mode = if url.scheme() == "vrpn+tcp" {
            Mode::TcpOnly
        } else {
            Mode::Udp
        };
        let body = url.body();
        let (name, host_port) = match body.split_once('@') {
            Some((n, hp)) => (url.decode(n)?, hp),
            None => (DEFAULT_TRACKER.to_string(), body),
        };
        if host_port.contains('/') {
            return Err(SourceError::TrackerAfterSlash { given: given() });
        }
        let (host, port) = url.host_port(host_port, DEFAULT_PORT)?;
        let sensors = match url.take("sensor") {
            Some(list) if list.contains(',') => Some(crate::url::parse_list(
                text,
                "sensor",
                &list,
                |item| match item.trim().parse::<i32>() {
                    Ok(s) if s >= 0 => Ok(s),
                    _ => Err(format!(
                        "has {item:?}, which is not a sensor number (0, 1, ...)"
                    )),
                },
            )?),
            Some(one) => match one.parse::<i32>() {
                Ok(s) if s >= 0 => Some(vec![s]),
                _ => {
                    return Err(SourceError::BadValue {
                        given: given(),
                        option: "sensor",
                        value: one,
                        expected: "a sensor number",
                    })
                }
            },
            None => None,
        };
        let (tracker, sensors) = if name.is_empty() {
            return Err(SourceError::NoTracker { given: given() });
        } else if name.bytes().all(|b| b.is_ascii_digit()) {
            // A number in place of the name is a sensor of the default tracker.
            if sensors.is_some() {
                return Err(SourceError::SensorTwice { given: given() });
            }
            let sensor = name.parse::<i32>().map_err(|_| SourceError::BadValue {
                given: given(),
                option: "sensor",
                value: name.clone(),
                expected: "a sensor number",
            })?;
            (DEFAULT_TRACKER.to_string(), vec![sensor])
        } else {
            (name, sensors.unwrap_or_else(|| vec![0]))
        };
        Ok(VrpnSource {
            labels: sensors.iter().map(|&s| label(&tracker, s)).collect(),
            host,
            port,
            tracker,
            sensors,
            mode,
        })
    }
}

/// The device label of a tracker's sensor: `Tracker0 sensor 0`.
pub(crate) fn label(tracker: &str, sensor: i32) -> String {
    format!("{tracker} sensor {sensor}")
}

impl fmt::Display for VrpnSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let scheme = match self.mode {
            Mode::Udp => "vrpn",
            Mode::TcpOnly => "vrpn+tcp",
        };
        write!(f, "{scheme}://{}@", percent_encode(&self.tracker))?;
        write_host_port(f, &self.host, self.port)?;
        let sensors: Vec<String> = self.sensors.iter().map(i32::to_string).collect();
        write!(f, "?sensor={}", sensors.join(","))
    }
}
