//! What a calibration's user should know about its answer, as typed values.
//!
//! Each warning carries the numbers it is about, so that a program can act on it
//! (`matches!(w, Warning::Rejected { .. })`) and a person can read it: the
//! [`Display`](std::fmt::Display) form is the sentence. The sentences name no
//! command-line flags; a front end adds its own advice (see [`Warning::remedy`]).

use serde::Serialize;
use std::fmt;

/// The rule by which a robust estimator rejected poses.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[non_exhaustive]
pub enum RejectionRule {
    /// Tip-to-pivot distance above a threshold the caller gave.
    Threshold {
        /// The threshold (input units).
        threshold: f64,
    },
    /// Tip-to-pivot distance beyond a quantile of the fitted noise model.
    NoiseModel {
        /// The quantile (0.999).
        level: f64,
        /// Translation noise per coordinate (input units).
        trans_sd: f64,
        /// Rotation noise (degrees).
        rot_sd_deg: f64,
        /// The largest distance among the poses kept.
        max_inlier: f64,
    },
    /// Zero weight under Tukey's biweight.
    Tukey {
        /// The distance beyond which the weight is zero.
        limit: f64,
    },
    /// A coordinate residual 3 or more standard deviations from the mean (PLUS's rule).
    Sigma3,
    /// In a short recording, a pose the others predict worse than their noise allows
    /// (the deleted-residual F test).
    Discordant {
        /// Its distance from the pivot of the others (input units).
        distance: f64,
        /// The test's p-value, corrected for testing every pose.
        p_value: f64,
    },
}

impl fmt::Display for RejectionRule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RejectionRule::Threshold { threshold } => {
                write!(f, "tip-to-pivot distance above the threshold {threshold}")
            }
            RejectionRule::NoiseModel {
                level,
                trans_sd,
                rot_sd_deg,
                max_inlier,
            } => write!(
                f,
                "tip-to-pivot distance beyond the {:.1}% limit of the fitted noise model (translation {trans_sd:.3}, rotation {rot_sd_deg:.4} deg; inliers reach {max_inlier:.3})",
                level * 100.0
            ),
            RejectionRule::Tukey { limit } => write!(
                f,
                "zero weight under Tukey's biweight (distance beyond {limit:.3} = 5 robust standard deviations)"
            ),
            RejectionRule::Sigma3 => f.write_str(
                "a coordinate residual 3 or more standard deviations from the mean (PLUS's rule)",
            ),
            RejectionRule::Discordant { distance, p_value } => write!(
                f,
                "{distance:.3} from the pivot of the other poses, beyond their noise (deleted-residual F test, p = {p_value:.1e})"
            ),
        }
    }
}

/// The order a recording's quaternions turned out to be in, when it is not the order
/// they were read in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum QuaternionOrder {
    /// The data hold `w, x, y, z` (scalar first) where `x, y, z, w` was read.
    ScalarFirst,
    /// The data hold `x, y, z, w` (scalar last) where `w, x, y, z` was read.
    ScalarLast,
}

impl QuaternionOrder {
    /// The order in words: `w, x, y, z (scalar first)`.
    pub fn words(self) -> &'static str {
        match self {
            QuaternionOrder::ScalarFirst => "w, x, y, z (scalar first)",
            QuaternionOrder::ScalarLast => "x, y, z, w (scalar last)",
        }
    }

    /// The order they were read in, in words.
    pub fn read_as(self) -> &'static str {
        match self {
            QuaternionOrder::ScalarFirst => "x, y, z, w",
            QuaternionOrder::ScalarLast => "w, x, y, z",
        }
    }
}

/// Something about a calibration its user should know.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[non_exhaustive]
pub enum Warning {
    /// The poses differ little in orientation.
    SmallSpread {
        /// RMS angle from the mean orientation (degrees).
        spread_deg: f64,
    },
    /// One tool-frame direction was turned much less than the others.
    WeakDirection {
        /// The direction (tool frame, unit vector).
        axis: [f64; 3],
        /// RMS rotation that direction saw (degrees).
        spread_deg: f64,
        /// RMS rotation of the best-covered direction (degrees).
        best_deg: f64,
        /// The tip's standard deviation along its weakest direction (input units).
        sd: f64,
    },
    /// The residuals are far larger than a tracker's noise.
    LargeResiduals {
        /// `rms_distance` (input units).
        rms_distance: f64,
        /// Length of the tip offset (input units).
        tip_length: f64,
        /// Whether the poses were already relative to a tracked reference (so that
        /// calibrating in its frame is no remedy).
        in_reference: bool,
    },
    /// The poses are so correlated in time that the recording holds fewer independent
    /// stretches than the uncertainty estimate needs.
    CorrelatedPoses {
        /// Poses used.
        poses: usize,
        /// Poses one correlation time spans.
        correlation_poses: f64,
    },
    /// So few poses that the uncertainty estimate is itself rough.
    FewPoses {
        /// Poses used.
        poses: usize,
    },
    /// Rotation noise biases the least-squares tip by a noticeable part of its scatter.
    RotationBias {
        /// Estimated rotation noise (degrees).
        rot_sd_deg: f64,
        /// Expected bias of the tip (input units).
        bias: f64,
        /// The tip's scatter, `sqrt(trace cov)` (input units).
        scatter: f64,
    },
    /// A robust estimator rejected poses.
    Rejected {
        /// Poses rejected.
        rejected: usize,
        /// Poses it was given.
        total: usize,
        /// The rule.
        rule: RejectionRule,
    },
    /// Motion before and after the pivoting was cut away.
    Trimmed {
        /// Poses cut before.
        before: usize,
        /// Poses cut after.
        after: usize,
        /// Input index of the first pose kept.
        first_kept: usize,
        /// Input index of the last pose kept.
        last_kept: usize,
    },
    /// The recording visits several divots.
    Divots {
        /// Divots found.
        divots: usize,
        /// Stretches resting in a divot.
        segments: usize,
        /// Poses of motion between or around them, not used.
        unused: usize,
    },
    /// A recording calibrated with one pivot rests in several divots in turn (a phantom
    /// registration): one pivot cannot fit it, and the answer is not the tip.
    SeveralDivots {
        /// Divots found (stretches where the tip stays put while the tool rotates).
        divots: usize,
        /// Poses resting in them.
        resting: usize,
        /// Poses calibrated.
        poses: usize,
        /// Distance between the two nearest divots (input units).
        nearest: f64,
        /// Distance between the two farthest (input units).
        farthest: f64,
    },
    /// The tool's axis hardly tilted: the motion was mostly spin about it, which leaves
    /// the tip's position along the axis poorly determined.
    LittleTilt {
        /// The largest tilt of the axis (tool origin to tip) from its mean direction
        /// (degrees).
        tilt_max_deg: f64,
        /// The spin about it (degrees).
        spin_deg: f64,
    },
    /// The answer is implausible as read and would be plausible with every pose
    /// inverted: the poses look like `TrackerToTool` transforms read as `ToolToTracker`
    /// (that fits exactly as well, with tip and pivot swapped).
    Inverted {
        /// Distance of the tip from the tool origin as read (input units).
        tip_length: f64,
        /// Distance of the pivot from the tracker origin as read (input units).
        pivot_distance: f64,
        /// The largest tip offset of a hand-held tool, in input units, when the unit is
        /// known and the tip is beyond it.
        beyond: Option<f64>,
    },
    /// The residuals are large as read, and far smaller with the rotations read in
    /// another convention: the quaternion components in another order, the poses
    /// inverted, or both.
    Convention {
        /// The quaternion order that fits, when it is not the one read.
        order: Option<QuaternionOrder>,
        /// Whether the poses fit inverted (`TrackerToTool`).
        inverted: bool,
        /// `rms_distance` as read, on the poses tried (input units).
        rms_as_read: f64,
        /// `rms_distance` in the convention that fits, on the same poses.
        rms: f64,
        /// Poses tried (the first ones of the recording).
        poses: usize,
    },
    /// The recording's last line was cut short (the recorder stopped mid-write) and was
    /// not used.
    CutShort {
        /// Its line (frame, or file of a directory) number.
        line: usize,
    },
    /// A live session ended before the tip's uncertainty reached the target asked for.
    Unconverged {
        /// The tip's 95% radius reached (largest semi-axis, input units).
        radius: f64,
        /// The target radius.
        target: f64,
    },
    /// A live run's target 95% radius is below what the tracker's stated accuracy
    /// allows for the motion recorded: its systematic part does not shrink with more
    /// poses, so the run stopped rather than record for ever.
    BelowAccuracy {
        /// The target radius.
        target: f64,
        /// The 95% radius of the tracker's accuracy alone for this motion.
        floor: f64,
        /// The tracker's stated accuracy.
        accuracy: f64,
    },
}

impl Warning {
    /// What a user can do about it, in terms of the estimators (not of any front end's
    /// flags): `Some` where another choice addresses the cause.
    pub fn remedy(&self) -> Option<Remedy> {
        match self {
            Warning::LargeResiduals {
                in_reference: false,
                ..
            } => Some(Remedy::Reference),
            Warning::RotationBias { .. } => Some(Remedy::CorrectedMethod),
            Warning::SeveralDivots { .. } => Some(Remedy::MultiPivot),
            Warning::Inverted { .. } => Some(Remedy::Invert),
            _ => None,
        }
    }
}

/// A choice that addresses a warning's cause; a front end words it in its own terms.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum Remedy {
    /// Calibrate in the frame of the tracked reference that carries the divot.
    Reference,
    /// Use the estimator corrected for rotation noise.
    CorrectedMethod,
    /// Solve with one pivot per divot.
    MultiPivot,
    /// Read every pose inverted.
    Invert,
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Warning::SmallSpread { spread_deg } => write!(
                f,
                "small orientation spread: the poses differ by only {spread_deg:.1} deg RMS; tilt the tool in a cone of 20-40 deg about its tip for a well-determined tip"
            ),
            Warning::WeakDirection {
                axis,
                spread_deg,
                best_deg,
                sd,
            } => write!(
                f,
                "one direction is poorly determined: the motion turned tool-frame direction [{:.3}, {:.3}, {:.3}] by only {spread_deg:.1} deg RMS (others {best_deg:.1} deg); the tip's standard deviation is {sd:.3} in its weakest direction. Tilt the tool about axes across that direction",
                axis[0], axis[1], axis[2]
            ),
            Warning::LargeResiduals {
                rms_distance,
                tip_length,
                in_reference,
            } => write!(
                f,
                "large residuals: rms_distance {rms_distance:.4} is {:.1}% of the tip offset ({tip_length:.4}); a tracker's noise gives a few tenths of a percent. {}, the tip slipped, or the poses are not of one tool",
                100.0 * rms_distance / tip_length,
                if *in_reference {
                    "The divot may have moved in the reference's frame (is the reference fixed to the phantom that carries it?), the reference's poses may be noisy"
                } else {
                    "The divot may have moved during the recording (if it sits on a tracked phantom or patient, calibrate in that reference's frame)"
                }
            ),
            Warning::CorrelatedPoses {
                poses,
                correlation_poses,
            } => write!(
                f,
                "the poses are correlated in time (errors persist over about {correlation_poses:.0} poses): the {poses} poses span only about {:.0} such times, too few to measure their own scatter well, and the ellipsoid may be too small. Record for longer",
                *poses as f64 / correlation_poses
            ),
            Warning::FewPoses { poses } => write!(
                f,
                "only {poses} poses: the uncertainty estimate itself is rough (fewer than 10 poses)"
            ),
            Warning::RotationBias {
                rot_sd_deg,
                bias,
                scatter,
            } => write!(
                f,
                "rotation noise ({rot_sd_deg:.3} deg) biases this least-squares tip by about {} (its scatter is {}); the uncertainty includes it, and the corrected method removes it",
                Significant(*bias),
                Significant(*scatter)
            ),
            Warning::Rejected {
                rejected,
                total,
                rule,
            } => write!(f, "{rejected} of {total} poses rejected as outliers: {rule}"),
            Warning::Trimmed {
                before,
                after,
                first_kept,
                last_kept,
            } => write!(
                f,
                "trimmed {before} pose(s) of motion before the pivoting and {after} after it (kept poses {first_kept}-{last_kept})"
            ),
            Warning::Divots {
                divots,
                segments,
                unused,
            } => write!(
                f,
                "{divots} divot(s) in {segments} segment(s); {unused} pose(s) of motion between or around them not used"
            ),
            Warning::SeveralDivots {
                divots,
                resting,
                poses,
                nearest,
                farthest,
            } => write!(
                f,
                "several divots: the tip rests in {divots} different divots in turn ({resting} of {poses} poses, the divots {nearest:.1} to {farthest:.1} apart), which one pivot cannot fit: this tip is not to be trusted. Solve with one pivot per divot"
            ),
            Warning::LittleTilt {
                tilt_max_deg,
                spin_deg,
            } => write!(
                f,
                "little tilt: the tool's axis (tool origin to tip) tilted at most {tilt_max_deg:.1} deg from its mean direction (spin about it {spin_deg:.1} deg); spin alone does not fix the tip along that axis. Tilt the tool in a cone of 20-40 deg about its tip"
            ),
            Warning::Inverted {
                tip_length,
                pivot_distance,
                beyond,
            } => {
                write!(
                    f,
                    "the poses look inverted (TrackerToTool): the tip came out {tip_length:.4} from the tool origin, farther than the pivot from the tracker ({pivot_distance:.4})"
                )?;
                if let Some(limit) = beyond {
                    write!(f, " and beyond any hand-held tool ({limit:.4})")?;
                }
                write!(
                    f,
                    ". Read as ToolToTracker, TrackerToTool poses fit exactly as well with tip and pivot swapped; read inverted, the tip would be {pivot_distance:.4} from the tool origin"
                )
            }
            Warning::Convention {
                order,
                inverted,
                rms_as_read,
                rms,
                poses,
            } => {
                let how = match (order, inverted) {
                    (Some(o), false) => format!(
                        "the quaternions hold {}, not {} as read",
                        o.words(),
                        o.read_as()
                    ),
                    (Some(o), true) => format!(
                        "the quaternions hold {}, not {} as read, and the poses are inverted (TrackerToTool)",
                        o.words(),
                        o.read_as()
                    ),
                    (None, _) => "the poses are inverted (TrackerToTool)".to_string(),
                };
                write!(
                    f,
                    "the rotations look read in the wrong convention: {how}. Read that way the first {poses} poses fit with rms_distance {rms:.4} instead of {rms_as_read:.4}"
                )
            }
            Warning::CutShort { line } => write!(
                f,
                "the last line ({line}) was cut short, as when the recorder is killed mid-write or the disk fills; it was left out and the rest of the recording used"
            ),
            Warning::Unconverged { radius, target } => write!(
                f,
                "stopped before the tip's 95% radius went below the target {target} with sufficient coverage: the tip is {radius:.4} by its 95% radius"
            ),
            Warning::BelowAccuracy {
                target,
                floor,
                accuracy,
            } => write!(
                f,
                "the target 95% radius {target} cannot be reached: the tracker's accuracy ({accuracy} RMS) alone gives this motion a 95% radius of {floor:.4}, which more poses do not shrink, so the run stopped (tilt the tool wider to lower it, or ask for a larger radius)"
            ),
        }
    }
}

/// A length to three significant digits in plain decimals: a long recording's bias and
/// scatter are thousandths of a millimetre, which three decimals would show as 0.000.
struct Significant(f64);

impl fmt::Display for Significant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        if v == 0.0 || !v.is_finite() || v.abs() >= 1.0 {
            return write!(f, "{v:.3}");
        }
        // Decimals for three significant digits, at most 12 (a picometre in mm).
        let decimals = (2 - v.abs().log10().floor() as i32).clamp(3, 12) as usize;
        write!(f, "{v:.decimals$}")
    }
}

#[cfg(test)]
mod significant_tests {
    use super::Significant;

    #[test]
    fn three_significant_digits_below_one() {
        for (v, want) in [
            (0.000_456_7, "0.000457"),
            (0.001_04, "0.00104"),
            (0.0123, "0.0123"),
            (0.25, "0.250"),
            (3.2468, "3.247"),
            (0.0, "0.000"),
        ] {
            assert_eq!(Significant(v).to_string(), want, "{v}");
        }
    }
}
