//! What the robust estimators share: their settings ([`RobustConfig`]) and answer
//! ([`RobustFit`]), the fit of a subset of the poses with its noise model, the
//! deleted-residual test of a short recording, and the fit of every pose ([`plain`]).

use crate::accumulator::Accumulator;
use crate::error::CalibrationError;
use crate::figures::ResidualStats;
use crate::frame::{Frame, Tool};
use crate::noise::{NoiseEstimator, NoiseFit, NoiseModel};
use crate::pose::Pose;
use crate::solution::{Calibration, Solution};
use crate::warning::RejectionRule;
use crate::weighted::set_covariance;
use nalgebra::{Matrix3, Vector3};
use statrs::distribution::{ContinuousCDF, FisherSnedecor};

/// The fewest poses a consensus may hold (three minimal sets' worth of equations less
/// one: 18 equations for 6 unknowns).
pub const MIN_CONSENSUS: usize = 6;

/// Settings shared by the robust estimators.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustConfig {
    /// Seed of the random minimal sets: the same seed gives the same answer.
    pub seed: u64,
    /// A tip-to-pivot distance (input units) beyond which a pose is an outlier; `None`
    /// derives the limit from the data.
    pub threshold: Option<f64>,
    /// Probability of drawing at least one all-inlier minimal set (RANSAC's stopping
    /// rule).
    pub confidence: f64,
    /// Upper bound on RANSAC hypotheses.
    pub max_iterations: usize,
    /// The consensus must hold at least this fraction of the poses, or the data are
    /// refused (no consensus).
    pub min_inlier_fraction: f64,
}

impl Default for RobustConfig {
    fn default() -> Self {
        RobustConfig {
            seed: 0,
            threshold: None,
            confidence: 0.999,
            max_iterations: 2000,
            min_inlier_fraction: 0.25,
        }
    }
}

/// A robust calibration: the calibration of the poses kept, and which were not.
#[derive(Clone, Debug)]
pub struct RobustFit<W: Frame> {
    /// The calibration of the poses used (covariance under the fitted noise model).
    pub calibration: Calibration<W>,
    /// 0-based indices of the poses not used, ascending.
    pub outliers: Vec<usize>,
    /// The rule by which those poses were rejected (`None` when none were).
    pub rule: Option<RejectionRule>,
    /// The distance limit used, when one applies to all poses (input units).
    pub threshold: Option<f64>,
    /// The noise model fitted to the poses used.
    pub noise: NoiseModel,
    /// Robust iterations (RANSAC hypotheses, IRLS or rejection rounds).
    pub iterations: usize,
}

/// Builds a calibration of `solution` over the poses it used, with the covariance of
/// the fitted noise model, in one pass.
pub(super) fn calibrate_subset<W: Frame>(
    solution: Solution<W>,
    poses: &[Pose<Tool, W>],
    used: impl Fn(usize) -> bool,
) -> (Calibration<W>, NoiseFit) {
    let mut est = NoiseEstimator::new(&solution);
    let mut stats = ResidualStats::new();
    for (i, p) in poses.iter().enumerate() {
        if used(i) {
            let r = est.add(p);
            stats.add(&r);
        }
    }
    let fit = est.finish();
    let mut cal = Calibration::new(solution, &stats);
    set_covariance(&mut cal, &fit.covariance);
    (cal, fit)
}

/// Least squares over the poses where `mask` is true (streaming solver).
pub(super) fn solve_mask<W: Frame>(
    poses: &[Pose<Tool, W>],
    mask: &[bool],
) -> Result<Solution<W>, CalibrationError> {
    let mut acc = Accumulator::new();
    for (p, &m) in poses.iter().zip(mask) {
        if m {
            acc.add(p);
        }
    }
    Solution::from_accumulator(&acc)
}

#[inline]
pub(super) fn distance<W: Frame>(
    tip: &Vector3<f64>,
    pivot: &Vector3<f64>,
    p: &Pose<Tool, W>,
) -> f64 {
    (p.rotation() * tip + p.translation() - pivot).norm()
}

/// The report's one-step method with the honest covariance of the fitted noise model: every pose.
pub fn plain<W: Frame>(poses: &[Pose<Tool, W>]) -> Result<RobustFit<W>, CalibrationError> {
    let mut acc = Accumulator::new();
    for p in poses {
        acc.add(p);
    }
    let sol = Solution::from_accumulator(&acc)?;
    let (cal, fit) = calibrate_subset(sol, poses, |_| true);
    Ok(RobustFit {
        calibration: cal,
        outliers: Vec::new(),
        rule: None,
        threshold: None,
        noise: fit.model,
        iterations: 0,
    })
}

pub(super) fn outlier_list(inliers: &[bool]) -> Vec<usize> {
    inliers
        .iter()
        .enumerate()
        .filter(|(_, &m)| !m)
        .map(|(i, _)| i)
        .collect()
}

pub(super) fn no_consensus(agree: usize, n: usize, limit: f64) -> CalibrationError {
    CalibrationError::NoConsensus(format!(
        "only {agree} of {n} poses agree on one pivot within {limit:.3}, and the others agree on no second one: the tip slipped too often. Record again holding the tip firmly in one divot"
    ))
}

/// Significance below which the deleted-residual test calls a pose a slip (after the
/// Bonferroni correction for testing every pose).
pub const DISCORDANCE_LEVEL: f64 = 1e-3;

/// A pose that disagrees with the others beyond their noise, in a recording too short
/// for a consensus fit (fewer than [`MIN_CONSENSUS`] poses): the outlier test by
/// deleted residuals (Cook & Weisberg, *Residuals and Influence in Regression*, 1982,
/// ch. 2.2). Each pose in turn is predicted by the least squares of the others; with
/// isotropic Gaussian noise of variance `s^2` its prediction error `e` has covariance
/// `s^2 (I + J P J^T)` (`J = [I | -R_i]`, `P` the others' unscaled covariance), and
/// `e^T (I + J P J^T)^-1 e / (3 s_(i)^2)`, with `s_(i)^2` the others' residual variance,
/// is `F(3, 3(n-1) - 6)`: exact, whatever the noise level. Returns the most discordant
/// pose's index, its distance from the others' pivot and its Bonferroni-corrected
/// p-value, when that is below [`DISCORDANCE_LEVEL`].
pub(super) fn discordant_pose<W: Frame>(poses: &[Pose<Tool, W>]) -> Option<(usize, f64, f64)> {
    let n = poses.len();
    let mut worst: Option<(usize, f64, f64)> = None;
    for i in 0..n {
        let mut acc = Accumulator::new();
        for (j, p) in poses.iter().enumerate() {
            if j != i {
                acc.add(p);
            }
        }
        let dof = (3 * (n - 1)).saturating_sub(6);
        let Ok(sol) = Solution::from_accumulator(&acc) else {
            continue;
        };
        if dof == 0 {
            continue;
        }
        let s2 = sol.sum_squares / dof as f64;
        if s2.is_nan() || s2 <= 0.0 {
            continue;
        }
        let p = &poses[i];
        let e = sol.residual(p);
        let mut j = nalgebra::Matrix3x6::zeros();
        j.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        j.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-p.rotation()));
        let v = Matrix3::identity() + j * sol.unscaled_covariance * j.transpose();
        let Some(w) = v.try_inverse() else {
            continue;
        };
        let f = e.dot(&(w * e)) / (3.0 * s2);
        let Ok(dist) = FisherSnedecor::new(3.0, dof as f64) else {
            continue;
        };
        let pval = (dist.sf(f) * n as f64).min(1.0);
        if worst.is_none_or(|w| pval < w.2) {
            worst = Some((i, e.norm(), pval));
        }
    }
    worst.filter(|w| w.2 < DISCORDANCE_LEVEL)
}
