//! Reduced versions of the validation table's properties, with fixed seeds, against
//! simulations with a known answer.
use pivotcal_core::robust::{self, RobustConfig};
use pivotcal_core::{weighted, CalibrationError, Simulation, Tracker};

#[test]
fn ransac_recovers_the_truth_with_40_percent_slips() {
    for seed in 0..20 {
        let rec = Simulation {
            poses: 150,
            outlier_fraction: 0.4,
            seed,
            ..Default::default()
        }
        .generate::<Tracker>();
        let fit = robust::ransac(
            &rec.poses,
            &RobustConfig {
                seed,
                ..Default::default()
            },
        )
        .unwrap();
        let e = fit.calibration.tip.coords - rec.tip.coords;
        let m2 = e.dot(&(fit.calibration.tip_covariance.try_inverse().unwrap() * e));
        // The truth within the 99.9% ellipsoid (chi-square(3) 16.3) and 0.5 mm.
        assert!(
            m2 < 16.3 && e.norm() < 0.5,
            "seed {seed}: error {} (m2 {m2})",
            e.norm()
        );
    }
}

#[test]
fn half_slips_give_a_correct_answer_or_a_refusal() {
    for seed in 0..20 {
        let rec = Simulation {
            poses: 60,
            outlier_fraction: 0.5,
            seed: 1000 + seed,
            ..Default::default()
        }
        .generate::<Tracker>();
        match robust::auto(
            &rec.poses,
            &RobustConfig {
                seed,
                ..Default::default()
            },
        ) {
            Ok(fit) => {
                let e = fit.calibration.tip.coords - rec.tip.coords;
                let m2 = e.dot(&(fit.calibration.tip_covariance.try_inverse().unwrap() * e));
                assert!(m2 < 16.3, "seed {seed}: confidently wrong by {}", e.norm());
            }
            Err(CalibrationError::NoConsensus(_)) | Err(CalibrationError::TooFewPoses { .. }) => {}
            Err(e) => panic!("seed {seed}: unexpected {e}"),
        }
    }
}

#[test]
fn two_equal_groups_are_refused_not_guessed() {
    // Half the poses in one divot, half in another 30 mm away: no single pivot.
    let a = Simulation {
        poses: 80,
        seed: 1,
        ..Default::default()
    }
    .generate::<Tracker>();
    let mut b_sim = Simulation {
        poses: 80,
        seed: 2,
        ..Default::default()
    };
    b_sim.pivot[0] += 30.0;
    let b = b_sim.generate::<Tracker>();
    let mut poses = a.poses.clone();
    poses.extend(&b.poses);
    match robust::ransac(&poses, &RobustConfig::default()) {
        Err(CalibrationError::TwoPivots {
            first,
            second,
            poses,
            distance,
        }) => {
            assert_eq!(poses, 160);
            assert!(
                first + second <= 160 && first.min(second) >= 60,
                "{first} {second}"
            );
            assert!((distance - 30.0).abs() < 1.0, "pivots {distance} apart");
        }
        other => panic!(
            "expected a refusal, got {:?}",
            other.map(|f| f.calibration.tip)
        ),
    }
}

#[test]
fn one_gross_slip_among_many_is_found_by_the_streaming_pass() {
    let mut rec = Simulation {
        poses: 2000,
        seed: 5,
        ..Default::default()
    }
    .generate::<Tracker>();
    let p = rec.poses[777];
    rec.poses[777] = pivotcal_core::Pose::new(
        *p.rotation(),
        p.translation() + nalgebra::Vector3::new(0.0, 15.0, 0.0),
    )
    .unwrap();
    let fit = robust::auto(&rec.poses, &RobustConfig::default()).unwrap();
    assert!(fit.outliers.contains(&777));
    assert!(fit.outliers.len() <= 5, "{:?}", fit.outliers);
}

/// A 30-pose tool with a random tip 150-250 mm long, like the validation table's.
fn small_recording(seed: u64, slips: f64, rot_noise_deg: f64) -> Simulation {
    let len = 150.0 + (seed % 101) as f64;
    let x = ((seed * 7) % 31) as f64 - 15.0;
    let y = ((seed * 13) % 31) as f64 - 15.0;
    Simulation {
        poses: 30,
        outlier_fraction: slips,
        rot_noise_deg,
        tip: [x, y, (len * len - x * x - y * y).sqrt()],
        seed: 50_000 + seed,
        ..Default::default()
    }
}

#[test]
fn auto_finds_slips_in_small_recordings() {
    // n = 30 with 40% slips: the slips pull least squares so far that its residuals
    // hide them (the streaming test alone kept every pose about one time in ten).
    for seed in 0..60 {
        let rec = small_recording(seed, 0.4, 0.03).generate::<Tracker>();
        let fit = robust::auto(
            &rec.poses,
            &RobustConfig {
                seed,
                ..Default::default()
            },
        )
        .unwrap_or_else(|e| panic!("seed {seed}: refused {e}"));
        let slips_kept = (0..rec.poses.len())
            .filter(|&i| rec.slipped[i] && !fit.outliers.contains(&i))
            .count();
        let e = fit.calibration.tip.coords - rec.tip.coords;
        let m2 = e.dot(&(fit.calibration.tip_covariance.try_inverse().unwrap() * e));
        assert!(
            slips_kept <= 1 && m2 < 16.3,
            "seed {seed}: {slips_kept} slips kept, error {} (m2 {m2})",
            e.norm()
        );
    }
}

#[test]
fn clean_small_recordings_keep_every_pose() {
    // The consensus must not lock onto a tight subset of a clean 30-pose recording (it
    // did about one time in a hundred, even refusing "two groups"), and auto must give
    // the plain answer.
    for seed in 0..300 {
        let rec =
            small_recording(seed, 0.0, [0.0, 0.03, 0.1][seed as usize % 3]).generate::<Tracker>();
        let config = RobustConfig {
            seed,
            ..Default::default()
        };
        let r = robust::ransac(&rec.poses, &config)
            .unwrap_or_else(|e| panic!("seed {seed}: ransac refused clean data: {e}"));
        assert!(
            r.outliers.len() <= 2,
            "seed {seed}: ransac rejected {:?}",
            r.outliers
        );
        let a = robust::auto(&rec.poses, &config).unwrap();
        assert!(
            a.outliers.is_empty(),
            "seed {seed}: auto rejected {:?}",
            a.outliers
        );
    }
}

#[test]
fn irls_covariance_covers_the_truth_95_percent_of_the_time() {
    // Coverage of the reported 95% ellipsoid over 1000 clean recordings: binomial, sd
    // 0.0069, so 0.95 +- 3 sd; the weighted normal matrix as the bread gave about 0.86.
    let trials = 1000;
    let mut covered = 0;
    for seed in 0..trials {
        let rec = Simulation {
            poses: 100,
            rot_noise_deg: 0.0,
            seed: 70_000 + seed,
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
        let e = fit.calibration.tip.coords - rec.tip.coords;
        let m2 = e.dot(&(fit.calibration.tip_covariance.try_inverse().unwrap() * e));
        if m2 <= pivotcal_core::confidence_radius_squared(0.95, fit.calibration.dof) {
            covered += 1;
        }
    }
    let rate = covered as f64 / trials as f64;
    let band = 3.0 * (0.95 * 0.05 / trials as f64).sqrt();
    assert!(
        (rate - 0.95).abs() <= band,
        "coverage {rate}, want 0.95 +- {band:.4}"
    );
}

#[test]
fn corrected_removes_the_rotation_noise_bias_of_narrow_cones() {
    // 10 deg cone, 0.1 deg rotation noise, 1000 poses: least squares shrinks the tip
    // (errors in variables) by about 0.08 mm, as much as its noise; the mean error over
    // 40 recordings (sd of the mean about 0.015 mm) shows it.
    let trials = 40;
    let (mut plain, mut fixed) = (nalgebra::Vector3::zeros(), nalgebra::Vector3::zeros());
    for seed in 0..trials {
        let rec = Simulation {
            poses: 1000,
            cone_deg: 10.0,
            rot_noise_deg: 0.1,
            seed: 80_000 + seed,
            ..Default::default()
        }
        .generate::<Tracker>();
        let p = pivotcal_core::Calibration::from_poses(&rec.poses).unwrap();
        let c = pivotcal_core::corrected(&rec.poses, None).unwrap();
        plain += (p.tip.coords - rec.tip.coords) / trials as f64;
        fixed += (c.tip.coords - rec.tip.coords) / trials as f64;
    }
    assert!(plain.norm() > 0.05, "plain bias {}", plain.norm());
    assert!(fixed.norm() < 0.035, "corrected bias {}", fixed.norm());
}

/// The default's ellipsoid stays honest where rotation noise biases least squares
/// (10 deg cone, 0.1 deg, 1000 poses): it reports the plain answer, with an uncertainty
/// that includes the expected bias, so it still covers the truth about 95% of the time
/// (the noise-model scatter alone covered about 90%). Over 1000 recordings the count
/// inside must be within three binomial standard deviations of 950.
#[test]
fn auto_ellipsoid_covers_the_truth_under_rotation_noise_bias() {
    let trials = 1000;
    let mut inside = 0;
    for seed in 0..trials {
        let rec = Simulation {
            poses: 1000,
            cone_deg: 10.0,
            rot_noise_deg: 0.1,
            seed: 90_000 + seed,
            ..Default::default()
        }
        .generate::<Tracker>();
        let fit = robust::auto(&rec.poses, &RobustConfig::default()).unwrap();
        assert!(fit.outliers.is_empty());
        let cal = &fit.calibration;
        let plain = pivotcal_core::Calibration::from_poses(&rec.poses).unwrap();
        assert!(
            (cal.tip.coords - plain.tip.coords).norm() < 1e-9,
            "the plain answer"
        );
        let d = cal.tip.coords - rec.tip.coords;
        let m2 = d.dot(&(cal.tip_covariance.try_inverse().unwrap() * d));
        if m2 <= cal.tip_ellipsoid(0.95).radius_squared {
            inside += 1;
        }
    }
    let n = trials as f64;
    let band = 3.0 * (0.95 * 0.05 * n).sqrt();
    assert!(
        (inside as f64 - 0.95 * n).abs() <= band,
        "{inside} of {trials} inside, expected 950 +- {band:.0}"
    );
}

/// Tukey IRLS sets slips aside by their distance in units of the noise scale: with a
/// fifth of the poses slipped by 5-20 mm (at least 25 noise scales of 0.2 mm, far past
/// Tukey's 4.685), every slip gets zero weight and the tip is that of the clean poses,
/// inside its 99.9% ellipsoid (chi-square(3) 16.3) and within 0.5 mm. A fit that let
/// the slips keep their weight is pulled off by them.
#[test]
fn irls_gives_slips_no_weight() {
    for seed in 0..10 {
        let rec = Simulation {
            poses: 150,
            outlier_fraction: 0.2,
            slip_range: (5.0, 20.0),
            rot_noise_deg: 0.0,
            seed: 60_000 + seed,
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
        for (i, &s) in rec.slipped.iter().enumerate() {
            assert!(
                !s || fit.outliers.contains(&i),
                "seed {seed}: slip {i} kept"
            );
        }
        let e = fit.calibration.tip.coords - rec.tip.coords;
        let m2 = e.dot(&(fit.calibration.tip_covariance.try_inverse().unwrap() * e));
        assert!(
            m2 < 16.3 && e.norm() < 0.5,
            "seed {seed}: error {} (m2 {m2})",
            e.norm()
        );
    }
}

/// With the noise estimated, the weighted method re-estimates it after the first
/// weighted solve and solves again under the new model: two solves at least, also when
/// the first did not move the tip (noise-free poses, where any weighting gives the
/// exact tip, which it does).
#[test]
fn weighted_solves_again_under_the_re_estimated_noise() {
    let rec = Simulation {
        noise: 0.0,
        rot_noise_deg: 0.0,
        seed: 3,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let fit = weighted(&rec.poses, None).unwrap();
    assert!(fit.iterations >= 2, "{} solves", fit.iterations);
    let err = (fit.calibration.tip.coords - rec.tip.coords).norm();
    assert!(err < 1e-9 * rec.tip.coords.norm(), "tip off by {err}");
}

/// The weighted fit ends at its fixed point: one more generalised least-squares step,
/// written plainly here (the 6x6 normal equations of `[pivot; tip]` with each pose
/// weighted by the inverse of `s_t^2 I + s_r^2 [R tip]x [R tip]x^T` at the final tip),
/// moves the tip by under the documented stopping limit, 1e-9 of the tool's length.
/// Rotation noise dominating (0.5 deg at 200 mm against 0.01 translation noise) on a
/// 15 deg cone makes the weights depend on the tip, so it takes several steps.
#[test]
fn weighted_ends_at_its_fixed_point() {
    use nalgebra::{Matrix3, Matrix3x6, Matrix6, Vector3, Vector6};
    for seed in 0..3u64 {
        let rec = Simulation {
            poses: 300,
            cone_deg: 15.0,
            noise: 0.01,
            rot_noise_deg: 0.5,
            seed: 70 + seed,
            ..Simulation::default()
        }
        .generate::<Tracker>();
        let model = pivotcal_core::NoiseModel::from_degrees(0.01, 0.5);
        let fit = weighted(&rec.poses, Some(model)).unwrap();
        let tip = fit.calibration.tip.coords;
        let mut normal = Matrix6::zeros();
        let mut rhs = Vector6::zeros();
        for p in &rec.poses {
            let r = p.rotation();
            let v = r * tip;
            let sigma = Matrix3::identity() * model.trans_sd.powi(2)
                + (Matrix3::identity() * v.norm_squared() - v * v.transpose())
                    * model.rot_sd.powi(2);
            let w = sigma.try_inverse().unwrap();
            let mut j = Matrix3x6::zeros();
            j.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&(-Matrix3::identity()));
            j.fixed_view_mut::<3, 3>(0, 3).copy_from(r);
            normal += j.transpose() * w * j;
            rhs -= j.transpose() * w * p.translation();
        }
        let x = normal.lu().solve(&rhs).unwrap();
        let next = Vector3::new(x[3], x[4], x[5]);
        let moved = (next - tip).norm();
        assert!(
            moved < 1e-9 * tip.norm(),
            "seed {seed}: one more step moves the tip {moved:e}"
        );
    }
}
