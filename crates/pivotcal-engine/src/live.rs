//! A calibration that grows one pose at a time while the user pivots, with the rule
//! that says when it has enough.
//!
//! [`LiveCalibration`] takes each pose as it arrives, keeps the streaming sums (the
//! least-squares tip of every pose so far, in microseconds), re-runs the full
//! calibration ([`crate::calibrate`]: the robust step, the block jackknife's radius,
//! the tracker's accuracy) as the poses grow by a twentieth, and after each pose says
//! whether to stop and why ([`StopReason`]). It holds every pose as the recording
//! file holds it, so [`LiveOutcome::calibrate`] gives the calibration of a file of
//! the same poses.
//!
//! ```
//! use pivotcal_core::{Simulation, Tracker};
//! use pivotcal_engine::{LiveCalibration, Options, StopReason, StopRule};
//!
//! let rec = Simulation::default().generate::<Tracker>();
//! let rule = StopRule { poses: Some(200), ..StopRule::default() };
//! let mut live = LiveCalibration::<Tracker>::new("simulated", Options::default(), rule, None);
//! let mut why = None;
//! for (i, pose) in rec.poses.iter().enumerate() {
//!     let step = live.push(i as f64 / 40.0, i as f64 / 40.0, pose, None);
//!     if let Some(stop) = step.stop {
//!         why = Some(stop);
//!         break;
//!     }
//! }
//! assert_eq!(why, Some(StopReason::Poses { poses: 200 }));
//! let report = live.finish().calibrate(None).unwrap();
//! assert_eq!(report.poses_used, 200);
//! ```

use crate::guide::{self, Guidance, TiltMap};
use crate::source::{PairingRule, Poses, ReferencePairing};
use crate::{LiveReport, Options, Report};
use nalgebra::{Matrix3, Vector3};
use pivotcal_core::{
    accuracy, motion, Accumulator, Calibration, Frame, Pose, Reference, ResidualStats, SkipReason,
    Solution, Tool, Tracker, Warning,
};
use std::collections::VecDeque;

/// When a live calibration has enough. Any rule given stops it; none given, it runs
/// until the caller stops it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StopRule {
    /// Stop once the tip's 95% radius (largest semi-axis, input units) of the full
    /// calibration is below this and the coverage is at least `min_coverage_deg`.
    pub until_ci: Option<f64>,
    /// RMS rotation (degrees) the worst-covered tool-frame direction must have seen
    /// for `until_ci` to stop [`None`: `pivotcal_core::motion::WARN_AXIS_DEG`].
    pub min_coverage_deg: Option<f64>,
    /// Stop after this many poses.
    pub poses: Option<u64>,
    /// Stop once a pose arrives this many seconds after the start.
    pub seconds: Option<f64>,
}

/// Why a live calibration stopped.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum StopReason {
    /// The pose count was reached.
    Poses {
        /// Poses used.
        poses: u64,
    },
    /// The time was up.
    Seconds {
        /// The limit.
        seconds: f64,
    },
    /// The 95% radius fell below the target.
    Radius {
        /// The full calibration's 95% radius.
        radius: f64,
        /// The target.
        target: f64,
    },
    /// The target is below what the tracker's accuracy allows for this motion: the
    /// radius has come down to near that floor, and more poses would not reach it.
    BelowAccuracy {
        /// The full calibration's 95% radius.
        radius: f64,
        /// The radius the tracker's accuracy alone gives this motion.
        floor: f64,
        /// The target.
        target: f64,
        /// The tracker's stated RMS accuracy.
        accuracy: f64,
    },
}

/// What happened with one pose, besides its use.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Note {
    /// The full calibration rejected more poses than the one before it: the tip
    /// slipped out of its divot (or the tool was bumped) while those were taken.
    Rejected {
        /// Poses rejected since the last full calibration.
        new: usize,
        /// Poses rejected in all.
        total: usize,
    },
}

/// The result of one pose.
#[derive(Clone, Debug, PartialEq)]
pub struct Step<W: Frame> {
    /// The pose in the working frame as a recording file holds it (for `--record`),
    /// or `None` when it cannot be used (no reference to pair with).
    pub recorded: Option<Recorded<W>>,
    /// Stop here, for this reason.
    pub stop: Option<StopReason>,
    /// News for the user.
    pub note: Option<Note>,
}

/// The frame a live calibration works in: the tracker's, or a tracked reference's
/// (each tool pose paired with the reference's).
pub trait LiveFrame: Frame {
    /// The tool's pose in this frame.
    fn working(
        tool: &Pose<Tool, Tracker>,
        reference: Option<&Pose<Reference, Tracker>>,
    ) -> Option<Pose<Tool, Self>>;

    /// Appends the record the calibration of the run reads: the recorded pose (the
    /// tracker frame's), or the tool's and the reference's poses (a reference's).
    fn push_record(
        poses: &mut Poses,
        time: f64,
        recorded: &Pose<Tool, Self>,
        tool: &Pose<Tool, Tracker>,
        reference: Option<&Pose<Reference, Tracker>>,
    );
}

impl LiveFrame for Tracker {
    fn working(
        tool: &Pose<Tool, Tracker>,
        _: Option<&Pose<Reference, Tracker>>,
    ) -> Option<Pose<Tool, Tracker>> {
        Some(*tool)
    }

    fn push_record(
        poses: &mut Poses,
        time: f64,
        recorded: &Pose<Tool, Tracker>,
        _: &Pose<Tool, Tracker>,
        _: Option<&Pose<Reference, Tracker>>,
    ) {
        poses.push(Some(time), Ok(*recorded), None);
    }
}

impl LiveFrame for Reference {
    fn working(
        tool: &Pose<Tool, Tracker>,
        reference: Option<&Pose<Reference, Tracker>>,
    ) -> Option<Pose<Tool, Reference>> {
        reference.map(|r| r.inverse() * *tool)
    }

    fn push_record(
        poses: &mut Poses,
        time: f64,
        _: &Pose<Tool, Reference>,
        tool: &Pose<Tool, Tracker>,
        reference: Option<&Pose<Reference, Tracker>>,
    ) {
        poses.push(Some(time), Ok(*tool), reference.map(|r| Ok(*r)));
    }
}

/// A pose as a recording file holds it: the numbers written (translation, and the
/// quaternion scalar first, printed in shortest round-trip form) and the pose they read
/// back as, which is the one calibrated. So the calibration of the poses received and
/// that of the file are one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recorded<W: Frame> {
    /// The pose the numbers read back as.
    pub pose: Pose<Tool, W>,
    /// The translation written.
    pub translation: [f64; 3],
    /// The quaternion written, `[w, x, y, z]`.
    pub quaternion: [f64; 4],
}

/// The record of `pose`.
pub fn as_recorded<W: Frame>(pose: &Pose<Tool, W>) -> Recorded<W> {
    let t = pose.translation();
    let q = pose.quaternion();
    let (translation, quaternion) = ([t.x, t.y, t.z], [q.w, q.i, q.j, q.k]);
    Recorded {
        pose: Pose::from_quaternion(translation, quaternion).unwrap_or(*pose),
        translation,
        quaternion,
    }
}

/// How the reference's poses are paired with the tool's, for the result.
#[derive(Clone, Debug, PartialEq)]
pub struct LivePairing {
    /// The reference's name in the source.
    pub reference: String,
    /// The largest time gap allowed between paired poses (seconds).
    pub max_gap_s: f64,
}

/// Poses of the recent past whose residual is shown against the run's.
const RECENT: usize = 20;

/// The state of a live calibration, for a display.
#[derive(Clone, Debug)]
pub struct LiveStatus {
    /// Poses used.
    pub poses: u64,
    /// The least-squares tip of the poses so far (tool frame), once it can be solved.
    pub tip: Option<Vector3<f64>>,
    /// The tip's 95% radius: the last full calibration's, else the least squares'.
    pub radius: Option<f64>,
    /// Whether `radius` is the full calibration's (the one the stop rule uses).
    pub radius_is_full: bool,
    /// The RMS tip-to-pivot distance over every pose so far.
    pub rms_distance: Option<f64>,
    /// The same over the last poses: above the run's, the tip is moving now.
    pub recent_rms_distance: Option<f64>,
    /// RMS rotation seen by each tool-frame direction, strongest first (degrees).
    pub coverage_deg: [f64; 3],
    /// Poses the last full calibration rejected.
    pub rejected: usize,
    /// The tilt directions covered so far.
    pub map: Option<TiltMap>,
    /// Where to tilt next.
    pub guidance: Option<Guidance>,
    /// The stop rule.
    pub rule: StopRule,
}

/// A calibration fed one pose at a time; see the module's documentation.
#[derive(Debug)]
pub struct LiveCalibration<W: Frame> {
    options: Options,
    rule: StopRule,
    pairing: Option<LivePairing>,
    largest_gap: f64,
    poses: Poses,
    acc: Accumulator<W>,
    /// Every used pose's rotation, for the map, the guidance and the accuracy's floor.
    rotations: Vec<Matrix3<f64>>,
    recent: VecDeque<Pose<Tool, W>>,
    /// The last full calibration's radius and rejections.
    full_radius: Option<f64>,
    rejected: usize,
    next_full: u64,
    stopped: Option<StopReason>,
}

impl<W: LiveFrame> LiveCalibration<W> {
    /// An empty calibration of the source `name` with the calibration's options, the
    /// stop rule and, in a reference's frame, how its poses are paired.
    pub fn new(name: &str, options: Options, rule: StopRule, pairing: Option<LivePairing>) -> Self {
        LiveCalibration {
            options,
            rule,
            pairing,
            largest_gap: 0.0,
            poses: Poses::empty(name, "live"),
            acc: Accumulator::new(),
            rotations: Vec::new(),
            recent: VecDeque::with_capacity(RECENT),
            full_radius: None,
            rejected: 0,
            next_full: 30,
            stopped: None,
        }
    }

    /// Poses used so far.
    pub fn len(&self) -> u64 {
        self.acc.len()
    }

    /// Whether no pose was used yet.
    pub fn is_empty(&self) -> bool {
        self.acc.is_empty()
    }

    /// Why it stopped, once it did.
    pub fn stopped(&self) -> Option<&StopReason> {
        self.stopped.as_ref()
    }

    /// Counts a message that held no usable pose (it is listed in `outliers`).
    pub fn push_unusable(&mut self, reason: SkipReason) {
        self.poses.push(None, Err(reason), None);
    }

    /// Says whether the time is up at `elapsed_s` seconds from the start, with no pose.
    pub fn tick(&mut self, elapsed_s: f64) -> Option<StopReason> {
        let limit = self.rule.seconds.filter(|s| elapsed_s >= *s)?;
        Some(
            self.stopped
                .get_or_insert(StopReason::Seconds { seconds: limit })
                .clone(),
        )
    }

    /// Takes one pose: the tool's at tracker time `time`, `elapsed_s` seconds after the
    /// start, with the reference's and its time gap when one is paired.
    pub fn push(
        &mut self,
        time: f64,
        elapsed_s: f64,
        tool: &Pose<Tool, Tracker>,
        reference: Option<(&Pose<Reference, Tracker>, f64)>,
    ) -> Step<W> {
        let reference_pose = reference.map(|r| r.0);
        let Some(working) = W::working(tool, reference_pose) else {
            let skip = SkipReason::NoReference { reference: None };
            self.poses.push(Some(time), Err(skip), None);
            return Step {
                recorded: None,
                stop: self.tick(elapsed_s),
                note: None,
            };
        };
        let recorded = as_recorded(&working);
        W::push_record(&mut self.poses, time, &recorded.pose, tool, reference_pose);
        if let Some((_, gap)) = reference {
            self.largest_gap = self.largest_gap.max(gap);
        }
        let pose = recorded.pose;
        self.acc.add(&pose);
        self.rotations.push(*pose.rotation());
        if self.recent.len() == RECENT {
            self.recent.pop_front();
        }
        self.recent.push_back(pose);
        let mut step = Step {
            recorded: Some(recorded),
            stop: None,
            note: None,
        };
        if self.stopped.is_none() {
            step.stop = self.rule_stops(elapsed_s, &mut step.note);
            self.stopped.clone_from(&step.stop);
        }
        step
    }

    /// The stop rule after a pose; runs the full calibration when it is due.
    fn rule_stops(&mut self, elapsed_s: f64, note: &mut Option<Note>) -> Option<StopReason> {
        let used = self.acc.len();
        if let Some(poses) = self.rule.poses.filter(|n| used >= *n) {
            return Some(StopReason::Poses { poses });
        }
        if let Some(seconds) = self.rule.seconds.filter(|s| elapsed_s >= *s) {
            return Some(StopReason::Seconds { seconds });
        }
        if used < self.next_full {
            return None;
        }
        // Each run costs about as much as all the poses so far: at a twentieth more
        // poses each time, they add up to about twenty times one run over the end.
        self.next_full = used + (used / 20).max(25);
        let coverage = motion::Motion::from_s_rr(&self.acc.s_rr(), used).direction_spread_deg[2];
        let min_coverage = self.rule.min_coverage_deg.unwrap_or(motion::WARN_AXIS_DEG);
        if self.rule.until_ci.is_some() && coverage < min_coverage {
            return None;
        }
        let report = crate::calibrate(&self.poses, &self.options).ok()?;
        if report.poses_rejected > self.rejected {
            *note = Some(Note::Rejected {
                new: report.poses_rejected - self.rejected,
                total: report.poses_rejected,
            });
        }
        self.rejected = report.poses_rejected;
        self.full_radius = report.tip_ellipsoid.as_ref().map(|e| e.semi_axes[0]);
        let (target, radius) = (self.rule.until_ci?, self.full_radius?);
        if radius < target {
            return Some(StopReason::Radius { radius, target });
        }
        let stated = self.options.accuracy()?;
        let floor = accuracy::tip_covariance(&self.rotations, report.tip, stated)
            .map(|c| accuracy::radius95(&c))?;
        // Evident once the floor is above the target and the noise's part of the radius
        // has shrunk below the floor's, so more of the same motion would not get there.
        (floor >= target && radius <= 1.25 * floor).then_some(StopReason::BelowAccuracy {
            radius,
            floor,
            target,
            accuracy: stated.rms,
        })
    }

    /// The state for a display: tip, radius, residuals, coverage, the map of tilts and
    /// where to tilt next.
    pub fn status(&self) -> LiveStatus {
        let n = self.acc.len();
        let m = motion::Motion::from_s_rr(&self.acc.s_rr(), n);
        let mut status = LiveStatus {
            poses: n,
            tip: None,
            radius: self.full_radius,
            radius_is_full: self.full_radius.is_some(),
            rms_distance: None,
            recent_rms_distance: None,
            coverage_deg: m.direction_spread_deg,
            rejected: self.rejected,
            map: None,
            guidance: None,
            rule: self.rule.clone(),
        };
        let Some(sol) = (n >= 10)
            .then(|| Solution::from_accumulator(&self.acc).ok())
            .flatten()
        else {
            return status;
        };
        let mut recent = ResidualStats::new();
        for p in &self.recent {
            recent.add(&sol.residual(p));
        }
        let tip = sol.tip.coords;
        status.rms_distance = Some((sol.sum_squares / n as f64).sqrt());
        status.recent_rms_distance = Some(recent.figures().rms_distance);
        let cal = Calibration::new(sol, &ResidualStats::new());
        status.radius = status
            .radius
            .or_else(|| Some(cal.tip_ellipsoid(0.95).semi_axes[0]));
        status.tip = Some(tip);
        status.map = guide::tilt_map(&self.rotations, &tip);
        status.guidance = status.map.as_ref().and_then(|map| {
            // The wider the tilts, the smaller every axis of the tip's ellipsoid: ask for
            // the widest the hand has shown it reaches, at least 20 deg (a hand that
            // cannot reach it tilts as far as it goes).
            let reach = map.max_tilt_deg.clamp(20.0, 40.0);
            guide::guidance(&self.acc.s_rr(), self.acc.mean_rotation(), n, map, reach)
        });
        status
    }

    /// Ends the run: the poses as the calibration reads them, and what the stop rule
    /// adds to the result.
    pub fn finish(mut self) -> LiveOutcome {
        if let Some(p) = &self.pairing {
            self.poses.set_pairing(Some(ReferencePairing {
                reference: p.reference.clone(),
                rule: PairingRule::AtToolTime,
                max_gap_s: Some(p.max_gap_s),
                largest_gap_s: self.largest_gap,
            }));
        }
        LiveOutcome {
            poses: self.poses,
            options: self.options,
            until_ci: self.rule.until_ci,
            stopped: self.stopped,
        }
    }
}

/// A finished live run: its poses, and how the run ended.
#[derive(Debug)]
pub struct LiveOutcome {
    /// Every record received, as the calibration reads them.
    pub poses: Poses,
    options: Options,
    until_ci: Option<f64>,
    /// Why it stopped, when its rule stopped it.
    pub stopped: Option<StopReason>,
}

impl LiveOutcome {
    /// Whether `until_ci` was reached.
    pub fn reached(&self) -> bool {
        matches!(self.stopped, Some(StopReason::Radius { .. }))
    }

    /// Adds what the run knows to the calibration of its poses: what the stream lost,
    /// and a warning when the target radius was not reached.
    pub fn amend(&self, report: &mut Report, live: Option<LiveReport>) {
        report.live = live;
        if let Some(StopReason::BelowAccuracy {
            floor,
            target,
            accuracy,
            ..
        }) = self.stopped
        {
            report.warnings.push(Warning::BelowAccuracy {
                target,
                floor,
                accuracy,
            });
        } else if let (Some(target), false) = (self.until_ci, self.reached()) {
            let radius = report
                .tip_ellipsoid
                .as_ref()
                .map_or(f64::NAN, |e| e.semi_axes[0]);
            report
                .warnings
                .push(Warning::Unconverged { radius, target });
        }
    }

    /// The calibration of the poses received, with [`LiveOutcome::amend`]'s additions.
    pub fn calibrate(&self, live: Option<LiveReport>) -> Result<Report, crate::Error> {
        let mut report = crate::calibrate(&self.poses, &self.options)?;
        self.amend(&mut report, live);
        Ok(report)
    }
}
