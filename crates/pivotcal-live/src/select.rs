//! Picking one tool out of a stream that may carry several, and pairing it with a
//! moving reference.
//!
//! A server often streams several devices (PLUS: `StylusToTracker`,
//! `ReferenceToTracker`, `ProbeToTracker`); mixing their poses would ruin a calibration.
//! When the source names no device, the first one seen is used and the others are named
//! in a notice, so the user can pick explicitly.
//!
//! With a moving reference, each tool pose is paired with the reference's pose at the
//! tool pose's own time: the reference pose of the same time when there is one, else
//! the reference's poses just before and just after it interpolated (rotation by
//! slerp, translation linearly). Pairing with the latest reference pose instead would
//! pair a tool pose sent ahead of its frame's reference pose (servers send a frame's
//! devices in any order) with the frame before, and a reference sampled at a lower rate
//! with a pose up to a period old: each off by the reference's motion in that time. A
//! tool pose is therefore held until a reference pose at or after its time arrives, or
//! until it is `max_gap` older than the newest tool pose, when it is paired with the
//! latest reference pose if that is within `max_gap` (a reference that stopped).

use crate::event::{LiveEvent, LivePose, PairedReference};
use pivotcal_core::{Pose, Reference, SkipReason, Tool, Tracker};
use std::collections::{BTreeSet, VecDeque};

/// Default largest time gap between a tool pose and the reference pose it is paired
/// with, in seconds: two frames of a 20 Hz tracker.
pub const DEFAULT_MAX_REFERENCE_GAP: f64 = 0.1;

/// Most other devices named in notices: a stream carries a handful, and one that
/// carries millions of names must neither grow memory nor flood the terminal.
pub(crate) const MAX_NAMED_DEVICES: usize = 256;

/// Most tool poses held for a reference pose: far more than `max_gap` holds at any
/// tracker's rate, and a bound on memory when the two devices' clocks disagree.
pub(crate) const MAX_HELD: usize = 4096;

/// Chooses the tool's poses among the devices of a stream.
#[derive(Clone, Debug)]
pub(crate) struct Selector {
    /// The tools' devices; any single device when empty.
    tools: Vec<String>,
    reference: Option<String>,
    max_gap: f64,
    locked: Option<String>,
    seen: BTreeSet<String>,
    /// The reference's last two valid poses with their times, older first.
    previous_reference: Option<(f64, Pose<Reference, Tracker>)>,
    latest_reference: Option<(f64, Pose<Reference, Tracker>)>,
    /// Tool poses newer than the latest reference pose, in arrival order.
    pending: VecDeque<Held>,
}

/// A tool pose waiting for the reference pose after it.
#[derive(Clone, Debug)]
struct Held {
    device: String,
    time: f64,
    received: f64,
    pose: Pose<Tool, Tracker>,
}

impl Selector {
    /// A selector for the devices `tools` (any single device when empty), each paired
    /// with `reference` when given, no more than `max_gap` seconds apart.
    pub(crate) fn new(tools: Vec<String>, reference: Option<String>, max_gap: f64) -> Self {
        Selector {
            tools,
            reference,
            max_gap,
            locked: None,
            seen: BTreeSet::new(),
            previous_reference: None,
            latest_reference: None,
            pending: VecDeque::new(),
        }
    }

    /// The connection ended: pairs every held tool pose with what is known (the latest
    /// reference pose within `max_gap`) and pushes it, so nothing received is lost.
    pub(crate) fn flush(&mut self, out: &mut VecDeque<LiveEvent>) {
        while let Some(held) = self.pending.pop_front() {
            self.pair_with_latest(held, out);
        }
    }

    /// A new connection: flushes what the last one left, and forgets its reference
    /// poses (a new connection must not pair with a stale one).
    pub(crate) fn reset(&mut self, out: &mut VecDeque<LiveEvent>) {
        self.flush(out);
        self.previous_reference = None;
        self.latest_reference = None;
    }

    /// The device whose poses are used, once known.
    pub(crate) fn tool(&self) -> Option<&str> {
        self.tools
            .first()
            .map(String::as_str)
            .or(self.locked.as_deref())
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
            self.offer_reference(time, pose, out);
            return;
        }
        let is_tool = match (self.tools.is_empty(), &self.locked) {
            (false, _) => self.tools.iter().any(|t| t == device),
            (true, Some(locked)) => locked == device,
            (true, None) => {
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
        let held = Held {
            device: device.to_string(),
            time,
            received,
            pose,
        };
        if self.reference.is_none() {
            out.push_back(LiveEvent::Pose(LivePose {
                time,
                received,
                device: held.device,
                pose,
                reference: None,
            }));
            return;
        }
        self.pending.push_back(held);
        self.release(out);
        // A reference that stopped (or never came) must not hold poses forever: past
        // `max_gap` behind the newest tool pose, a held pose takes what is known.
        while self
            .pending
            .front()
            .is_some_and(|h| h.time < time - self.max_gap)
            || self.pending.len() > MAX_HELD
        {
            let held = self.pending.pop_front().expect("checked");
            self.pair_with_latest(held, out);
        }
    }

    /// A pose (or an invalid message) of the reference at `time`.
    fn offer_reference(
        &mut self,
        time: f64,
        pose: Result<Pose<Tool, Tracker>, SkipReason>,
        out: &mut VecDeque<LiveEvent>,
    ) {
        let valid = pose
            .ok()
            .and_then(|p| Pose::<Reference, Tracker>::new(*p.rotation(), *p.translation()).ok());
        let Some(pose) = valid else {
            // The reference out of view: poses held so far take the last reference pose
            // within the gap; later ones wait for a valid one.
            self.flush(out);
            self.previous_reference = None;
            self.latest_reference = None;
            return;
        };
        match self.latest_reference {
            // Out of time order: no use for interpolation.
            Some((t, _)) if time < t => return,
            Some((t, _)) if time == t => self.latest_reference = Some((time, pose)),
            _ => {
                self.previous_reference = self.latest_reference.take();
                self.latest_reference = Some((time, pose));
            }
        }
        self.release(out);
    }

    /// Pairs and pushes the held tool poses whose time the latest reference pose has
    /// reached, in arrival order.
    fn release(&mut self, out: &mut VecDeque<LiveEvent>) {
        let Some((latest, _)) = self.latest_reference else {
            return;
        };
        while self.pending.front().is_some_and(|h| h.time <= latest) {
            let held = self.pending.pop_front().expect("checked");
            let reference = self.reference_at(held.time);
            self.push(held, reference, out);
        }
    }

    /// The reference's pose at `time`, at or before the latest reference pose's time:
    /// that of the same time, or the two around it interpolated; else the nearest within
    /// `max_gap`.
    fn reference_at(&self, time: f64) -> Option<PairedReference> {
        let (t1, r1) = self.latest_reference?;
        if time == t1 {
            return Some(PairedReference { pose: r1, gap: 0.0 });
        }
        if let Some((t0, r0)) = self.previous_reference {
            if time == t0 {
                return Some(PairedReference { pose: r0, gap: 0.0 });
            }
            if t0 < time && time - t0 <= self.max_gap && t1 - time <= self.max_gap {
                let s = (time - t0) / (t1 - t0);
                if let Some(pose) = interpolate(&r0, &r1, s) {
                    let gap = (time - t0).min(t1 - time);
                    return Some(PairedReference { pose, gap });
                }
            }
            if time < t0 {
                return (t0 - time <= self.max_gap).then_some(PairedReference {
                    pose: r0,
                    gap: t0 - time,
                });
            }
        }
        let gap = (t1 - time).abs();
        (gap <= self.max_gap).then_some(PairedReference { pose: r1, gap })
    }

    /// A held pose no later reference pose will reach: the latest within `max_gap`.
    fn pair_with_latest(&mut self, held: Held, out: &mut VecDeque<LiveEvent>) {
        let reference = self.latest_reference.and_then(|(t, r)| {
            let gap = (held.time - t).abs();
            (gap <= self.max_gap).then_some(PairedReference { pose: r, gap })
        });
        self.push(held, reference, out);
    }

    /// Pushes a tool pose with its reference pose, or the reason it has none.
    fn push(&self, held: Held, reference: Option<PairedReference>, out: &mut VecDeque<LiveEvent>) {
        let name = self.reference.clone().unwrap_or_default();
        match reference {
            Some(reference) => out.push_back(LiveEvent::Pose(LivePose {
                time: held.time,
                received: held.received,
                device: held.device,
                pose: held.pose,
                reference: Some(reference),
            })),
            None => {
                let reason = if self.latest_reference.is_some() || self.previous_reference.is_some()
                {
                    SkipReason::StaleReference { reference: name }
                } else {
                    SkipReason::NoReference {
                        reference: Some(name),
                    }
                };
                out.push_back(LiveEvent::Skipped {
                    device: held.device,
                    reason,
                });
            }
        }
    }
}

/// The pose a fraction `s` (0..1) of the way from `a` to `b`: the rotation by slerp (the
/// shorter way), the translation linearly. `None` for rotations half a turn apart, where
/// no way is the shorter.
fn interpolate(
    a: &Pose<Reference, Tracker>,
    b: &Pose<Reference, Tracker>,
    s: f64,
) -> Option<Pose<Reference, Tracker>> {
    let q = a.quaternion().try_slerp(&b.quaternion(), s, 1e-9)?;
    let t = a.translation().lerp(b.translation(), s);
    Pose::from_quaternion([t.x, t.y, t.z], [q.w, q.i, q.j, q.k]).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64) -> Pose<Tool, Tracker> {
        Pose::from_quaternion([x, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]).unwrap()
    }

    #[test]
    fn locks_onto_first_device_and_names_the_others() {
        let mut s = Selector::new(Vec::new(), None, 0.1);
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

    /// A pose `x` along x and turned `deg` degrees about z.
    fn turned(x: f64, deg: f64) -> Pose<Tool, Tracker> {
        let h = deg.to_radians() / 2.0;
        Pose::from_quaternion([x, 0.5 * x, -x], [h.cos(), 0.0, 0.0, h.sin()]).unwrap()
    }

    /// The reference's pose as a `Pose<Reference, Tracker>`.
    fn as_reference(p: &Pose<Tool, Tracker>) -> Pose<Reference, Tracker> {
        Pose::new(*p.rotation(), *p.translation()).unwrap()
    }

    /// The stylus in the reference frame, fixed: what every paired pose must give back.
    fn relative() -> Pose<Tool, Reference> {
        let n = 0.95f64.sqrt();
        Pose::from_quaternion([3.0, -2.0, 150.0], [0.9 / n, 0.1 / n, -0.3 / n, 0.2 / n]).unwrap()
    }

    /// The stylus in the tracker frame when the reference is at `r`.
    fn stylus_at(r: &Pose<Tool, Tracker>) -> Pose<Tool, Tracker> {
        let r = as_reference(r);
        r * relative()
    }

    fn poses(out: &mut VecDeque<LiveEvent>) -> Vec<LivePose> {
        out.drain(..)
            .filter_map(|e| match e {
                LiveEvent::Pose(p) => Some(p),
                _ => None,
            })
            .collect()
    }

    fn assert_relative(p: &LivePose) {
        let got = p.in_reference().unwrap();
        let want = relative();
        let d = (got.rotation() - want.rotation()).abs().max()
            + (got.translation() - want.translation()).abs().max();
        assert!(d < 1e-9, "at {}: {d}", p.time);
    }

    #[test]
    fn a_tool_pose_sent_before_its_frames_reference_pose_pairs_with_that_frame() {
        // A moving reference; each frame sends the stylus first, then the reference,
        // both stamped with the frame's time. Paired with the frame before (the latest
        // reference pose when the stylus arrives), the relative pose would be off by the
        // reference's motion in one frame (10 mm and 3 degrees here).
        let mut s = Selector::new(vec!["S".into()], Some("R".into()), 0.05);
        let mut out = VecDeque::new();
        for k in 0..6 {
            let t = k as f64 * 0.01;
            let r = turned(10.0 * k as f64, 3.0 * k as f64);
            s.offer("S", t, 0.0, Ok(stylus_at(&r)), &mut out);
            s.offer("R", t, 0.0, Ok(r), &mut out);
        }
        let got = poses(&mut out);
        assert_eq!(got.len(), 6);
        for (k, p) in got.iter().enumerate() {
            assert_eq!(p.time, k as f64 * 0.01);
            assert_eq!(p.reference.as_ref().unwrap().gap, 0.0);
            assert_relative(p);
        }
    }

    #[test]
    fn a_reference_at_half_rate_is_interpolated_at_the_tool_poses_time() {
        // The reference moves at a constant velocity and turns at a constant rate about
        // a fixed axis (100 mm/s, 500 deg/s), which slerp and linear interpolation follow
        // exactly; it is sampled every 20 ms, the stylus every 10 ms.
        let truth = |t: f64| turned(100.0 * t, 500.0 * t);
        let mut s = Selector::new(vec!["S".into()], Some("R".into()), 0.05);
        let mut out = VecDeque::new();
        for k in 0..9 {
            let t = k as f64 * 0.01;
            if k % 2 == 0 {
                s.offer("R", t, 0.0, Ok(truth(t)), &mut out);
            }
            s.offer("S", t, 0.0, Ok(stylus_at(&truth(t))), &mut out);
        }
        let got = poses(&mut out);
        assert_eq!(got.len(), 9, "every stylus pose paired");
        for (k, p) in got.iter().enumerate() {
            let gap = p.reference.as_ref().unwrap().gap;
            let want_gap = if k % 2 == 0 { 0.0 } else { 0.01 };
            assert!((gap - want_gap).abs() < 1e-12, "{k}: gap {gap}");
            assert_relative(p);
        }
    }

    #[test]
    fn held_poses_take_the_latest_reference_once_it_stops_and_none_is_lost() {
        let mut s = Selector::new(vec!["S".into()], Some("R".into()), 0.055);
        let mut out = VecDeque::new();
        let r = turned(5.0, 10.0);
        s.offer("R", 0.0, 0.0, Ok(r), &mut out);
        // The reference then stops; the stylus goes on for 0.2 s (it holds still, so
        // pairing with the last reference pose is right while it is recent).
        for k in 1..=20 {
            s.offer("S", k as f64 * 0.01, 0.0, Ok(stylus_at(&r)), &mut out);
        }
        // The connection ends: what is still held comes out too.
        s.flush(&mut out);
        let events: Vec<LiveEvent> = out.drain(..).collect();
        assert_eq!(events.len(), 20, "one event per stylus pose");
        for (k, e) in (1..=20).zip(&events) {
            let t = k as f64 * 0.01;
            match e {
                // Within 0.055 s of the last reference pose: paired with it.
                LiveEvent::Pose(p) if t <= 0.055 => {
                    assert_eq!(p.time, t);
                    assert!((p.reference.as_ref().unwrap().gap - t).abs() < 1e-12);
                    assert_relative(p);
                }
                LiveEvent::Skipped { reason, .. } if t > 0.055 => {
                    assert!(
                        matches!(reason, SkipReason::StaleReference { .. }),
                        "{reason:?}"
                    );
                }
                other => panic!("at {t}: {other:?}"),
            }
        }
        // Held no longer than the gap: when the stylus pose at 0.2 s arrived, those
        // before 0.145 s had been given out already (before the flush).
    }

    #[test]
    fn a_held_pose_is_released_before_an_invalid_reference_message_and_a_new_connection() {
        let mut s = Selector::new(vec!["S".into()], Some("R".into()), 0.05);
        let mut out = VecDeque::new();
        let r = turned(1.0, 2.0);
        s.offer("R", 1.00, 0.0, Ok(r), &mut out);
        s.offer("S", 1.01, 0.0, Ok(stylus_at(&r)), &mut out);
        assert!(out.is_empty(), "held for the next reference pose");
        // The reference goes out of view: the held pose takes the last valid one.
        let invalid = Err(SkipReason::Status {
            tool: None,
            status: "MISSING".into(),
        });
        s.offer("R", 1.02, 0.0, invalid, &mut out);
        let got = poses(&mut out);
        assert_eq!(got.len(), 1);
        assert_relative(&got[0]);
        // Then a pose with no reference known at all: held, and at a reconnection
        // given out as having none.
        s.offer("S", 1.03, 0.0, Ok(stylus_at(&r)), &mut out);
        assert!(out.is_empty());
        s.reset(&mut out);
        assert!(
            matches!(
                out.pop_front(),
                Some(LiveEvent::Skipped {
                    reason: SkipReason::NoReference { .. },
                    ..
                })
            ),
            "{out:?}"
        );
        // After the reconnection the old reference pose is forgotten: a stylus pose
        // waits for a reference pose of the new connection.
        s.offer("S", 2.0, 0.0, Ok(stylus_at(&r)), &mut out);
        s.offer("R", 2.0, 0.0, Ok(r), &mut out);
        let got = poses(&mut out);
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].reference.as_ref().unwrap().gap, 0.0);
    }

    #[test]
    fn held_poses_are_bounded_when_the_clocks_disagree() {
        // The tool's clock stands still and the reference's is far behind: no reference
        // pose ever reaches the tool's time, and no tool pose is older than another.
        let mut s = Selector::new(vec!["S".into()], Some("R".into()), 0.05);
        let mut out = VecDeque::new();
        s.offer("R", 1.0, 0.0, Ok(turned(0.0, 0.0)), &mut out);
        for _ in 0..5000 {
            s.offer("S", 5.0, 0.0, Ok(turned(1.0, 0.0)), &mut out);
        }
        assert_eq!(out.len(), 5000 - MAX_HELD, "held no more than MAX_HELD");
        s.flush(&mut out);
        assert_eq!(out.len(), 5000);
        assert!(out.iter().all(|e| matches!(
            e,
            LiveEvent::Skipped {
                reason: SkipReason::StaleReference { .. },
                ..
            }
        )));
    }
}
