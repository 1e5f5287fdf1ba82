//! Recordings one pivot cannot fit, and why.
//!
//! A single-pivot answer is only a tip when the residuals are a tracker's noise. Optical
//! and electromagnetic trackers report a tool's position to well under 2 mm per
//! coordinate (optical 0.05-0.5 mm, electromagnetic 0.5-1.5 mm) and its orientation to
//! well under 1 degree (0.01-0.3 degrees): [`TrackerBounds`] takes those generous limits,
//! and a fit whose noise model or residuals lie beyond them ([`TrackerBounds::exceeded`])
//! is not of one tool rotating about one fixed point. [`diagnose`] then names the cause,
//! from the poses alone:
//!
//! - several divots visited in turn (a phantom registration), found by the segmenter
//!   ([`crate::segment::multi_pivot`]) as stretches at rest about different points, with
//!   motion between them, that a joint fit explains within a tracker's noise;
//! - a divot that moved: the same, but with the tip going from one point to the other
//!   without travelling between them (the phantom bumped: between the two stretches the
//!   tip stays near one point or the other), or the points at rest drifting;
//! - the poses of two tools in one stream: the recording splits (alternate poses, or two
//!   groups by position) into two parts that each fit one pivot within a tracker's noise;
//! - no pivot at all: no stretch of the recording holds the tip still (within a
//!   tracker's noise) while the tool rotates, or the stretches that seem to drift every
//!   way at once (a hand wandering);
//! - otherwise the tip off the divot in most poses (slips beyond the robust search's
//!   breakdown point), or motion no single pivot explains.

use crate::accumulator::Accumulator;
use crate::error::{CalibrationError, DivotMotion};
use crate::frame::{Frame, Reference, Tool};
use crate::noise::NoiseModel;
use crate::pose::Pose;
use crate::segment::{self, MultiPivot, MIN_DIVOT_POSES};
use crate::solution::Solution;
use nalgebra::Vector3;

/// Translation noise no tracker exceeds, per coordinate, in millimetres: optical trackers
/// give 0.05-0.5 mm and electromagnetic ones 0.5-1.5 mm, so 2 mm is generous.
pub const MAX_TRANS_SD_MM: f64 = 2.0;

/// Rotation noise no tracker exceeds, per axis, in degrees (trackers give 0.01-0.3).
pub const MAX_ROT_SD_DEG: f64 = 1.0;

/// Without a known unit, the translation limit as a fraction of the tip's distance from
/// the tool origin: tools are 100-300 mm long, so this is 1.5-4.5 mm on them, and on a
/// 70 mm tool still above an electromagnetic sensor's 1 mm.
pub const UNITLESS_TRANS_RATIO: f64 = 0.015;

/// Fewest poses in the divots of a recording that has a pivot, as a fraction of the
/// poses: below it the stretches at rest are incidental (a hand pausing).
const MIN_RESTING_FRACTION: f64 = 0.2;

/// Stretches at rest that drift more coherently than this ([`drift_coherence`]) are a
/// divot moving; less, a tip wandering with no point to rest at (measured: 0.2 for a
/// hand wandering, 0.7-1.0 for a phantom drifting 100 mm and turning 10 degrees).
const MIN_DRIFT_COHERENCE: f64 = 0.45;

/// Fewest poses between two stretches at rest at different points for the tip to have
/// been carried from one to the other: fewer, and the point moved under it.
const MIN_TRANSIT_POSES: usize = 3;

/// A frame of the tip this fraction of the distance between two points from both of
/// them has travelled between them (the plane half-way is half the distance from
/// both; a transit of ten frames or more puts one within a twentieth of it).
const MIDWAY: f64 = 0.45;

/// Between two stretches at rest at different points, a tip within this many noise
/// standard deviations (per coordinate) of one of them has not travelled: beyond the
/// 99.97% point of a pose at rest (4.5) with room for the tip lifting or settling.
const JUMP_SIGMAS: f64 = 6.0;

/// The noise a tracker can have, in the units of the poses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerBounds {
    /// Translation noise per coordinate of the poses as solved (input units): with a
    /// reference, the stylus's and the reference's together.
    pub trans_sd: f64,
    /// Rotation noise per axis (radians).
    pub rot_sd: f64,
    /// Whether the poses are relative to a reference (whose rotation noise is carried
    /// to the divot by the divot's distance from the reference's origin).
    pub reference: bool,
}

impl TrackerBounds {
    /// The bounds for poses in a unit of `mm_per_unit` millimetres (`None` when the
    /// input states no unit: then relative to `tip_length`), in frame `W`.
    pub fn new<W: Frame>(mm_per_unit: Option<f64>, tip_length: f64) -> Self {
        let reference = W::NAME == Reference::NAME;
        let per_tool = match mm_per_unit {
            Some(mm) if mm.is_finite() && mm > 0.0 => MAX_TRANS_SD_MM / mm,
            _ => UNITLESS_TRANS_RATIO * tip_length,
        };
        // Relative to a reference both tools' noise adds.
        let trans_sd = if reference {
            per_tool * std::f64::consts::SQRT_2
        } else {
            per_tool
        };
        TrackerBounds {
            trans_sd,
            rot_sd: MAX_ROT_SD_DEG.to_radians(),
            reference,
        }
    }

    /// The largest `rms_distance` these bounds allow a fit with this tip and pivot:
    /// `E|r|^2 = 3 sd_t^2 + 2 (sd_r L)^2` for translation noise plus rotation noise
    /// carried to the tip by its distance `L` from the tool origin (and, relative to a
    /// reference, the reference's rotation noise carried to the divot).
    pub fn rms_limit(&self, tip_length: f64, pivot_distance: f64) -> f64 {
        let carried = |l: f64| 2.0 * (self.rot_sd * l).powi(2);
        let mut v = 3.0 * self.trans_sd.powi(2) + carried(tip_length);
        if self.reference {
            v += carried(pivot_distance);
        }
        v.sqrt()
    }

    /// Whether a fit is beyond any tracker's noise: its fitted noise model (when there
    /// is one) beyond either bound, or its residuals beyond [`Self::rms_limit`].
    pub fn exceeded(
        &self,
        noise: Option<&NoiseModel>,
        rms_distance: f64,
        tip_length: f64,
        pivot_distance: f64,
    ) -> bool {
        let model = noise.is_some_and(|n| {
            n.trans_sd > self.trans_sd || n.rot_sd > self.rot_sd * self.rot_factor()
        });
        model || rms_distance > self.rms_limit(tip_length, pivot_distance)
    }

    /// Relative to a reference the reference's rotation noise adds to the stylus's.
    fn rot_factor(&self) -> f64 {
        if self.reference {
            std::f64::consts::SQRT_2
        } else {
            1.0
        }
    }
}

/// The plain one-step fit of some poses: `rms_distance`, the tip and the pivot.
fn plain_fit<'a, W: Frame>(
    poses: impl Iterator<Item = &'a Pose<Tool, W>>,
) -> Option<(f64, Vector3<f64>, Vector3<f64>, usize)> {
    let poses: Vec<&Pose<Tool, W>> = poses.collect();
    let mut acc = Accumulator::<W>::new();
    poses.iter().for_each(|p| acc.add(p));
    let s = Solution::from_accumulator(&acc).ok()?;
    let ss: f64 = poses.iter().map(|p| s.residual(p).norm_squared()).sum();
    Some((
        (ss / poses.len().max(1) as f64).sqrt(),
        s.tip.coords,
        s.pivot.coords,
        poses.len(),
    ))
}

/// Why one pivot cannot fit `poses`, whose single-pivot fit is beyond `bounds` (a
/// tracker's noise): one of the variants of [`CalibrationError`] that say so.
pub fn diagnose<W: Frame>(poses: &[Pose<Tool, W>], bounds: &TrackerBounds) -> CalibrationError {
    let in_reference = W::NAME == Reference::NAME;
    let n = poses.len();
    let mp = segment::multi_pivot(poses).ok();
    if let Some(mp) = &mp {
        if let Some(e) = divots(poses, mp, bounds, in_reference) {
            return e;
        }
    }
    if let Some(e) = two_tools(poses, bounds) {
        return e;
    }
    // Stretches at rest count where they hold the tip within a tracker's noise: with
    // no pivot the segmenter's noise scale grows until everything is "at rest".
    let resting = mp
        .as_ref()
        .filter(|m| within_noise(m, bounds))
        .map_or(0, |m| m.pivot_poses.iter().sum::<usize>());
    let single = plain_fit(poses.iter());
    let rms_distance = single.map_or(f64::NAN, |s| s.0);
    if (resting as f64) < MIN_RESTING_FRACTION * n as f64 {
        return CalibrationError::NoPivot {
            poses: n,
            resting,
            rms_distance,
        };
    }
    let limit = single.map_or(f64::NAN, |(_, tip, pivot, _)| {
        bounds.rms_limit(tip.norm(), pivot.norm())
    });
    CalibrationError::BeyondNoise {
        poses: n,
        rms_distance,
        limit,
    }
}

/// How much the stretches at rest drift the same way: the length of the sum of their
/// drifts (slope times length) over the sum of their lengths, 1 when all go one way, near
/// 0 for a tip wandering at random; and the drift over the recording at their mean rate.
fn drift_coherence<W: Frame>(poses: &[Pose<Tool, W>], mp: &MultiPivot<W>) -> (f64, f64) {
    let mut sum = Vector3::zeros();
    let mut total = 0.0;
    for s in &mp.segments {
        let m = s.last - s.first + 1;
        if m < 3 {
            continue;
        }
        let centre = (s.first + s.last) as f64 / 2.0;
        let mut sxx = 0.0;
        let mut sxq = Vector3::zeros();
        for (i, p) in poses.iter().enumerate().take(s.last + 1).skip(s.first) {
            let x = i as f64 - centre;
            sxx += x * x;
            sxq += (p.rotation() * mp.tip + p.translation()) * x;
        }
        // The drift over the stretch: slope times its length.
        let drift = sxq / sxx * m as f64;
        sum += drift;
        total += drift.norm();
    }
    let (Some(first), Some(last)) = (mp.segments.first(), mp.segments.last()) else {
        return (0.0, 0.0);
    };
    let resting: usize = mp.segments.iter().map(|s| s.last - s.first + 1).sum();
    let span = (last.last - first.first) as f64;
    if total > 0.0 {
        (sum.norm() / total, sum.norm() / resting as f64 * span)
    } else {
        (0.0, 0.0)
    }
}

/// Whether a multi-pivot fit's residuals are a tracker's noise.
fn within_noise<W: Frame>(mp: &MultiPivot<W>, bounds: &TrackerBounds) -> bool {
    let pivot_distance = mp.pivots.iter().map(|p| p.norm()).fold(0.0, f64::max);
    (3.0 * mp.residual_variance).sqrt() <= bounds.rms_limit(mp.tip.norm(), pivot_distance)
}

/// Several divots, or one that moved, as the segmenter finds them.
fn divots<W: Frame>(
    poses: &[Pose<Tool, W>],
    mp: &MultiPivot<W>,
    bounds: &TrackerBounds,
    in_reference: bool,
) -> Option<CalibrationError> {
    let k = mp.pivots.len();
    let resting: usize = mp.pivot_poses.iter().sum();
    if k < 2 || (resting as f64) < MIN_RESTING_FRACTION * poses.len() as f64 {
        return None;
    }
    // The stretches' centres apart: the distance the divot moved.
    let centre = |s: &segment::Segment| mp.pivots[s.pivot];
    // Free-hand motion cut into "stretches" loose enough to hold it is no divot.
    if !within_noise(mp, bounds) {
        return None;
    }
    if segment::drifts(poses, mp) {
        let (coherence, distance) = drift_coherence(poses, mp);
        // Drifting every way at once: no point the tip rests at.
        if coherence < MIN_DRIFT_COHERENCE {
            return Some(CalibrationError::NoPivot {
                poses: poses.len(),
                resting: 0,
                rms_distance: plain_fit(poses.iter()).map_or(f64::NAN, |f| f.0),
            });
        }
        return Some(CalibrationError::MovedDivot {
            motion: DivotMotion::Drifted { distance },
            poses: poses.len(),
            in_reference,
        });
    }
    // Consecutive stretches in different points with (almost) no pose between: the
    // tip did not travel, the point under it moved.
    let changes: Vec<&[segment::Segment]> = mp
        .segments
        .windows(2)
        .filter(|w| w[0].pivot != w[1].pivot)
        .collect();
    let sd = mp.residual_variance.max(0.0).sqrt();
    let jumped = |w: &&[segment::Segment]| {
        let (a, b) = (centre(&w[0]), centre(&w[1]));
        // Carried from one divot to the other, the tip crosses the plane half-way
        // between them (a frame of a transit of ten or more lands within a twentieth of
        // their distance of it); when the divot moves under it, it stays at one point
        // or the other, within the noise.
        let d = (a - b).norm();
        let near = (JUMP_SIGMAS * sd).max(0.25 * d).min(MIDWAY * d);
        let between = &poses[w[0].last + 1..w[1].first];
        between.len() < MIN_TRANSIT_POSES
            || between.iter().all(|p| {
                let q = p.rotation() * mp.tip + p.translation();
                (q - a).norm().min((q - b).norm()) <= near
            })
    };
    // A moved divot only when every change of point is a jump: where the tip travelled
    // between some of them, the recording visits several divots (and a jitter may cut
    // one stretch in two).
    let jump = changes
        .iter()
        .all(jumped)
        .then(|| changes.first())
        .flatten();
    if let Some(w) = jump {
        return Some(CalibrationError::MovedDivot {
            motion: DivotMotion::Jumped {
                distance: (centre(&w[1]) - centre(&w[0])).norm(),
                at: w[1].first,
            },
            poses: poses.len(),
            in_reference,
        });
    }
    let (nearest, farthest) = mp
        .distances
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), d| {
            (lo.min(d.distance), hi.max(d.distance))
        });
    Some(CalibrationError::SeveralDivots {
        divots: k,
        resting,
        poses: poses.len(),
        nearest,
        farthest,
        in_reference,
    })
}

/// Two tools' poses in one stream: alternate poses, or two groups by position, each
/// fitting one pivot within a tracker's noise where all together do not.
fn two_tools<W: Frame>(
    poses: &[Pose<Tool, W>],
    bounds: &TrackerBounds,
) -> Option<CalibrationError> {
    let n = poses.len();
    if n < 4 * MIN_DIVOT_POSES {
        return None;
    }
    let mut groupings: Vec<Vec<bool>> = vec![(0..n).map(|i| i % 2 == 0).collect()];
    if let Some(g) = two_means(poses) {
        groupings.push(g);
    }
    for g in groupings {
        let a = plain_fit(poses.iter().zip(&g).filter(|(_, &b)| b).map(|(p, _)| p));
        let b = plain_fit(poses.iter().zip(&g).filter(|(_, &b)| !b).map(|(p, _)| p));
        let (Some(a), Some(b)) = (a, b) else {
            continue;
        };
        let fits = |f: &(f64, Vector3<f64>, Vector3<f64>, usize)| {
            f.3 >= MIN_DIVOT_POSES && f.0 <= bounds.rms_limit(f.1.norm(), f.2.norm())
        };
        if fits(&a) && fits(&b) {
            return Some(CalibrationError::TwoTools {
                poses: [a.3, b.3],
                tips: [a.1.into(), b.1.into()],
                pivot_distance: (a.2 - b.2).norm(),
            });
        }
    }
    None
}

/// Two groups of poses by position (k-means of the translations, from the first pose
/// and the pose farthest from it): two tools seen together are apart.
fn two_means<W: Frame>(poses: &[Pose<Tool, W>]) -> Option<Vec<bool>> {
    let t = |i: usize| *poses[i].translation();
    let mut a = t(0);
    let far = (0..poses.len()).max_by(|&i, &j| (t(i) - a).norm().total_cmp(&(t(j) - a).norm()))?;
    let mut b = t(far);
    let mut group = vec![true; poses.len()];
    for _ in 0..20 {
        let mut sums = [Vector3::zeros(), Vector3::zeros()];
        let mut counts = [0usize; 2];
        for (i, g) in group.iter_mut().enumerate() {
            *g = (t(i) - a).norm() <= (t(i) - b).norm();
            let k = usize::from(!*g);
            sums[k] += t(i);
            counts[k] += 1;
        }
        if counts.contains(&0) {
            return None;
        }
        let (na, nb) = (sums[0] / counts[0] as f64, sums[1] / counts[1] as f64);
        let still = (na - a).norm() + (nb - b).norm() <= 1e-9 * (1.0 + na.norm());
        a = na;
        b = nb;
        if still {
            break;
        }
    }
    Some(group)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Tracker;

    #[test]
    fn bounds_allow_every_tracker_and_no_more() {
        let mm = TrackerBounds::new::<Tracker>(Some(1.0), 200.0);
        let ok = |t, r| !mm.exceeded(Some(&NoiseModel::from_degrees(t, r)), 0.0, 200.0, 1000.0);
        // Optical, electromagnetic at its worst: within.
        assert!(ok(0.25, 0.05) && ok(1.5, 0.5));
        // The noise a phantom registration fitted with one pivot: no tracker's.
        assert!(!ok(8.5, 7.4) && !ok(2.5, 0.1) && !ok(0.2, 1.2));
        // Residuals: 3 * 2^2 + 2 * (200 * 1 deg)^2 under the square root, 6.0.
        assert!((mm.rms_limit(200.0, 1000.0) - 6.03).abs() < 0.01);
        assert!(mm.exceeded(None, 6.1, 200.0, 1000.0) && !mm.exceeded(None, 5.9, 200.0, 1000.0));
        // Metres: the same 2 mm.
        let m = TrackerBounds::new::<Tracker>(Some(1000.0), 0.2);
        assert!((m.trans_sd - 0.002).abs() < 1e-12);
        // No unit: 1.5% of the tool.
        let unitless = TrackerBounds::new::<Tracker>(None, 160.0);
        assert!((unitless.trans_sd - 2.4).abs() < 1e-12);
        // Relative to a reference, two tools' noise, and the reference's turn carried
        // to the divot.
        let r = TrackerBounds::new::<Reference>(Some(1.0), 200.0);
        assert!((r.trans_sd - 2.0 * std::f64::consts::SQRT_2).abs() < 1e-12);
        assert!(r.rms_limit(200.0, 150.0) > mm.rms_limit(200.0, 150.0));
        assert!(!r.exceeded(Some(&NoiseModel::from_degrees(2.5, 1.2)), 0.0, 200.0, 150.0));
    }
}
