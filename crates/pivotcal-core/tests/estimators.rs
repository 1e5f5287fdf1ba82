//! Reduced versions of the validation table's properties, with fixed seeds, against
//! simulations with a known answer.
use pivotcal_core::robust::{self, RobustConfig};
use pivotcal_core::{CalibrationError, Simulation, Tracker};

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
        Err(CalibrationError::NoConsensus(msg)) => assert!(msg.contains("multi-pivot"), "{msg}"),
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
