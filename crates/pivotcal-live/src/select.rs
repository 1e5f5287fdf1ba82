//! Picking one tool out of a stream that may carry several, and pairing it with a
//! moving reference.
//!
//! A server often streams several devices (PLUS: `StylusToTracker`,
//! `ReferenceToTracker`, `ProbeToTracker`); mixing their poses would ruin a calibration.
//! When the source names no device, the first one seen is used and the others are named
//! in a notice, so the user can pick explicitly.

use crate::event::{LiveEvent, LivePose, PairedReference};
use pivotcal_core::{Pose, Reference, SkipReason, Tool, Tracker};
use std::collections::{BTreeSet, VecDeque};

/// Default largest time gap between a tool pose and the reference pose it is paired
/// with, in seconds: two frames of a 20 Hz tracker.
pub const DEFAULT_MAX_REFERENCE_GAP: f64 = 0.1;

/// Most other devices named in notices: a stream carries a handful, and one that
/// carries millions of names must neither grow memory nor flood the terminal.
pub(crate) const MAX_NAMED_DEVICES: usize = 256;

/// Chooses the tool's poses among the devices of a stream.
#[derive(Clone, Debug)]
pub(crate) struct Selector {
    tool: Option<String>,
    reference: Option<String>,
    max_gap: f64,
    locked: Option<String>,
    seen: BTreeSet<String>,
    latest_reference: Option<(f64, Pose<Reference, Tracker>)>,
}

impl Selector {
    /// A selector for `tool` (any single device when `None`), paired with `reference`
    /// when given, no more than `max_gap` seconds apart.
    pub(crate) fn new(tool: Option<String>, reference: Option<String>, max_gap: f64) -> Self {
        Selector {
            tool,
            reference,
            max_gap,
            locked: None,
            seen: BTreeSet::new(),
            latest_reference: None,
        }
    }

    /// Forgets the reference pose (a new connection must not pair with a stale one).
    pub(crate) fn reset(&mut self) {
        self.latest_reference = None;
    }

    /// The device whose poses are used, once known.
    pub(crate) fn tool(&self) -> Option<&str> {
        self.tool.as_deref().or(self.locked.as_deref())
    }

    /// Offers one device's pose (or why it has none) at `time`; pushes what follows.
    pub(crate) fn offer(
        &mut self,
        device: &str,
        time: f64,
        received: f64,
        pose: Result<Pose<Tool, Tracker>, SkipReason>,
        out: &mut VecDeque<LiveEvent>,
    ) {
        if self.reference.as_deref() == Some(device) {
            self.latest_reference = match pose {
                Ok(p) => Pose::new(*p.rotation(), *p.translation())
                    .ok()
                    .map(|r| (time, r)),
                Err(_) => None,
            };
            return;
        }
        let is_tool = match (&self.tool, &self.locked) {
            (Some(name), _) => name == device,
            (None, Some(locked)) => locked == device,
            (None, None) => {
                self.locked = Some(device.to_string());
                out.push_back(LiveEvent::Notice(format!(
                    "no device named in the source: using {device:?} (name one explicitly to choose)"
                )));
                true
            }
        };
        if !is_tool {
            if self.seen.len() <= MAX_NAMED_DEVICES && !self.seen.contains(device) {
                let using = self.tool().unwrap_or("?").to_string();
                if self.seen.len() == MAX_NAMED_DEVICES {
                    // Full: one empty name marks that the last notice was given.
                    self.seen.insert(String::new());
                    out.push_back(LiveEvent::Notice(format!(
                        "also receiving more than {MAX_NAMED_DEVICES} other devices; no more are named (using {using:?})"
                    )));
                } else {
                    self.seen.insert(device.to_string());
                    out.push_back(LiveEvent::Notice(format!(
                        "also receiving device {device:?}, ignored (using {using:?})"
                    )));
                }
            }
            return;
        }
        let pose = match pose {
            Ok(p) => p,
            Err(reason) => {
                out.push_back(LiveEvent::Skipped {
                    device: device.to_string(),
                    reason: reason.for_tool(device),
                });
                return;
            }
        };
        let reference = match &self.reference {
            None => None,
            Some(name) => match &self.latest_reference {
                Some((t, r)) if (time - t).abs() <= self.max_gap => Some(PairedReference {
                    pose: *r,
                    gap: (time - t).abs(),
                }),
                Some(_) => {
                    out.push_back(LiveEvent::Skipped {
                        device: device.to_string(),
                        reason: SkipReason::StaleReference {
                            reference: name.clone(),
                        },
                    });
                    return;
                }
                None => {
                    out.push_back(LiveEvent::Skipped {
                        device: device.to_string(),
                        reason: SkipReason::NoReference {
                            reference: Some(name.clone()),
                        },
                    });
                    return;
                }
            },
        };
        out.push_back(LiveEvent::Pose(LivePose {
            time,
            received,
            device: device.to_string(),
            pose,
            reference,
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pivotcal_core::Point;

    fn at(x: f64) -> Pose<Tool, Tracker> {
        Pose::from_quaternion([x, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]).unwrap()
    }

    #[test]
    fn locks_onto_first_device_and_names_the_others() {
        let mut s = Selector::new(None, None, 0.1);
        let mut out = VecDeque::new();
        s.offer("A", 0.0, 0.0, Ok(at(1.0)), &mut out);
        s.offer("B", 0.0, 0.0, Ok(at(2.0)), &mut out);
        s.offer("B", 0.0, 0.0, Ok(at(2.0)), &mut out);
        s.offer(
            "A",
            0.0,
            0.0,
            Err(SkipReason::Status {
                tool: None,
                status: "INVALID".into(),
            }),
            &mut out,
        );
        let kinds: Vec<_> = out
            .iter()
            .map(|e| match e {
                LiveEvent::Notice(n) => {
                    format!("notice {}", n.contains("\"B\"") || n.contains("\"A\""))
                }
                LiveEvent::Pose(p) => format!("pose {}", p.device),
                LiveEvent::Skipped { reason, .. } => format!("skip {reason}"),
                _ => "other".into(),
            })
            .collect();
        assert_eq!(
            kinds,
            [
                "notice true",
                "pose A",
                "notice true",
                "skip A: status \"INVALID\""
            ]
        );
    }

    #[test]
    fn pairs_with_latest_reference_within_the_gap() {
        let mut s = Selector::new(Some("S".into()), Some("R".into()), 0.05);
        let mut out = VecDeque::new();
        s.offer("S", 0.0, 0.0, Ok(at(1.0)), &mut out);
        assert!(matches!(out.pop_front(), Some(LiveEvent::Skipped { .. })));
        s.offer("R", 0.0, 0.0, Ok(at(10.0)), &mut out);
        s.offer("S", 0.04, 0.0, Ok(at(11.0)), &mut out);
        let Some(LiveEvent::Pose(p)) = out.pop_front() else {
            panic!("{out:?}")
        };
        assert!((p.reference.as_ref().unwrap().gap - 0.04).abs() < 1e-12);
        // Stylus at x = 11, reference at x = 10: the stylus origin is at x = 1 in the
        // reference frame.
        let q = p.in_reference().unwrap().transform_point(&Point::origin());
        assert_eq!(q.to_array(), [1.0, 0.0, 0.0]);
        s.offer("S", 0.2, 0.0, Ok(at(11.0)), &mut out);
        assert!(
            matches!(out.pop_front(), Some(LiveEvent::Skipped { reason, .. }) if matches!(reason, SkipReason::StaleReference { .. }))
        );
    }
}
