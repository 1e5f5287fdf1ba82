//! The robust estimators' rules, each against an answer known from the simulation or a
//! second, plain implementation written here.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use pivotcal_core::robust::{self, MEstimator, RobustConfig, SHORT_RECORDING};
use pivotcal_core::{Accumulator, CalibrationError, Pose, Simulation, Solution, Tool, Tracker};

fn sim(n: usize, slips: f64, noise: f64, seed: u64) -> pivotcal_core::SimulatedRecording<Tracker> {
    Simulation {
        poses: n,
        outlier_fraction: slips,
        noise,
        rot_noise_deg: 0.0,
        seed,
        ..Simulation::default()
    }
    .generate::<Tracker>()
}

fn truth_tip() -> Vector3<f64> {
    Vector3::from(Simulation::default().tip)
}

/// A short clean recording keeps every pose: no pose is called discordant.
#[test]
fn short_clean_recordings_keep_every_pose() {
    for seed in 0..20 {
        let rec = sim(SHORT_RECORDING - 2, 0.0, 0.2, seed);
        let fit = robust::auto(&rec.poses, &RobustConfig::default()).unwrap();
        assert!(
            fit.outliers.is_empty(),
            "seed {seed}: rejected {:?}",
            fit.outliers
        );
        assert_eq!(fit.calibration.poses_used, rec.poses.len());
    }
}

/// In a short recording, one slipped pose is the one set aside, and the tip comes from
/// the others.
#[test]
fn a_short_recording_sets_its_one_slip_aside() {
    for seed in 0..10u64 {
        let mut rec = sim(SHORT_RECORDING - 2, 0.0, 0.1, 100 + seed);
        let k = (seed as usize * 3) % rec.poses.len();
        let p = &rec.poses[k];
        rec.poses[k] = Pose::new(
            *p.rotation(),
            p.translation() + Vector3::new(0.0, 8.0, -6.0),
        )
        .unwrap();
        let fit = robust::auto(&rec.poses, &RobustConfig::default()).unwrap();
        assert_eq!(fit.outliers, vec![k], "seed {seed}");
        assert_eq!(fit.calibration.poses_used, rec.poses.len() - 1);
        let err = (fit.calibration.tip.coords - truth_tip()).norm();
        assert!(err < 2.0, "seed {seed}: tip off by {err}");
    }
}

/// With a distance threshold, RANSAC's consensus is exactly the poses within it: the
/// slips (2-20 units from the pivot) are out, the poses in the divot (0.1 noise) in.
#[test]
fn ransac_with_a_threshold_rejects_exactly_the_slips() {
    for seed in 0..20 {
        let rec = sim(300, 0.4, 0.1, 200 + seed);
        let fit = robust::ransac(
            &rec.poses,
            &RobustConfig {
                seed,
                threshold: Some(1.0),
                ..RobustConfig::default()
            },
        )
        .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let slipped: Vec<usize> = (0..rec.poses.len()).filter(|&i| rec.slipped[i]).collect();
        assert_eq!(fit.outliers, slipped, "seed {seed}");
        assert_eq!(fit.threshold, Some(1.0));
        let err = (fit.calibration.tip.coords - truth_tip()).norm();
        assert!(err < 0.5, "seed {seed}: tip off by {err}");
    }
}

/// PLUS's iterative 3-sigma row rejection, written plainly from its description: rows
/// `[R_i | -I] [tip; pivot] = -t_i`, solve, drop rows with `|d - mean| >= 3 sd`
/// (population sd), until none is dropped. Also returns the tip's covariance of the
/// rows kept, `s^2 (A^T A)^-1` with `s^2 = |d|^2 / (rows - 6)`.
fn plus_sigma3(poses: &[Pose<Tool, Tracker>]) -> (Vector3<f64>, Vec<usize>, Matrix3<f64>) {
    let mut rows: Vec<usize> = (0..3 * poses.len()).collect();
    loop {
        let mut a = DMatrix::zeros(rows.len(), 6);
        let mut b = DVector::zeros(rows.len());
        for (i, &k) in rows.iter().enumerate() {
            let p = &poses[k / 3];
            let c = k % 3;
            for j in 0..3 {
                a[(i, j)] = p.rotation()[(c, j)];
            }
            a[(i, 3 + c)] = -1.0;
            b[i] = -p.translation()[c];
        }
        let x = a.clone().svd(true, true).solve(&b, 1e-12).unwrap();
        let d = &a * &x - &b;
        let m = d.len() as f64;
        let mean = d.mean();
        let sd = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / m).sqrt();
        let keep: Vec<usize> = rows
            .iter()
            .zip(d.iter())
            .filter(|(_, v)| (*v - mean).abs() < 3.0 * sd)
            .map(|(k, _)| *k)
            .collect();
        if keep.len() == rows.len() {
            let mut outliers: Vec<usize> = (0..poses.len())
                .filter(|i| (0..3).any(|c| !rows.contains(&(3 * i + c))))
                .collect();
            outliers.dedup();
            let s2 = d.norm_squared() / (m - 6.0);
            let cov = (a.transpose() * &a).try_inverse().unwrap() * s2;
            let tip_cov = Matrix3::from_fn(|i, j| cov[(i, j)]);
            return (Vector3::new(x[0], x[1], x[2]), outliers, tip_cov);
        }
        rows = keep;
    }
}

/// `sigma3` is PLUS's rule as written out above: the same poses rejected, the same tip,
/// and the same tip covariance from the rows kept.
#[test]
fn sigma3_is_plus_three_sigma_row_rejection() {
    for (seed, slips) in [(1u64, 0.0), (2, 0.1), (3, 0.25)] {
        let rec = sim(400, slips, 0.2, 300 + seed);
        let fit = robust::sigma3(&rec.poses).unwrap();
        let (tip, outliers, tip_cov) = plus_sigma3(&rec.poses);
        assert_eq!(fit.outliers, outliers, "seed {seed}");
        let d = (fit.calibration.tip.coords - tip).norm();
        assert!(d < 1e-6, "seed {seed}: tips differ by {d}");
        let dc = (fit.calibration.tip_covariance - tip_cov).amax();
        assert!(
            dc <= 1e-6 * tip_cov.amax(),
            "seed {seed}: covariances differ by {dc}"
        );
    }
}

/// The 3-sigma rejection's noise estimate is the simulated noise: on a clean recording
/// (0.2 mm, no rotation noise) the residual variance of the rows kept estimates 0.04.
/// With 1200 rows its sd has a relative sd of 2%, and cutting a Gaussian at 3 sd (again
/// and again) lowers it by under 2%, so 10% is far outside both; the tip covariance
/// scaled by it puts the truth inside the 99.9% ellipsoid (chi-square(3) 16.3).
#[test]
fn sigma3_measures_the_noise_of_a_clean_recording() {
    for seed in 0..3u64 {
        let rec = sim(400, 0.0, 0.2, 400 + seed);
        let fit = robust::sigma3(&rec.poses).unwrap();
        let sd = fit.noise.trans_sd;
        assert!((sd - 0.2).abs() < 0.02, "seed {seed}: noise sd {sd}");
        // The covariance scaled by it puts the truth inside the 99.9% ellipsoid.
        let e = fit.calibration.tip.coords - rec.tip.coords;
        let m2 = e.dot(&(fit.calibration.tip_covariance.try_inverse().unwrap() * e));
        assert!(m2 < 16.3, "seed {seed}: truth at m2 {m2}");
    }
}

/// A slip of ten noise levels (0.5 mm at 0.05 mm, in ten poses) sits near the
/// consensus's gross-outlier limit (six median distances): where the consensus lets it
/// through, the deleted-residual test of a short recording, whose limit is set by the
/// F distribution, still sets it aside. Over 20 recordings it is set aside in most
/// (18 when this was written; half is asked), by that test in some, and a clean pose
/// never instead.
#[test]
fn a_short_recording_sets_aside_a_slip_near_the_consensus_limit() {
    let (mut set_aside, mut by_deleted_residuals) = (0, 0);
    for seed in 0..20u64 {
        let mut rec = sim(SHORT_RECORDING - 2, 0.0, 0.05, 300 + seed);
        let k = (seed as usize * 7) % rec.poses.len();
        let p = &rec.poses[k];
        let slip = Vector3::new(1.0, -1.0, 1.0) * (0.5 / 3f64.sqrt());
        rec.poses[k] = Pose::new(*p.rotation(), p.translation() + slip).unwrap();
        let fit = robust::auto(&rec.poses, &RobustConfig::default()).unwrap();
        if fit.outliers.is_empty() {
            continue;
        }
        assert_eq!(fit.outliers, vec![k], "seed {seed}");
        set_aside += 1;
        if let Some(pivotcal_core::RejectionRule::Discordant { distance, p_value }) = fit.rule {
            assert!((0.2..1.0).contains(&distance), "seed {seed}: {distance}");
            assert!(
                p_value < robust::DISCORDANCE_LEVEL,
                "seed {seed}: {p_value}"
            );
            by_deleted_residuals += 1;
        }
    }
    assert!(set_aside >= 10, "set aside in {set_aside} of 20");
    assert!(
        by_deleted_residuals >= 1,
        "never by the deleted-residual test"
    );
}

/// Five poses are too few for a consensus: one slip among them is refused, naming the
/// slip, and five clean poses are calibrated with all of them.
#[test]
fn five_poses_with_a_slip_are_refused_and_five_clean_ones_kept() {
    for seed in 0..10u64 {
        let mut rec = sim(5, 0.0, 0.05, 400 + seed);
        let clean = robust::auto(&rec.poses, &RobustConfig::default()).unwrap();
        assert!(
            clean.outliers.is_empty(),
            "seed {seed}: {:?}",
            clean.outliers
        );
        assert_eq!(clean.calibration.poses_used, 5);
        let p = &rec.poses[2];
        rec.poses[2] =
            Pose::new(*p.rotation(), p.translation() + Vector3::new(0.0, 6.0, 0.0)).unwrap();
        match robust::auto(&rec.poses, &RobustConfig::default()) {
            Err(pivotcal_core::CalibrationError::NoConsensus(why)) => {
                assert!(why.contains("one of the 5 poses"), "seed {seed}: {why}")
            }
            other => panic!("seed {seed}: {:?}", other.map(|f| f.outliers)),
        }
    }
}

/// RANSAC's stopping rule: with an inlier fraction `w` it draws until a minimal set of
/// three inliers has come up with the configured confidence, `ln(1 - confidence) /
/// ln(1 - w^3)` hypotheses. With 65% slips (2-20 units off the pivot, beyond the 1-unit
/// threshold) a hypothesis gathers the clean poses at most, and 0.05 of the poses is
/// allowed for slips passing near one: over a hundred hypotheses at 99.9%, more than
/// the 50 it always draws.
#[test]
fn ransac_draws_the_hypotheses_its_confidence_needs() {
    for seed in 0..5 {
        let rec = sim(300, 0.65, 0.1, 500 + seed);
        let config = RobustConfig {
            seed,
            threshold: Some(1.0),
            ..RobustConfig::default()
        };
        let fit =
            robust::ransac(&rec.poses, &config).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let clean = rec.slipped.iter().filter(|&&s| !s).count();
        let w = clean as f64 / rec.poses.len() as f64 + 0.05;
        let needed = ((1.0 - config.confidence).ln() / (1.0 - w.powi(3)).ln()).ceil() as usize;
        assert!(needed > 50, "seed {seed}: {clean} clean poses");
        assert!(
            (needed..=config.max_iterations).contains(&fit.iterations),
            "seed {seed}: {} hypotheses, {needed} needed",
            fit.iterations
        );
        let err = (fit.calibration.tip.coords - truth_tip()).norm();
        assert!(err < 0.5, "seed {seed}: tip off by {err}");
    }
}

/// Six poses are the smallest consensus ([`robust::MIN_CONSENSUS`]): six clean poses
/// are calibrated by IRLS, not refused as too few agreeing, and the tip is the
/// simulation's (0.1 noise: a few hundredths off, 2 is far).
#[test]
fn irls_calibrates_six_clean_poses() {
    for seed in 0..10 {
        let rec = sim(robust::MIN_CONSENSUS, 0.0, 0.1, 600 + seed);
        for estimator in [MEstimator::Tukey, MEstimator::Huber] {
            let fit = robust::irls(&rec.poses, estimator, &RobustConfig::default())
                .unwrap_or_else(|e| panic!("seed {seed}, {estimator:?}: {e}"));
            let err = (fit.calibration.tip.coords - truth_tip()).norm();
            assert!(err < 2.0, "seed {seed}, {estimator:?}: tip off by {err}");
        }
    }
}

/// RANSAC stops by its rule: a hypothesis good enough to be the best so far has at
/// least `LQS_QUANTILE` of the poses within three times its score (the score is the
/// distance of that quantile's pose), so the hypotheses needed for a 0.999 chance of an
/// all-inlier set never exceed `ln(0.001) / ln(1 - 0.3^3)` = 253, far below the
/// 2000 allowed; and at least 50 are always drawn.
#[test]
fn ransac_stops_when_its_rule_says_enough() {
    let q = robust::LQS_QUANTILE;
    let bound = ((1.0f64 - 0.999).ln() / (1.0 - q.powi(3)).ln()).ceil() as usize;
    assert_eq!(bound, 253);
    for (seed, slips) in [(1u64, 0.0), (2, 0.2), (3, 0.4)] {
        let rec = sim(200, slips, 0.2, 700 + seed);
        let config = RobustConfig {
            seed,
            ..RobustConfig::default()
        };
        assert_eq!(config.max_iterations, 2000);
        let fit = robust::ransac(&rec.poses, &config).unwrap();
        assert!(
            (50..=bound).contains(&fit.iterations),
            "seed {seed}: {} hypotheses drawn",
            fit.iterations
        );
        let err = (fit.calibration.tip.coords - rec.tip.coords).norm();
        assert!(err < 0.5, "seed {seed}: tip off by {err}");
    }
}

/// With every pose within the threshold of the first hypothesis (noise-free poses, a
/// threshold of 1), the inlier fraction is 1 and the rule asks for
/// `ln(0.001) / ln(1 - 1^3) = 0` hypotheses: RANSAC draws the 50 it always draws, and
/// not one more.
#[test]
fn ransac_on_poses_that_all_agree_draws_exactly_the_minimum() {
    for seed in 0..3 {
        let rec = sim(100, 0.0, 0.0, 800 + seed);
        let config = RobustConfig {
            seed,
            threshold: Some(1.0),
            ..RobustConfig::default()
        };
        let fit = robust::ransac(&rec.poses, &config).unwrap();
        assert_eq!(fit.iterations, 50, "seed {seed}");
        assert!(fit.outliers.is_empty(), "seed {seed}: {:?}", fit.outliers);
    }
}

/// Tukey IRLS's rule names the distance beyond which a pose has no weight, 5 noise
/// scales: the poses it rejects are beyond it from the final fit and the poses it kept
/// within, and with 0.2 mm noise per coordinate (the scale estimates that) it is about
/// 1 mm (a generous 0.5-2 mm band), well short of the 5-20 mm slips.
#[test]
fn tukey_limit_is_five_noise_scales() {
    for seed in 0..5u64 {
        let rec = Simulation {
            poses: 150,
            outlier_fraction: 0.2,
            slip_range: (5.0, 20.0),
            rot_noise_deg: 0.0,
            seed: 61_000 + seed,
            ..Default::default()
        }
        .generate::<Tracker>();
        let fit = robust::irls(
            &rec.poses,
            robust::MEstimator::Tukey,
            &RobustConfig {
                seed,
                ..Default::default()
            },
        )
        .unwrap();
        let Some(pivotcal_core::RejectionRule::Tukey { limit }) = fit.rule else {
            panic!("seed {seed}: rule {:?}", fit.rule);
        };
        assert!((0.5..2.0).contains(&limit), "seed {seed}: limit {limit}");
        let cal = &fit.calibration;
        for (i, p) in rec.poses.iter().enumerate() {
            let d = (p.rotation() * cal.tip.coords + p.translation() - cal.pivot.coords).norm();
            let rejected = fit.outliers.contains(&i);
            assert_eq!(
                rejected,
                d >= limit,
                "seed {seed}: pose {i} at {d}, limit {limit}"
            );
        }
    }
}

/// RANSAC with a threshold far below the noise (a thousandth of the 0.2 mm noise) has
/// fewer than `MIN_CONSENSUS` poses within it, whatever three poses it draws: it
/// refuses, naming no consensus, rather than fitting the few poses it has.
#[test]
fn ransac_with_a_threshold_below_the_noise_refuses() {
    for seed in 0..5 {
        let rec = sim(200, 0.0, 0.2, 700 + seed);
        let r = robust::ransac(
            &rec.poses,
            &RobustConfig {
                seed,
                threshold: Some(2e-4),
                ..RobustConfig::default()
            },
        );
        match r {
            Err(pivotcal_core::CalibrationError::NoConsensus(_)) => {}
            Err(e) => panic!("seed {seed}: {e:?}"),
            Ok(fit) => panic!("seed {seed}: fitted {} outliers", fit.outliers.len()),
        }
    }
}

/// Tukey IRLS iterates to its fixed point: one more reweighted least-squares step,
/// written plainly here with the biweight `(1 - (d / limit)^2)^2` of each pose's
/// distance from the final fit (`limit` is the 5 noise scales it reports), moves the
/// tip by less than 1e-6 mm. The iteration stops once a step moves the tip and pivot
/// together by at most 1e-10 of the tip's length (2e-8 mm here), and each further
/// step of a converging iteration moves less.
#[test]
fn tukey_irls_ends_at_its_fixed_point() {
    use nalgebra::Matrix3;
    for seed in 0..5u64 {
        let rec = Simulation {
            poses: 150,
            outlier_fraction: 0.2,
            slip_range: (5.0, 20.0),
            rot_noise_deg: 0.0,
            seed: 62_000 + seed,
            ..Default::default()
        }
        .generate::<Tracker>();
        let fit = robust::irls(
            &rec.poses,
            robust::MEstimator::Tukey,
            &RobustConfig {
                seed,
                ..Default::default()
            },
        )
        .unwrap();
        let limit = fit.threshold.expect("Tukey names its limit");
        let (tip, pivot) = (fit.calibration.tip.coords, fit.calibration.pivot.coords);
        let w: Vec<f64> = rec
            .poses
            .iter()
            .map(|p| {
                let d = (p.rotation() * tip + p.translation() - pivot).norm();
                if d < limit {
                    (1.0 - (d / limit).powi(2)).powi(2)
                } else {
                    0.0
                }
            })
            .collect();
        let sw: f64 = w.iter().sum();
        let rbar = rec
            .poses
            .iter()
            .zip(&w)
            .map(|(p, &w)| p.rotation() * w)
            .sum::<Matrix3<f64>>()
            / sw;
        let tbar = rec
            .poses
            .iter()
            .zip(&w)
            .map(|(p, &w)| p.translation() * w)
            .sum::<Vector3<f64>>()
            / sw;
        let mut a = Matrix3::zeros();
        let mut b = Vector3::zeros();
        for (p, &w) in rec.poses.iter().zip(&w) {
            let dr = p.rotation() - rbar;
            a += dr.transpose() * dr * w;
            b += dr.transpose() * (p.translation() - tbar) * w;
        }
        let next = -a.try_inverse().unwrap() * b;
        let moved = (next - tip).norm();
        assert!(
            moved < 1e-6,
            "seed {seed}: one more step moves the tip {moved:e}"
        );
    }
}

/// RANSAC needs six poses, the smallest consensus: five are refused as too few (naming
/// both counts), and six clean ones are calibrated with all six kept and the
/// simulation's tip (0.1 noise: a few hundredths off, 2 is far).
#[test]
fn ransac_takes_six_poses_and_refuses_five() {
    for seed in 0..10 {
        let rec = sim(robust::MIN_CONSENSUS, 0.0, 0.1, 800 + seed);
        let fit = robust::ransac(&rec.poses, &RobustConfig::default())
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert!(fit.outliers.is_empty(), "seed {seed}: {:?}", fit.outliers);
        assert_eq!(fit.calibration.poses_used, 6);
        let err = (fit.calibration.tip.coords - truth_tip()).norm();
        assert!(err < 2.0, "seed {seed}: tip off by {err}");
        match robust::ransac(&rec.poses[..5], &RobustConfig::default()) {
            Err(pivotcal_core::CalibrationError::TooFewPoses {
                found: 5,
                needed: 6,
            }) => {}
            other => panic!("seed {seed}: {:?}", other.map(|f| f.outliers)),
        }
    }
}

/// Six poses are long enough for the consensus, so `auto` runs it and a user's
/// threshold far below the noise (a thousandth of the 0.2 noise) refuses six clean
/// poses as it refuses longer recordings; only recordings shorter than
/// `MIN_CONSENSUS` skip the consensus (and its threshold) and are kept whole.
#[test]
fn auto_applies_the_consensus_threshold_from_six_poses() {
    let config = RobustConfig {
        threshold: Some(2e-4),
        ..RobustConfig::default()
    };
    for seed in 0..5 {
        let rec = sim(robust::MIN_CONSENSUS, 0.0, 0.2, 900 + seed);
        match robust::auto(&rec.poses, &config) {
            Err(pivotcal_core::CalibrationError::NoConsensus(_)) => {}
            Err(e) => panic!("seed {seed}: {e:?}"),
            Ok(fit) => panic!("seed {seed}: kept {}", fit.calibration.poses_used),
        }
        let short =
            robust::auto(&rec.poses[..5], &config).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert_eq!(short.calibration.poses_used, 5, "seed {seed}");
    }
}

/// RANSAC draws its third pose, like the other two, from all the poses: with the 24
/// slips (8 to 20 units off the pivot, in directions spread by hand) recorded before
/// the 16 clean poses, a draw confined to the earlier poses would never find three
/// clean ones. The consensus is exactly the clean poses, and the tip the simulation's.
#[test]
fn ransac_finds_clean_poses_recorded_after_the_slips() {
    for seed in 0..5u64 {
        let mut poses = sim(40, 0.0, 0.1, 1000 + seed).poses;
        for (k, p) in poses.iter_mut().take(24).enumerate() {
            let a = 2.4 * k as f64;
            let dir = Vector3::new(a.cos(), a.sin(), (0.7 * a).cos()).normalize();
            let size = 8.0 + 0.5 * k as f64;
            *p = Pose::new(*p.rotation(), p.translation() + dir * size).unwrap();
        }
        let fit = robust::ransac(
            &poses,
            &RobustConfig {
                seed,
                ..RobustConfig::default()
            },
        )
        .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert_eq!(fit.outliers, (0..24).collect::<Vec<_>>(), "seed {seed}");
        let err = (fit.calibration.tip.coords - truth_tip()).norm();
        assert!(err < 2.0, "seed {seed}: tip off by {err}");
    }
}

/// Huber's weights fall as `k/u` beyond `k` standard units, so slips of centimetres
/// weigh little: with a fifth of the poses slipped, its tip is far nearer the truth
/// than the unweighted least-squares tip is.
#[test]
fn huber_down_weights_slips_against_least_squares() {
    for seed in 0..3 {
        let rec = Simulation {
            poses: 300,
            outlier_fraction: 0.2,
            rot_noise_deg: 0.0,
            seed: 9_100 + seed,
            ..Simulation::default()
        }
        .generate::<Tracker>();
        let mut acc = Accumulator::new();
        for p in &rec.poses {
            acc.add(p);
        }
        let ls = Solution::from_accumulator(&acc).unwrap();
        let huber = robust::irls(
            &rec.poses,
            robust::MEstimator::Huber,
            &RobustConfig {
                seed,
                ..RobustConfig::default()
            },
        )
        .unwrap();
        let e_ls = (ls.tip.coords - rec.tip.coords).norm();
        let e_h = (huber.calibration.tip.coords - rec.tip.coords).norm();
        assert!(
            e_h < e_ls / 3.0,
            "seed {seed}: huber {e_h}, least squares {e_ls}"
        );
    }
}

/// Two groups at two divots, the second with a third of its poses slipped: when the
/// consensus found is too small for `min_inlier_fraction` the refusal searches the
/// rest for a second pivot as the main path does, with its own bound on the hypotheses
/// (one draw among slips would often miss), so it names two pivots on exactly the
/// seeds where the main path does, even when the first search may draw only one
/// hypothesis (the same seed draws the same first hypothesis on both paths).
#[test]
fn the_refusal_names_two_pivots_where_the_main_path_does() {
    let a = Simulation {
        poses: 80,
        seed: 1,
        ..Default::default()
    }
    .generate::<Tracker>();
    let mut b_sim = Simulation {
        poses: 80,
        outlier_fraction: 0.3,
        seed: 2,
        ..Default::default()
    };
    b_sim.pivot[0] += 30.0;
    let mut poses = a.poses.clone();
    poses.extend(&b_sim.generate::<Tracker>().poses);
    let two = |seed: u64, min_inlier_fraction: f64| {
        let r = robust::ransac(
            &poses,
            &RobustConfig {
                seed,
                max_iterations: 1,
                min_inlier_fraction,
                ..RobustConfig::default()
            },
        );
        matches!(r, Err(CalibrationError::TwoPivots { .. }))
    };
    let mut named = 0;
    for seed in 0..40 {
        // 80 of 160 is above a quarter (main path) and below 0.6 (refusal).
        let main = two(seed, 0.25);
        assert_eq!(two(seed, 0.6), main, "seed {seed}");
        named += main as usize;
    }
    assert!(named >= 5, "{named} of 40 seeds drew a first group");
}
