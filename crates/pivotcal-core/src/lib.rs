//! # pivotcal-core
//!
//! The mathematics of pivot (tool-tip) calibration, with no I/O.
//!
//! A tracked tool reports poses `(R_i, t_i)` that map tool coordinates to tracker
//! coordinates. With the tip held in a divot while the tool rotates,
//! `R_i * tip + t_i = pivot` for every pose; this crate solves it by least squares
//! (Kok-Lim Low, *Calibrating the HiBall Wand*, UNC 2002) and says how far to trust the
//! answer: covariance, confidence ellipsoid, the four named error figures, and whether
//! the motion determines the tip at all.
//!
//! ```
//! use pivotcal_core::{Accumulator, Calibration, Simulation, Solution, Tracker};
//!
//! // A recording with a known answer: 500 poses, 30 deg cone, 0.2 mm noise.
//! let rec = Simulation::default().generate::<Tracker>();
//!
//! // Streaming: one pass, O(1) memory.
//! let mut acc = Accumulator::new();
//! for pose in &rec.poses {
//!     acc.add(pose);
//! }
//! let solution = Solution::from_accumulator(&acc).expect("good motion");
//! // Second pass for the error figures (mean and max distance need the final tip).
//! let cal = Calibration::with_residuals(solution, &rec.poses);
//!
//! let err = (cal.tip.coords - rec.tip.coords).norm();
//! let ellipsoid = cal.tip_ellipsoid(0.95);
//! assert!(err < 0.5, "tip within half a millimetre of the truth");
//! println!("tip {:?} ± {:.3} (95% semi-axis), rms_distance {:.3}",
//!          cal.tip.to_array(), ellipsoid.semi_axes[0], cal.figures.rms_distance);
//! ```
#![deny(missing_docs)]

// Modules whose items are all at the crate root are private; the others are the
// namespaces of their items (one path per item).
mod accumulator;
pub mod accuracy;
mod checks;
pub mod crb;
mod error;
mod figures;
mod frame;
mod input;
pub mod jackknife;
pub mod motion;
mod noise;
pub mod plan;
mod point;
mod pose;
pub mod robust;
pub mod segment;
mod simulate;
mod skip;
mod solution;
pub mod sphere;
pub mod spin;
pub mod tilt;
pub mod unfit;
pub mod verify;
mod warning;
mod weighted;

pub use accumulator::{Accumulator, Batch};
pub use error::{CalibrationError, DivotMotion};
pub use figures::{ErrorFigures, ResidualStats};
pub use frame::{Frame, Reference, Tool, Tracker};
pub use input::{InputError, Param, Rule, MAX_SIMULATED_POSES, MAX_SWEEP_DEG};
pub use noise::{fit_noise, NoiseEstimator, NoiseFit, NoiseModel};
pub use point::Point;
pub use pose::{Pose, PoseError, ORTHONORMALITY_TOLERANCE, QUATERNION_NORM_TOLERANCE};
pub use simulate::{
    PhantomRecording, PhantomRegistration, ReferenceMotion, SimulatedRecording,
    SimulatedReferenceRecording, Simulation,
};
pub use skip::SkipReason;
pub use solution::{
    check_motion, confidence_radius_squared, ellipsoid, one_step_stacked, Calibration, Ellipsoid,
    Solution, LARGE_RESIDUAL_RATIO,
};
pub use warning::{QuaternionOrder, RejectionRule, Remedy, Warning};
pub use weighted::{corrected, weighted, weighted_bias, WeightedFit};
