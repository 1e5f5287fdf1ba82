//! Why a recording cannot give a calibration (exit code 3 in the CLI).

/// How a divot moved during a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum DivotMotion {
    /// The tip rested at one point, then at another, with no motion between.
    Jumped {
        /// How far (input units).
        distance: f64,
        /// The first pose (0-based, among the poses calibrated) at the new point.
        at: usize,
    },
    /// The point the tip rests at drifted.
    Drifted {
        /// From the first stretch at rest to the last (input units).
        distance: f64,
    },
}

/// The data cannot determine a tip. Each variant says why, in words a user can act on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrationError {
    /// Fewer poses than the method needs.
    #[error("only {found} usable pose(s); at least {needed} with different orientations are needed: record longer while rotating the tool about its tip")]
    TooFewPoses {
        /// Usable poses found.
        found: usize,
        /// Poses needed.
        needed: usize,
    },
    /// All poses have (nearly) the same orientation.
    #[error("all {poses} poses have nearly the same orientation (orientation spread {spread_deg:.2} deg, below {limit_deg} deg): the tip cannot be separated from the pivot. Rotate the tool about its tip by 20-40 degrees in all directions while recording")]
    SameOrientation {
        /// Number of poses.
        poses: usize,
        /// Orientation spread found (degrees).
        spread_deg: f64,
        /// The refusal limit (degrees).
        limit_deg: f64,
    },
    /// The tool rotated about one axis only.
    #[error("the tool rotated about a single axis only: tool-frame axis [{:.4}, {:.4}, {:.4}] saw {spread_deg:.2} deg of rotation (limit {limit_deg} deg), so the tip's position along that axis is unobservable. Tilt the tool in other directions too, not only spin or swing it in one plane", axis[0], axis[1], axis[2])]
    SingleAxis {
        /// The rotation axis in tool coordinates (unit vector).
        axis: [f64; 3],
        /// RMS rotation seen by that axis (degrees).
        spread_deg: f64,
        /// The refusal limit (degrees).
        limit_deg: f64,
    },
    /// The poses do not agree on any single tip (robust methods: no consensus).
    #[error("no consensus among the poses: {0}")]
    NoConsensus(String),
    /// Two groups of poses agree on two different pivots: the tip moved to another divot.
    #[error("two groups of poses agree on different pivots ({first} and {second} of {poses} poses, pivots {distance:.3} apart): was the tip moved to another divot?")]
    TwoPivots {
        /// Poses agreeing on the first pivot.
        first: usize,
        /// Poses agreeing on the second.
        second: usize,
        /// Poses in all.
        poses: usize,
        /// Distance between the two pivots (input units).
        distance: f64,
    },
    /// A numerical failure (for example a singular system that the motion checks did not
    /// catch).
    #[error("the least-squares system is numerically singular: {0}")]
    Singular(String),
    /// The recording rests in several divots in turn (a phantom registration): one
    /// pivot cannot fit it.
    #[error("the tip rests in {divots} different divots in turn ({resting} of {poses} poses, the divots {nearest:.1} to {farthest:.1} apart), which one pivot cannot fit: its answer would not be the tip. Solve with one pivot per divot")]
    SeveralDivots {
        /// Divots found.
        divots: usize,
        /// Poses resting in them.
        resting: usize,
        /// Poses calibrated.
        poses: usize,
        /// Distance between the two nearest divots (input units).
        nearest: f64,
        /// Distance between the two farthest (input units).
        farthest: f64,
        /// Whether the poses were already relative to a tracked reference.
        in_reference: bool,
    },
    /// The point the tip rests at moved during the recording.
    #[error("the divot moved during the recording: {}{}; one pivot cannot fit it", match motion {
        DivotMotion::Jumped { distance, at } => format!("the tip rested at one point, then from pose {at} at another {distance:.2} away, without travelling between them"),
        DivotMotion::Drifted { distance } => format!("the point the tip rests at drifted by {distance:.2} over the recording"),
    }, if *in_reference { " in the reference's frame" } else { "" })]
    MovedDivot {
        /// How it moved.
        motion: DivotMotion,
        /// Poses calibrated.
        poses: usize,
        /// Whether the poses were already relative to a tracked reference.
        in_reference: bool,
    },
    /// The stream holds two tools' poses.
    #[error("the poses are of two tools: they split into two groups ({} and {} poses) that each fit one tip and pivot within a tracker's noise (tips [{:.1}, {:.1}, {:.1}] and [{:.1}, {:.1}, {:.1}], pivots {pivot_distance:.1} apart), and together fit none", poses[0], poses[1], tips[0][0], tips[0][1], tips[0][2], tips[1][0], tips[1][1], tips[1][2])]
    TwoTools {
        /// Poses in each group.
        poses: [usize; 2],
        /// Each group's tip (tool frame, input units).
        tips: [[f64; 3]; 2],
        /// Distance between the two groups' pivots (input units).
        pivot_distance: f64,
    },
    /// No stretch of the recording holds the tip still (within a tracker's noise) while
    /// the tool rotates.
    #[error("no pivot: the tip never stays put while the tool rotates (only {resting} of {poses} poses rest in a divot; one pivot leaves rms_distance {rms_distance:.3}), as in free-hand motion or with the tip slipping off the divot all along. Put the tip in a divot and rotate the tool about it, the tip held in the divot, while recording")]
    NoPivot {
        /// Poses calibrated.
        poses: usize,
        /// Poses found resting in a divot.
        resting: usize,
        /// `rms_distance` of the single-pivot fit (input units).
        rms_distance: f64,
    },
    /// The residuals are far beyond a tracker's noise and no single cause was found.
    #[error("the residuals are far beyond any tracker's noise (rms_distance {rms_distance:.3} of {poses} poses, where a tracker's noise gives at most {limit:.3}): the tip was off the divot in most poses, or the motion was not about one fixed point. Record again with the tip held in the divot")]
    BeyondNoise {
        /// Poses calibrated.
        poses: usize,
        /// `rms_distance` of the single-pivot fit (input units).
        rms_distance: f64,
        /// The most a tracker's noise gives (input units).
        limit: f64,
    },
}
