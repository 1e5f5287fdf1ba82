//! Why a recording cannot give a calibration (exit code 3 in the CLI).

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
}
