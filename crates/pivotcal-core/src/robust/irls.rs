//! [`irls`] (`--robust irls`): an M-estimator (Tukey or Huber) by iteratively reweighted
//! least squares, started from the least-quantile-of-squares fit.

use super::ransac::search;
use super::shared::{
    calibrate_subset, distance, no_consensus, outlier_list, RobustConfig, RobustFit,
};
use crate::accumulator::Accumulator;
use crate::error::CalibrationError;
use crate::figures::ResidualStats;
use crate::frame::{Frame, Tool};
use crate::motion::Motion;
use crate::pose::Pose;
use crate::solution::{check_motion, Calibration, Solution};
use crate::warning::{RejectionRule, Warning};
use crate::weighted::{set_covariance, weighted_solve};
use nalgebra::{Matrix3, Matrix6, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The M-estimator of [`irls`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MEstimator {
    /// Tukey's biweight, `w = (1 - (u/c)^2)^2` for `u < c`, else 0, with `c = 5` noise
    /// standard deviations of distance: redescending, so slips get no weight at all.
    Tukey,
    /// Huber, `w = min(1, k/u)` with `k = 2.5`: monotone, so no start is needed, but
    /// slips keep a little weight.
    Huber,
}

/// An M-estimator by iteratively reweighted least squares (`--robust irls`), started
/// from the least-quantile-of-squares fit, with the scale fixed from that start
/// (median inlier distance / 1.538, the median of a chi(3) variable). Poses left with
/// zero weight (Tukey) are the outliers.
pub fn irls<W: Frame>(
    poses: &[Pose<Tool, W>],
    estimator: MEstimator,
    config: &RobustConfig,
) -> Result<RobustFit<W>, CalibrationError> {
    let n = poses.len();
    if n < 6 {
        return Err(CalibrationError::TooFewPoses {
            found: n,
            needed: 6,
        });
    }
    let (tip, pivot, sigma) = start_and_scale(poses, config)?;
    let (sol, weights, iterations) = reweight(poses, estimator, tip, pivot, sigma)?;
    let used: Vec<bool> = weights.iter().map(|&w| w > 0.0).collect();
    let (cov, stats, m) = sandwich_covariance(poses, &sol, &weights, estimator, sigma);
    let outliers = outlier_list(&used);
    let mut acc = Accumulator::new();
    for (p, &u) in poses.iter().zip(&used) {
        if u {
            acc.add(p);
        }
    }
    let motion = Motion::from_s_rr(&acc.s_rr(), acc.len());
    check_motion(&motion, acc.len() as usize)?;
    let noise_sol = Solution {
        motion,
        poses: acc.len() as usize,
        ..sol
    };
    let (_, fit) = calibrate_subset(noise_sol.clone(), poses, |i| used[i]);
    let mut cal = Calibration::new(noise_sol, &stats);
    set_covariance(&mut cal, &cov);
    // The sandwich's meat is a sum over poses, so its own uncertainty is that of m
    // samples, not 3m: the ellipsoid's radius takes the F quantile with m - 6 degrees of
    // freedom (as cluster-robust covariances do), which matters below ~100 poses.
    cal.dof = (m as usize).saturating_sub(6).max(1);
    let rule = (!outliers.is_empty()).then_some(RejectionRule::Tukey { limit: 5.0 * sigma });
    if let Some(rule) = &rule {
        cal.warnings.push(Warning::Rejected {
            rejected: outliers.len(),
            total: n,
            rule: rule.clone(),
        });
    }
    Ok(RobustFit {
        calibration: cal,
        outliers,
        rule,
        threshold: Some(5.0 * sigma).filter(|_| estimator == MEstimator::Tukey),
        noise: fit.model,
        iterations,
    })
}

/// The start of the iterations and their fixed scale: the least-quantile-of-squares
/// tip and pivot, and the noise scale from the median distance of its inliers (the
/// median of a chi(3) variable is 1.538 standard deviations).
fn start_and_scale<W: Frame>(
    poses: &[Pose<Tool, W>],
    config: &RobustConfig,
) -> Result<(Vector3<f64>, Vector3<f64>, f64), CalibrationError> {
    let n = poses.len();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let all: Vec<usize> = (0..n).collect();
    let (tip, pivot, limit, _) = search(poses, &all, config, &mut rng)
        .ok_or_else(|| CalibrationError::NoConsensus("no three poses determine a tip".into()))?;
    let mut inl: Vec<f64> = poses
        .iter()
        .map(|p| distance(&tip, &pivot, p))
        .filter(|&d| d <= limit)
        .collect();
    if inl.len() < 6 {
        return Err(no_consensus(inl.len(), n, limit));
    }
    let mid = inl.len() / 2;
    let (_, med, _) = inl.select_nth_unstable_by(mid, f64::total_cmp);
    let sigma = (*med / 1.538).max(1e-12 * tip.norm().max(1.0));
    Ok((tip, pivot, sigma))
}

/// The M-estimator's weight of a pose at `u` noise standard deviations of distance.
fn weight(estimator: MEstimator, u: f64) -> f64 {
    match estimator {
        MEstimator::Tukey => {
            let c = TUKEY_C;
            if u < c {
                (1.0 - (u / c).powi(2)).powi(2)
            } else {
                0.0
            }
        }
        MEstimator::Huber => {
            let k = HUBER_K;
            if u <= k {
                1.0
            } else {
                k / u
            }
        }
    }
}

/// The iterations: weight every pose by its distance from the current fit, solve the
/// weighted least squares, until the tip and pivot stop moving (at most 100 times).
/// Returns the last solution, the weights at it and the iterations taken.
fn reweight<W: Frame>(
    poses: &[Pose<Tool, W>],
    estimator: MEstimator,
    mut tip: Vector3<f64>,
    mut pivot: Vector3<f64>,
    sigma: f64,
) -> Result<(Solution<W>, Vec<f64>, usize), CalibrationError> {
    let n = poses.len();
    let mut iterations = 0;
    let mut weights = vec![1.0; n];
    let mut sol = None;
    for it in 0..100 {
        iterations = it + 1;
        for (w, p) in weights.iter_mut().zip(poses) {
            *w = weight(estimator, distance(&tip, &pivot, p) / sigma);
        }
        let (s, _) = weighted_solve(poses, |i, _| {
            (weights[i] > 0.0).then(|| Matrix3::identity() * weights[i])
        })?;
        let moved = (s.tip.coords - tip).norm() + (s.pivot.coords - pivot).norm();
        tip = s.tip.coords;
        pivot = s.pivot.coords;
        sol = Some(s);
        if moved <= 1e-10 * tip.norm().max(1.0) {
            break;
        }
    }
    let sol = sol.expect("one iteration");
    for (w, p) in weights.iter_mut().zip(poses) {
        *w = weight(estimator, distance(&tip, &pivot, p) / sigma);
    }
    Ok((sol, weights, iterations))
}

/// Sandwich covariance of an M-estimator (Huber 1967): H^-1 M H^-1 with the bread H
/// the Hessian of sum rho(|r_i| / sigma), not the weighted normal matrix (the weights
/// fall with the distance, so the estimate responds to the data less than the
/// weights alone say, and `P_w M P_w` is too small: 86% coverage for a 95%
/// ellipsoid), and the meat M = sum w_i^2 J_i^T r_i r_i^T J_i. Returns it with the
/// residual statistics and the count of the poses of nonzero weight.
fn sandwich_covariance<W: Frame>(
    poses: &[Pose<Tool, W>],
    sol: &Solution<W>,
    weights: &[f64],
    estimator: MEstimator,
    sigma: f64,
) -> (Matrix6<f64>, ResidualStats, f64) {
    let mut bread = Matrix6::zeros();
    let mut meat = Matrix6::zeros();
    let mut stats = ResidualStats::new();
    for (p, &w) in poses.iter().zip(weights) {
        if w > 0.0 {
            let r = sol.residual(p);
            stats.add(&r);
            let u = r.norm() / sigma;
            let curvature = weight_slope_over_u(estimator, u) / (sigma * sigma);
            let h = Matrix3::identity() * w + r * r.transpose() * curvature;
            bread += crate::noise::jt_m_j(p.rotation(), &h);
            meat += crate::noise::jt_m_j(p.rotation(), &(r * r.transpose() * (w * w)));
        }
    }
    let m = weights.iter().filter(|&&w| w > 0.0).count() as f64;
    // The residuals of the fit are shorter than the errors by the leverage: 3m numbers,
    // 6 unknowns.
    let meat = meat * (3.0 * m / (3.0 * m - 6.0).max(1.0));
    let bread_inv = bread
        .try_inverse()
        .filter(|b| (0..6).all(|i| b[(i, i)] > 0.0))
        .unwrap_or(sol.unscaled_covariance);
    (bread_inv * meat * bread_inv.transpose(), stats, m)
}

/// `w'(u) / u` for the weight function of [`irls`]: with `u = |r| / sigma`, the
/// Hessian of `rho(|r| / sigma)` along `r` is `w I + (w'(u) / (u sigma^2)) r r^T`.
fn weight_slope_over_u(estimator: MEstimator, u: f64) -> f64 {
    match estimator {
        MEstimator::Tukey => {
            let c = TUKEY_C;
            if u < c {
                -4.0 / (c * c) * (1.0 - (u / c).powi(2))
            } else {
                0.0
            }
        }
        MEstimator::Huber => {
            let k = HUBER_K;
            if u <= k {
                0.0
            } else {
                -k / (u * u * u)
            }
        }
    }
}

/// Tukey's biweight constant of [`irls`] (robust standard deviations of distance).
const TUKEY_C: f64 = 5.0;
/// Huber's constant of [`irls`].
const HUBER_K: f64 = 2.5;
