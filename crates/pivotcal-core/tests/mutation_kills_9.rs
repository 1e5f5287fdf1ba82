//! Behaviours that the mutants of shard 9/40 broke and no other test held: each test
//! states the documented behaviour and takes its expected value from a hand computation,
//! a published value or a known simulated truth.

use nalgebra::Vector3;
use pivotcal_core::robust::AutoPass;
use pivotcal_core::spin::tip_transform;
use pivotcal_core::{
    confidence_radius_squared, weighted, Accumulator, NoiseModel, Pose, Remedy, Simulation,
    Solution, Tool, Tracker, Warning,
};

/// A 4x4 bottom row is accepted within 1e-6 of `0 0 0 1`, the limit included, in each
/// of its three zero places (`1 - 1e-6` is not exactly 1e-6 from 1 in `f64`).
#[test]
fn a_bottom_row_exactly_1e6_off_is_accepted_in_every_zero_place() {
    for k in 0..3 {
        let mut m = [
            1.0, 0.0, 0.0, 10.0, 0.0, 1.0, 0.0, 20.0, 0.0, 0.0, 1.0, 30.0, 0.0, 0.0, 0.0, 1.0,
        ];
        m[12 + k] = 1e-6;
        let p = Pose::<Tool, Tracker>::from_row_major_4x4(&m)
            .unwrap_or_else(|e| panic!("place {k}: {e}"));
        assert_eq!(p.translation(), &Vector3::new(10.0, 20.0, 30.0));
        m[12 + k] = 2e-6;
        assert!(
            Pose::<Tool, Tracker>::from_row_major_4x4(&m).is_err(),
            "place {k}"
        );
    }
}

/// An inverted reading's remedy is to invert the poses.
#[test]
fn the_inverted_warning_names_inversion_as_its_remedy() {
    let w = Warning::Inverted {
        tip_length: 900.0,
        pivot_distance: 150.0,
        beyond: Some(500.0),
    };
    assert_eq!(w.remedy(), Some(Remedy::Invert));
}

/// The tip frame's Z axis points from the tool origin towards the tip, whichever sign
/// the given shaft direction has; the frame's origin is the tip.
#[test]
fn the_tip_frames_z_points_towards_the_tip_for_either_shaft_sign() {
    let tip = Vector3::new(3.0, -4.0, 120.0);
    for shaft in [Vector3::new(0.0, 0.0, 1.0), Vector3::new(0.0, 0.0, -1.0)] {
        let f = tip_transform(&tip, Some(&shaft)).unwrap();
        let z = f.rotation().column(2).into_owned();
        assert!(
            (z - Vector3::z()).norm() < 1e-12,
            "shaft {shaft:?}: z = {z:?}"
        );
        assert!((f.translation() - tip).norm() < 1e-12);
    }
}

/// Beyond a million degrees of freedom the radius is the chi-square(3) quantile:
/// 7.814727903251178 at 95% (published tables: 7.815).
#[test]
fn the_radius_at_two_million_dof_is_the_chi_square_quantile() {
    let r2 = confidence_radius_squared(0.95, 2_000_000);
    assert!((r2 - 7.814_727_903_251_178).abs() < 1e-9, "{r2}");
}

/// With the noise estimated, the weighted method rescales its covariance by the
/// weighted residuals over their degrees of freedom, which is near 1 when the model
/// fits: so the tip covariance matches the one reported with the true model given
/// (factor 1) within the scatter of a chi-square over some 1500 degrees of freedom
/// (sd about 4%) and of the estimated model.
#[test]
fn the_weighted_covariance_with_estimated_noise_matches_the_known_model() {
    let sim = Simulation {
        poses: 500,
        noise: 0.2,
        rot_noise_deg: 0.0,
        seed: 9_009,
        ..Simulation::default()
    };
    let rec = sim.generate::<Tracker>();
    let truth = NoiseModel {
        trans_sd: 0.2,
        rot_sd: 1e-9,
    };
    let known = weighted(&rec.poses, Some(truth)).unwrap().calibration;
    let estimated = weighted(&rec.poses, None).unwrap().calibration;
    let ratio = estimated.tip_covariance.trace() / known.tip_covariance.trace();
    assert!((0.7..1.4).contains(&ratio), "{ratio}");
}

/// The rotation-bias warning compares the bias with the scatter, two lengths in the
/// same unit, so the same recording in metres gets the warning it gets in millimetres.
#[test]
fn the_rotation_bias_warning_does_not_depend_on_the_unit() {
    let sim = Simulation {
        poses: 2000,
        cone_deg: 8.0,
        noise: 0.02,
        rot_noise_deg: 0.5,
        seed: 9_010,
        ..Simulation::default()
    };
    let rec = sim.generate::<Tracker>();
    let metres: Vec<Pose<Tool, Tracker>> = rec
        .poses
        .iter()
        .map(|p| Pose::new(*p.rotation(), p.translation() * 1e-3).unwrap())
        .collect();
    let warned = |poses: &[Pose<Tool, Tracker>]| {
        let mut acc = Accumulator::new();
        for p in poses {
            acc.add(p);
        }
        let mut pass = AutoPass::new(Solution::from_accumulator(&acc).unwrap());
        for p in poses {
            pass.add(p);
        }
        let fit = pass.finish();
        fit.calibration
            .warnings
            .iter()
            .any(|w| matches!(w, Warning::RotationBias { .. }))
    };
    assert!(warned(&rec.poses), "millimetres");
    assert!(warned(&metres), "metres");
}
