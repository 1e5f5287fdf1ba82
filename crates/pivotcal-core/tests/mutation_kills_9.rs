//! Behaviours that the mutants of shard 9/40 broke and no other test held: each test
//! states the documented behaviour and takes its expected value from a hand computation,
//! a published value or a known simulated truth.

use nalgebra::Vector3;
use pivotcal_core::robust::{self, AutoPass, RobustConfig};
use pivotcal_core::segment;
use pivotcal_core::spin::tip_transform;
use pivotcal_core::{
    confidence_radius_squared, weighted, Accumulator, CalibrationError, NoiseModel,
    PhantomRegistration, Pose, Remedy, Simulation, Solution, Tool, Tracker, Warning,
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

/// The multi-pivot fit's RMS distance, recomputed from its own segments, tip and
/// divots: the root of the mean squared tip-to-divot distance over the poses used.
#[test]
fn multi_pivot_rms_distance_is_the_rms_over_the_poses_used() {
    let rec = PhantomRegistration {
        seed: 9,
        ..PhantomRegistration::default()
    }
    .generate(None);
    let mp = segment::multi_pivot(&rec.tool).unwrap();
    let (mut ss, mut used) = (0.0, 0usize);
    for s in &mp.segments {
        for p in &rec.tool[s.first..=s.last] {
            ss += (p.rotation() * mp.tip + p.translation() - mp.pivots[s.pivot]).norm_squared();
            used += 1;
        }
    }
    let want = (ss / used as f64).sqrt();
    assert!(
        (mp.rms_distance - want).abs() <= 1e-9 * want,
        "{} vs {want}",
        mp.rms_distance
    );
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

/// The stylus is held still, out of any divot, for exactly `stationary` frames after
/// the last visit: the frames carrying it there all move (none lands on the hold
/// early).
#[test]
fn the_end_hold_lasts_exactly_the_stationary_frames() {
    for seed in 0..5 {
        let ph = PhantomRegistration {
            seed,
            noise: 0.0,
            rot_noise_deg: 0.0,
            ..PhantomRegistration::default()
        };
        let rec = ph.generate(None);
        let last = rec.tool.last().unwrap();
        let still = rec
            .tool
            .iter()
            .rev()
            .take_while(|p| {
                p.rotation() == last.rotation() && p.translation() == last.translation()
            })
            .count();
        assert_eq!(still, ph.stationary, "seed {seed}");
    }
}

/// In a divot the hand turns the stylus slowly: from frame to frame the whole rotation
/// changes by no more than the shaft's sweep allows (as in the shaft test of
/// `simulated_phantom.rs`) plus the turn in the fingers, at most 20 degrees either way
/// at most once a visit, so `20 deg * 2 pi / (dwell - 1)` a frame.
#[test]
fn the_stylus_turns_slowly_about_its_shaft_in_a_divot() {
    for seed in 0..10 {
        let ph = PhantomRegistration {
            seed,
            noise: 0.0,
            rot_noise_deg: 0.0,
            ..PhantomRegistration::default()
        };
        let rec = ph.generate(None);
        let frames = (ph.dwell.0 - 1) as f64;
        let tau = std::f64::consts::TAU;
        let bound =
            2f64.sqrt() * ph.sweep_deg.1 / 2.0 * tau * 1.5 / frames + 20.0 * tau / frames + 1e-6;
        for &(first, last) in &rec.visits {
            for w in rec.tool[first..=last].windows(2) {
                let rel = w[0].rotation().transpose() * w[1].rotation();
                let angle = ((rel.trace() - 1.0) / 2.0)
                    .clamp(-1.0, 1.0)
                    .acos()
                    .to_degrees();
                assert!(
                    angle <= bound,
                    "seed {seed}: {angle} deg in a frame > {bound}"
                );
            }
        }
    }
}
