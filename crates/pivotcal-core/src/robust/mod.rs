//! Calibration that survives slips: the tip leaving the divot for a moment.
//!
//! A slipped pose satisfies `R_i tip + t_i = pivot + s_i` with an unknown slip `s_i`,
//! so it tells nothing about the tip and pulls a least-squares answer by `|s_i|/n`
//! times the leverage. Four ways to deal with it:
//!
//! - [`AutoPass`] (`--robust auto`, the CLI default): least squares, then a residual pass
//!   in O(1) memory that estimates the noise model ([`crate::NoiseModel`]) and a robust
//!   scale (the median residual distance, from a log-spaced histogram), and looks for
//!   any pose beyond [`DETECT_FACTOR`] times that median, a distance that clean Gaussian
//!   data exceed with probability below `1e-9` per pose (so essentially never, even at a
//!   million poses). Clean data: every pose kept, the plain one-step answer, with the
//!   covariance of the fitted noise model. Otherwise, and always for recordings of at
//!   most [`CHECK_BELOW`] poses (where a few slips pull least squares enough to hide
//!   themselves), [`AutoPass::refine`] runs [`ransac`] on the poses in memory and keeps
//!   its answer only if it rejected a pose beyond that same limit. Recordings shorter
//!   than [`SHORT_RECORDING`] poses are also tested pose by pose against the others by
//!   the exact deleted-residual F test, which needs no scale estimate: a pose beyond the
//!   noise of the others is rejected, or, with fewer than [`MIN_CONSENSUS`] poses, the
//!   recording refused.
//! - [`ransac`]: hypotheses from random minimal sets of three poses (two poses leave the
//!   tip along their relative rotation axis free), scored by the least quantile of
//!   squares (Rousseeuw 1984) unless the user gives a distance threshold (then by MSAC,
//!   Torr & Zisserman 2000), with enough iterations for a stated confidence at the
//!   observed inlier ratio (Fischler & Bolles 1981); deterministic for a seed. The
//!   winner is refitted by least squares on its inliers, and the inliers re-judged with
//!   the fitted noise model at its 99.9% limit until the set is stable.
//! - [`irls`]: an M-estimator (Tukey's biweight or Huber) by iteratively reweighted least
//!   squares (Holland & Welsch 1977), started from the least-quantile-of-squares fit
//!   because Tukey's estimator needs a good start.
//! - [`sigma3`]: PLUS / IGSIO's rule for users who need its numbers
//!   (`igsioMath::LSQRMinimize` and `RemoveOutliersFromLSQR`, called by
//!   `vtkIGSIOPivotCalibrationAlgo`): repeatedly solve, and drop every *equation row*
//!   (one coordinate of one pose) whose residual is at least 3 population standard
//!   deviations from the mean row residual, until none is dropped or no more than 8
//!   rows remain.

mod auto;
mod irls;
mod ransac;
mod shared;
mod sigma3;

pub use auto::{
    auto, rotation_noise_bias, AutoPass, CHECK_BELOW, DETECT_FACTOR, RMS_FACTOR, SHORT_RECORDING,
};
pub use irls::{irls, MEstimator};
pub use ransac::{ransac, INLIER_LEVEL, LQS_QUANTILE};
pub use shared::{plain, RobustConfig, RobustFit, DISCORDANCE_LEVEL, MIN_CONSENSUS};
pub use sigma3::sigma3;
