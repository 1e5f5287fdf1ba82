//! Planning a recording before anyone records: from the Cramér–Rao bound of the planned
//! motion ([`Design`]: the shaft tilted uniformly over a cone and spun about itself, the
//! tracker's translation and rotation noise), the 95% tip uncertainty any unbiased
//! estimator can reach, the poses that reach a wanted uncertainty, or the cone.
//!
//! The uncertainty is the largest semi-axis of the 95% ellipsoid of the bound,
//! `sqrt(chi2_3(0.95) * lambda_max(CRB))`: the same "95% radius" that a calibration
//! reports and a live run's coverage target stops on. The bound falls as `1/sqrt(n)`, so
//! the poses needed follow exactly; the cone needed is found by bisection. The command
//! line's `plan` and the Python `plan` both answer through [`plan`].

use crate::crb::Design;
use crate::NoiseModel;
use nalgebra::{Matrix3, SymmetricEigen};

use crate::noise::CHI2_3_95;

/// The widest cone planned (degrees): beyond it the tool hits the phantom.
pub const MAX_CONE_DEG: f64 = 80.0;

/// The most poses a plan may ask for.
const MAX_POSES: f64 = 1e9;

/// What is asked: two of the target uncertainty, the poses and the cone, and the rest of
/// the motion and the tracker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Question {
    /// The 95% tip uncertainty wanted (largest semi-axis of the 95% ellipsoid).
    pub target_ci: Option<f64>,
    /// Poses planned.
    pub poses: Option<usize>,
    /// Half-angle of the cone the shaft sweeps (degrees).
    pub cone_deg: Option<f64>,
    /// Spin about the shaft, each side (degrees).
    pub spin_deg: f64,
    /// Distance from the tool's origin to the tip.
    pub tool_length: f64,
    /// The tracker's noise.
    pub noise: NoiseModel,
    /// The tracker's stated RMS accuracy, whose systematic error adds a part to the
    /// tip's covariance that more poses do not shrink ([`crate::accuracy`]); `None`
    /// plans for the noise alone.
    pub tracker_accuracy: Option<crate::accuracy::Accuracy>,
}

/// Which of the three a plan worked out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Answer {
    /// The poses needed for the target with the cone given.
    Poses,
    /// The smallest cone with which the poses given reach the target.
    Cone,
    /// The uncertainty the poses and cone given can reach.
    Ci,
}

impl Answer {
    /// The name `plan --json` prints (`"poses"`, `"cone"`, `"ci"`).
    pub fn name(self) -> &'static str {
        match self {
            Answer::Poses => "poses",
            Answer::Cone => "cone",
            Answer::Ci => "ci",
        }
    }
}

/// A plan: the motion settled on and what its bound reaches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plan {
    /// What was worked out.
    pub answer: Answer,
    /// Poses.
    pub poses: usize,
    /// Cone half-angle (degrees; a worked-out cone is rounded up to 0.01).
    pub cone_deg: f64,
    /// The 95% radius of the bound with these poses and this cone.
    pub tip_ci95: f64,
    /// `sqrt(trace CRB)`: the smallest RMS 3D tip error.
    pub tip_rms_bound: f64,
    /// With the tracker's accuracy: the 95% radius of its part alone at this cone,
    /// which no number of poses goes below.
    pub accuracy_ci95: Option<f64>,
}

/// Why no plan.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The motion cannot determine the tip (no tilt, or no spin and no tilt).
    #[error("this motion cannot determine the tip: tilt the tool (a cone above 0 deg) and spin it about the shaft")]
    Undetermined,
    /// The target needs an absurd number of poses at this cone.
    #[error("a 95% tip radius of {target} needs more than 1e9 poses at a {cone} deg cone")]
    TooManyPoses {
        /// Target asked.
        target: f64,
        /// Cone given.
        cone: f64,
    },
    /// The poses given do not reach the target even with the widest cone.
    #[error("{poses} poses do not reach a 95% tip radius of {target} even with a {MAX_CONE_DEG} deg cone ({at_widest:.4}); record more poses")]
    Unreachable {
        /// Poses given.
        poses: usize,
        /// Target asked.
        target: f64,
        /// The 95% radius at [`MAX_CONE_DEG`].
        at_widest: f64,
    },
    /// The target is below what the tracker's accuracy allows at this cone, whatever
    /// the number of poses.
    #[error("a 95% tip radius of {target} cannot be reached at a {cone} deg cone with any number of poses: the tracker's accuracy alone gives {floor:.4}, which more poses do not shrink; widen the cone or accept a larger radius")]
    BelowAccuracy {
        /// Target asked.
        target: f64,
        /// Cone given.
        cone: f64,
        /// The 95% radius of the accuracy's part alone.
        floor: f64,
    },
    /// A value the question cannot take ([`Question::check`]; the caller words it with
    /// its name of the parameter).
    #[error(transparent)]
    Input(#[from] crate::InputError),
    /// Not two of the three were given (the caller words which options to give).
    #[error(
        "a plan needs the cone with the target or with the poses, or the poses with the target"
    )]
    Incomplete,
}

/// The 95% radius of the bound for `design` (None: the motion does not determine the
/// tip).
pub fn ci95(design: &Design) -> Option<f64> {
    let b: Matrix3<f64> = design.tip_bound()?;
    let l = SymmetricEigen::new((b + b.transpose()) * 0.5)
        .eigenvalues
        .max();
    (l.is_finite() && l > 0.0).then(|| (CHI2_3_95 * l).sqrt())
}

/// Answers `q` (its numbers already checked to be in range by the caller, who names
/// them in its own terms).
pub fn plan(q: &Question) -> Result<Plan, PlanError> {
    q.check()?;
    let planner = Planner { q };
    let (answer, poses, cone) = match (q.target_ci, q.poses, q.cone_deg) {
        (Some(target), _, Some(cone)) => (Answer::Poses, planner.poses_for(target, cone)?, cone),
        (None, Some(n), Some(cone)) => (Answer::Ci, n, cone),
        (Some(target), Some(n), None) => (Answer::Cone, n, planner.cone_for(target, n)?),
        _ => return Err(PlanError::Incomplete),
    };
    let d = planner.design(poses, cone);
    let sys = planner.systematic(cone);
    Ok(Plan {
        answer,
        poses,
        cone_deg: cone,
        tip_ci95: planner.radius(poses, cone).ok_or(PlanError::Undetermined)?,
        tip_rms_bound: d.tip_rms_bound().ok_or(PlanError::Undetermined)?,
        accuracy_ci95: sys.map(|s| crate::accuracy::radius95(&s)),
    })
}

/// The question's designs and their radii, shared by the three kinds of answer.
struct Planner<'a> {
    q: &'a Question,
}

impl Planner<'_> {
    /// The design of `poses` poses over a cone of `cone` degrees.
    fn design(&self, poses: usize, cone: f64) -> Design {
        Design {
            poses,
            cone_deg: cone,
            spin_deg: self.q.spin_deg,
            tool_length: self.q.tool_length,
            noise: self.q.noise,
        }
    }

    /// The accuracy's part of the tip covariance at a cone: the same for any poses.
    fn systematic(&self, cone: f64) -> Option<Matrix3<f64>> {
        self.q
            .tracker_accuracy
            .and_then(|a| self.design(1, cone).accuracy_tip_covariance(a))
    }

    /// The 95% radius of n poses at a cone: the bound, plus the accuracy's part.
    fn radius(&self, n: usize, cone: f64) -> Option<f64> {
        let b = self.design(n, cone).tip_bound()?;
        let c = match self.systematic(cone) {
            Some(s) => b + s,
            None => b,
        };
        let l = SymmetricEigen::new((c + c.transpose()) * 0.5)
            .eigenvalues
            .max();
        (l.is_finite() && l > 0.0).then(|| (CHI2_3_95 * l).sqrt())
    }

    /// The fewest poses whose 95% radius at `cone` is at most `target` (at least 3).
    fn poses_for(&self, target: f64, cone: f64) -> Result<usize, PlanError> {
        // The bound of n poses is that of one over sqrt(n).
        let one = ci95(&self.design(1, cone)).ok_or(PlanError::Undetermined)?;
        let n = match self.systematic(cone) {
            None => (one / target).powi(2).ceil(),
            Some(s) => {
                let floor = crate::accuracy::radius95(&s);
                if floor >= target {
                    return Err(PlanError::BelowAccuracy {
                        target,
                        cone,
                        floor,
                    });
                }
                self.poses_above_floor(target, cone, one)?
            }
        };
        if !(n.is_finite() && n < MAX_POSES) {
            return Err(PlanError::TooManyPoses { target, cone });
        }
        Ok((n as usize).max(3))
    }

    /// With the tracker's accuracy the radius falls with n towards its floor, not as
    /// one over sqrt(n): the fewest poses below the target, by bisection from the
    /// count without it (`one` is the radius of a single pose).
    fn poses_above_floor(&self, target: f64, cone: f64, one: f64) -> Result<f64, PlanError> {
        let reaches = |n: f64| self.radius(n as usize, cone).is_some_and(|r| r <= target);
        if !reaches(MAX_POSES) {
            return Err(PlanError::TooManyPoses { target, cone });
        }
        let (mut lo, mut hi) = (1.0f64, (one / target).powi(2).ceil().max(1.0));
        while !reaches(hi) {
            lo = hi;
            hi = (hi * 2.0).min(MAX_POSES);
        }
        while hi - lo > 1.0 {
            let mid = ((lo + hi) / 2.0).floor();
            if reaches(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Ok(if reaches(lo) { lo } else { hi })
    }

    /// The narrowest cone (to 0.01 degree, rounded up) at which `n` poses reach
    /// `target`, by bisection.
    fn cone_for(&self, target: f64, n: usize) -> Result<f64, PlanError> {
        let at = |c: f64| self.radius(n, c).unwrap_or(f64::INFINITY);
        if at(MAX_CONE_DEG) > target {
            return Err(PlanError::Unreachable {
                poses: n,
                target,
                at_widest: at(MAX_CONE_DEG),
            });
        }
        let (mut lo, mut hi) = (0.1, MAX_CONE_DEG);
        if at(lo) <= target {
            hi = lo;
        }
        for _ in 0..50 {
            if hi - lo < 1e-3 {
                break;
            }
            let mid = 0.5 * (lo + hi);
            if at(mid) <= target {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Ok((hi * 100.0).ceil() / 100.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn question(target: Option<f64>, poses: Option<usize>, cone: Option<f64>) -> Question {
        Question {
            target_ci: target,
            poses,
            cone_deg: cone,
            spin_deg: 180.0,
            tool_length: 180.0,
            noise: NoiseModel::from_degrees(0.25, 0.05),
            tracker_accuracy: None,
        }
    }

    fn radius(poses: usize, cone: f64) -> f64 {
        let q = question(None, Some(poses), Some(cone));
        plan(&q).unwrap().tip_ci95
    }

    /// The poses asked for are the fewest that reach the target: one fewer does not.
    #[test]
    fn the_poses_are_the_fewest_that_reach_the_target() {
        let p = plan(&question(Some(0.2), None, Some(30.0))).unwrap();
        assert_eq!(p.answer, Answer::Poses);
        assert!(p.tip_ci95 <= 0.2, "{p:?}");
        assert!(radius(p.poses - 1, 30.0) > 0.2, "{p:?}");
        // The bound falls as 1/sqrt(n): four times the poses, half the radius.
        let r = radius(400, 30.0) / radius(100, 30.0);
        assert!((r - 0.5).abs() < 1e-9, "{r}");
    }

    /// The cone worked out reaches the target, and one 0.02 deg narrower does not (it is
    /// rounded up to 0.01 deg from a bisection to 0.001 deg).
    #[test]
    fn the_cone_is_the_narrowest_that_reaches_the_target() {
        let p = plan(&question(Some(0.3), Some(200), None)).unwrap();
        assert_eq!(p.answer, Answer::Cone);
        assert!(p.tip_ci95 <= 0.3 && radius(200, p.cone_deg) <= 0.3, "{p:?}");
        assert!(radius(200, p.cone_deg - 0.02) > 0.3, "{p:?}");
    }

    /// With the tracker's accuracy the radius falls towards a floor that no number of
    /// poses passes: a target above it takes more poses than without the accuracy, one
    /// below it is refused, naming the floor.
    #[test]
    fn the_trackers_accuracy_sets_a_floor() {
        let mut q = question(Some(1.0), None, Some(30.0));
        let plain = plan(&q).unwrap();
        q.tracker_accuracy = Some(crate::accuracy::Accuracy::optical(0.25));
        let with = plan(&q).unwrap();
        let floor = with.accuracy_ci95.unwrap();
        assert!(floor > 0.0 && floor < 1.0, "{with:?}");
        assert!(
            with.poses > plain.poses && with.tip_ci95 <= 1.0,
            "{with:?} {plain:?}"
        );
        let mut fewer = q;
        fewer.target_ci = None;
        fewer.poses = Some(with.poses - 1);
        assert!(plan(&fewer).unwrap().tip_ci95 > 1.0);
        q.target_ci = Some(floor * 0.99);
        assert!(matches!(
            plan(&q),
            Err(PlanError::BelowAccuracy { floor: f, .. }) if (f - floor).abs() < 1e-12
        ));
    }

    /// What cannot be planned is said: no tilt, a target too small for any cone, an
    /// absurd number of poses, and a question with one of the three only.
    #[test]
    fn what_cannot_be_planned_is_refused() {
        assert!(matches!(
            plan(&question(Some(1e-6), Some(100), None)),
            Err(PlanError::Unreachable { poses: 100, .. })
        ));
        assert!(matches!(
            plan(&question(Some(1e-7), None, Some(30.0))),
            Err(PlanError::TooManyPoses { .. })
        ));
        assert_eq!(
            plan(&question(Some(0.2), None, None)),
            Err(PlanError::Incomplete)
        );
        let mut still = question(None, Some(100), Some(30.0));
        still.spin_deg = 0.0;
        still.cone_deg = Some(1e-9);
        assert!(plan(&still).is_err());
    }
}
