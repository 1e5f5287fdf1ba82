//! [`ransac`] (`--robust ransac`): random minimal sets of three poses scored by the least
//! quantile of squares (or MSAC with a threshold), refitted on the consensus, and the
//! refusal that tells a slipping tip from two pivots.

use super::shared::{
    calibrate_subset, distance, no_consensus, outlier_list, solve_mask, RobustConfig, RobustFit,
    MIN_CONSENSUS,
};
use crate::accumulator::Accumulator;
use crate::error::CalibrationError;
use crate::frame::{Frame, Tool};
use crate::noise::CHI2_3_MEDIAN;
use crate::noise::{NoiseEstimator, NoiseModel};
use crate::pose::Pose;
use crate::solution::Solution;
use crate::warning::{RejectionRule, Warning};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// The inlier limit of the refined robust fits: a pose is an inlier when its squared
/// Mahalanobis distance under the fitted noise model is below the chi-square(3)
/// quantile at this level.
pub const INLIER_LEVEL: f64 = 0.999;

/// Fraction of poses whose distance the least-quantile-of-squares score takes (0.3: the
/// fit tolerates up to 70% slips, so a nominal 50% with its binomial spread is safe).
pub const LQS_QUANTILE: f64 = 0.3;

/// A hypothesis from three poses, or `None` when they do not determine a tip.
fn minimal_fit<W: Frame>(
    poses: &[Pose<Tool, W>],
    idx: [usize; 3],
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let mut acc = Accumulator::new();
    for &i in &idx {
        acc.add(&poses[i]);
    }
    let s = Solution::from_accumulator(&acc).ok()?;
    Some((s.tip.coords, s.pivot.coords))
}

/// Least-quantile-of-squares (or MSAC with a threshold) search over minimal sets.
/// Returns the best tip, pivot, its score distance and the hypotheses drawn.
pub(super) fn search<W: Frame>(
    poses: &[Pose<Tool, W>],
    candidates: &[usize],
    config: &RobustConfig,
    rng: &mut ChaCha8Rng,
) -> Option<(Vector3<f64>, Vector3<f64>, f64, usize)> {
    let m = candidates.len();
    if m < 3 {
        return None;
    }
    // The score is the distance of the h-th closest pose, h at least the smallest
    // consensus accepted: with fewer, the three poses of the minimal set (which fit
    // themselves almost exactly) would make the score, and a clean short recording
    // would look like three agreeing poses among scattered ones.
    let k = ((LQS_QUANTILE * m as f64).ceil() as usize)
        .max(MIN_CONSENSUS)
        .clamp(1, m)
        - 1;
    let mut scratch = vec![0.0; m];
    let mut best: Option<(Vector3<f64>, Vector3<f64>, f64)> = None;
    let mut needed = config.max_iterations;
    let min_iterations = 50.min(config.max_iterations);
    let mut drawn = 0;
    while drawn < needed.max(min_iterations) && drawn < config.max_iterations {
        drawn += 1;
        let a = rng.random_range(0..m);
        let mut b = rng.random_range(0..m - 1);
        if b >= a {
            b += 1;
        }
        let mut c = rng.random_range(0..m - 2);
        for lo in [a.min(b), a.max(b)] {
            if c >= lo {
                c += 1;
            }
        }
        let Some((tip, pivot)) = minimal_fit(poses, [candidates[a], candidates[b], candidates[c]])
        else {
            continue;
        };
        for (s, &i) in scratch.iter_mut().zip(candidates) {
            *s = distance(&tip, &pivot, &poses[i]);
        }
        let score = match config.threshold {
            Some(t) => scratch.iter().map(|d| d.min(t).powi(2)).sum::<f64>(),
            None => {
                let (_, kth, _) = scratch.select_nth_unstable_by(k, f64::total_cmp);
                *kth
            }
        };
        if best.as_ref().is_none_or(|b| score < b.2) {
            // Inlier ratio estimate for the stopping rule.
            let limit = config.threshold.unwrap_or(3.0 * score);
            let inl = candidates
                .iter()
                .filter(|&&i| distance(&tip, &pivot, &poses[i]) <= limit)
                .count();
            let w = (inl as f64 / m as f64).clamp(1e-3, 1.0);
            let denom = (1.0 - w.powi(3)).ln();
            needed = if denom < 0.0 {
                ((1.0 - config.confidence).ln() / denom)
                    .ceil()
                    .min(config.max_iterations as f64) as usize
            } else {
                1
            };
            best = Some((tip, pivot, score));
        }
    }
    let (tip, pivot, score) = best?;
    let limit = match config.threshold {
        Some(t) => t,
        None => 3.0 * score,
    };
    Some((tip, pivot, limit, drawn))
}

/// Iterates least squares on the inliers and re-judges every pose with the fitted noise
/// model (or the user's distance) until the inlier set is stable.
fn consensus_refit<W: Frame>(
    poses: &[Pose<Tool, W>],
    mut inliers: Vec<bool>,
    threshold: Option<f64>,
) -> Result<(Solution<W>, Vec<bool>, NoiseModel), CalibrationError> {
    let chi = ChiSquared::new(3.0)
        .expect("valid dof")
        .inverse_cdf(INLIER_LEVEL);
    let mut last = None;
    for _ in 0..30 {
        let sol = solve_mask(poses, &inliers)?;
        let mut est = NoiseEstimator::new(&sol);
        for (p, &m) in poses.iter().zip(&inliers) {
            if m {
                est.add(p);
            }
        }
        let model = est.finish().model;
        let tip = sol.tip.coords;
        let floor = (1e-12 * tip.norm().max(1.0)).powi(2);
        let mut m = NoiseModel {
            trans_sd: model.trans_sd.max(floor.sqrt()),
            rot_sd: model.rot_sd,
        };
        // The moments keep the model's shape; its scale comes from the median squared
        // Mahalanobis distance of the inliers (chi-square(3) median 2.366), so that slips
        // just inside the limit cannot inflate the limit and let themselves in.
        let mut m2: Vec<f64> = poses
            .iter()
            .zip(&inliers)
            .filter(|(_, &u)| u)
            .filter_map(|(p, _)| {
                let r = sol.residual(p);
                m.residual_covariance(p.rotation(), &tip)
                    .try_inverse()
                    .map(|w| r.dot(&(w * r)))
            })
            .collect();
        if !m2.is_empty() {
            let mid = m2.len() / 2;
            let (_, med, _) = m2.select_nth_unstable_by(mid, f64::total_cmp);
            let k = (*med / CHI2_3_MEDIAN).sqrt() * small_sample_factor(m2.len());
            if k.is_finite() && k > 0.0 {
                m.trans_sd = (m.trans_sd * k).max(floor.sqrt());
                m.rot_sd *= k;
            }
        }
        let next: Vec<bool> = poses
            .iter()
            .map(|p| {
                let r = sol.residual(p);
                match threshold {
                    Some(t) => r.norm() <= t,
                    None => match m.residual_covariance(p.rotation(), &tip).try_inverse() {
                        Some(w) => r.dot(&(w * r)) <= chi,
                        None => false,
                    },
                }
            })
            .collect();
        let stable = next == inliers;
        inliers = next;
        last = Some((sol, model));
        if stable {
            break;
        }
    }
    let (sol, model) = last.expect("at least one round");
    // The last judgement may have changed the set: solve once more on it.
    let sol = if inliers.iter().filter(|&&m| m).count() == sol.poses {
        sol
    } else {
        solve_mask(poses, &inliers)?
    };
    Ok((sol, inliers, model))
}

/// Rousseeuw's small-sample correction of a median-based scale, `1 + 5 / (m - 6)` for
/// `m` poses and 6 unknowns (Rousseeuw & Leroy, *Robust Regression and Outlier
/// Detection*, 1987, p. 202). The consensus chooses the poses that fit best and the fit
/// follows them, so at small `m` their median residual understates the noise; without
/// the factor a 30-pose clean recording locks onto a tight subset about one time in a
/// hundred (and may even be refused as two groups).
fn small_sample_factor(m: usize) -> f64 {
    if m > 7 {
        1.0 + 5.0 / (m as f64 - 6.0)
    } else {
        6.0
    }
}

/// RANSAC over minimal sets of three poses with a least-squares refit on the consensus
/// (`--robust ransac`). Refuses with [`CalibrationError::NoConsensus`] when fewer than
/// `config.min_inlier_fraction` of the poses (or fewer than 6) agree, or when the
/// rejected poses hold a second consensus nearly as large (two pivots in one
/// recording).
pub fn ransac<W: Frame>(
    poses: &[Pose<Tool, W>],
    config: &RobustConfig,
) -> Result<RobustFit<W>, CalibrationError> {
    let n = poses.len();
    if n < 6 {
        return Err(CalibrationError::TooFewPoses {
            found: n,
            needed: 6,
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let all: Vec<usize> = (0..n).collect();
    let (tip, pivot, limit, drawn) = search(poses, &all, config, &mut rng).ok_or_else(|| {
        CalibrationError::NoConsensus(
            "no three poses determine a tip: the motion is too small or degenerate".into(),
        )
    })?;
    let start: Vec<bool> = poses
        .iter()
        .map(|p| distance(&tip, &pivot, p) <= limit)
        .collect();
    if start.iter().filter(|&&m| m).count() < MIN_CONSENSUS {
        return Err(refusal(poses, &start, &pivot, limit, config, &mut rng));
    }
    let (sol, inliers, _) = consensus_refit(poses, start, config.threshold)?;
    let used = inliers.iter().filter(|&&m| m).count();
    let needed = ((config.min_inlier_fraction * n as f64).ceil() as usize).max(6);
    let max_inlier = poses
        .iter()
        .zip(&inliers)
        .filter(|(_, &m)| m)
        .map(|(p, _)| sol.residual(p).norm())
        .fold(0.0, f64::max);
    if used < needed {
        return Err(refusal(
            poses,
            &inliers,
            &sol.pivot.coords,
            max_inlier,
            config,
            &mut rng,
        ));
    }
    // A second group of poses agreeing on another pivot: refuse rather than pick one.
    let rest: Vec<usize> = outlier_list(&inliers);
    if rest.len() >= needed && rest.len() * 2 >= used {
        let second = RobustConfig {
            threshold: Some(max_inlier.max(f64::MIN_POSITIVE)),
            max_iterations: 300,
            ..*config
        };
        if let Some((t2, p2, lim2, _)) = search(poses, &rest, &second, &mut rng) {
            let agree = rest
                .iter()
                .filter(|&&i| distance(&t2, &p2, &poses[i]) <= lim2)
                .count();
            if agree * 2 >= used && agree >= needed {
                return Err(CalibrationError::TwoPivots {
                    first: used,
                    second: agree,
                    poses: n,
                    distance: (p2 - sol.pivot.coords).norm(),
                });
            }
        }
    }
    let outliers = outlier_list(&inliers);
    let (mut cal, fit) = calibrate_subset(sol, poses, |i| inliers[i]);
    let rule = (!outliers.is_empty()).then(|| match config.threshold {
        Some(threshold) => RejectionRule::Threshold { threshold },
        None => RejectionRule::NoiseModel {
            level: INLIER_LEVEL,
            trans_sd: fit.model.trans_sd,
            rot_sd_deg: fit.model.rot_sd_deg(),
            max_inlier,
        },
    });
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
        threshold: config.threshold,
        noise: fit.model,
        iterations: drawn,
    })
}

/// Why too few poses agree: when the poses outside the consensus (`agreeing` false)
/// hold a consensus of their own within the same `limit`, the tip visited two divots
/// ([`CalibrationError::TwoPivots`]); otherwise they scatter, and the tip slipped
/// ([`CalibrationError::NoConsensus`]).
fn refusal<W: Frame>(
    poses: &[Pose<Tool, W>],
    agreeing: &[bool],
    pivot: &Vector3<f64>,
    limit: f64,
    config: &RobustConfig,
    rng: &mut ChaCha8Rng,
) -> CalibrationError {
    let agree = agreeing.iter().filter(|&&m| m).count();
    let rest = outlier_list(agreeing);
    if rest.len() >= MIN_CONSENSUS {
        let second = RobustConfig {
            threshold: Some(limit.max(f64::MIN_POSITIVE)),
            max_iterations: 300,
            ..*config
        };
        if let Some((t2, p2, lim2, _)) = search(poses, &rest, &second, rng) {
            let other = rest
                .iter()
                .filter(|&&i| distance(&t2, &p2, &poses[i]) <= lim2)
                .count();
            if other >= MIN_CONSENSUS {
                return CalibrationError::TwoPivots {
                    first: agree,
                    second: other,
                    poses: poses.len(),
                    distance: (p2 - pivot).norm(),
                };
            }
        }
    }
    no_consensus(agree, poses.len(), limit)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Simulation, Tracker};

    #[test]
    fn ransac_finds_the_slips() {
        let rec = Simulation {
            poses: 200,
            outlier_fraction: 0.4,
            seed: 7,
            ..Default::default()
        }
        .generate::<Tracker>();
        let fit = ransac(&rec.poses, &RobustConfig::default()).unwrap();
        let err = (fit.calibration.tip.coords - rec.tip.coords).norm();
        assert!(err < 0.3, "tip error {err}");
        // The slips are rejected; few clean poses are.
        let clean_rejected = fit.outliers.iter().filter(|&&i| !rec.slipped[i]).count();
        assert!(clean_rejected <= 3, "{clean_rejected} clean poses rejected");
        let slips_kept = rec
            .slipped
            .iter()
            .enumerate()
            .filter(|(i, &s)| s && !fit.outliers.contains(i))
            .count();
        assert!(slips_kept <= 2, "{slips_kept} slips kept");
    }
}
