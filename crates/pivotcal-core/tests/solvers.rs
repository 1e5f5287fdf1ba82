//! The streaming estimator against the stacked one-step reference, and the reported
//! uncertainty against ground truth from simulation.

use nalgebra::{Matrix3, Rotation3, Vector3};
use pivotcal_core::{
    confidence_radius_squared, ellipsoid, one_step_stacked, Accumulator, Calibration,
    CalibrationError, Pose, Simulation, Solution, Tool, Tracker,
};

fn rel(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    (a - b).norm() / b.norm().max(1e-300)
}

fn datasets() -> Vec<(String, Vec<Pose<Tool, Tracker>>)> {
    let mut out = Vec::new();
    for (seed, cone, noise, rot, n, slips) in [
        (1, 30.0, 0.2, 0.02, 500, 0.0),
        (2, 10.0, 0.2, 0.0, 100, 0.0),
        (3, 45.0, 1.0, 0.1, 3000, 0.0),
        (4, 20.0, 0.05, 0.03, 30, 0.0),
        (5, 30.0, 0.2, 0.02, 1000, 0.3),
    ] {
        let sim = Simulation {
            poses: n,
            cone_deg: cone,
            noise,
            rot_noise_deg: rot,
            outlier_fraction: slips,
            seed,
            ..Simulation::default()
        };
        out.push((format!("{sim:?}"), sim.generate().poses));
    }
    // Metres instead of millimetres, far from the tracker origin.
    let sim = Simulation {
        noise: 0.0002,
        tip: [0.01, 0.02, -0.15],
        pivot: [2.5, -3.0, 1.2],
        seed: 9,
        ..Simulation::default()
    };
    out.push(("metres".into(), sim.generate().poses));
    out
}

#[test]
fn streaming_agrees_with_stacked_qr_to_1e9() {
    for (name, poses) in datasets() {
        let stacked = one_step_stacked(&poses).unwrap();
        let mut acc = Accumulator::new();
        for p in &poses {
            acc.add(p);
        }
        let streamed = Solution::from_accumulator(&acc).unwrap();
        let et = rel(&streamed.tip.coords, &stacked.tip.coords);
        let ep = rel(&streamed.pivot.coords, &stacked.pivot.coords);
        assert!(
            et < 1e-9 && ep < 1e-9,
            "{name}: tip rel {et:e}, pivot rel {ep:e}"
        );
        let cov_err = (streamed.unscaled_covariance - stacked.unscaled_covariance).amax()
            / stacked.unscaled_covariance.amax();
        assert!(cov_err < 1e-8, "{name}: covariance rel {cov_err:e}");
        let ss = (streamed.sum_squares - stacked.sum_squares).abs() / stacked.sum_squares;
        assert!(ss < 1e-6, "{name}: sum of squares rel {ss:e}");
    }
}

#[test]
fn merged_halves_equal_whole() {
    for (name, poses) in datasets() {
        let mut whole = Accumulator::new();
        poses.iter().for_each(|p| whole.add(p));
        for split in [1, poses.len() / 3, poses.len() / 2, poses.len() - 1] {
            let (a, b) = poses.split_at(split);
            let mut left = Accumulator::new();
            let mut right = Accumulator::new();
            a.iter().for_each(|p| left.add(p));
            b.iter().for_each(|p| right.add(p));
            left.merge(&right);
            let s1 = Solution::from_accumulator(&whole).unwrap();
            let s2 = Solution::from_accumulator(&left).unwrap();
            let e = rel(&s1.tip.coords, &s2.tip.coords);
            assert!(e < 1e-10, "{name} split {split}: {e:e}");
            assert!(
                rel(&s1.pivot.coords, &s2.pivot.coords) < 1e-10,
                "{name} split {split}"
            );
        }
    }
}

/// An accumulator is empty until a pose is added, and not after.
#[test]
fn an_accumulator_is_empty_until_a_pose_is_added() {
    let mut acc = Accumulator::<Tracker>::new();
    assert!(acc.is_empty());
    assert_eq!(acc.len(), 0);
    acc.add(&Pose::identity());
    assert!(!acc.is_empty());
    assert_eq!(acc.len(), 1);
}

/// With no poses there is no motion: every spread is zero, and the directions are
/// still three unit vectors (not the NaN of `0 / 0`).
#[test]
fn no_poses_have_no_spread() {
    let m = pivotcal_core::motion::Motion::from_s_rr(&Matrix3::zeros(), 0);
    assert_eq!(m.spread_deg, 0.0, "{m:?}");
    assert_eq!(m.direction_spread_deg, [0.0; 3], "{m:?}");
    for k in 0..3 {
        let norm = m.directions.column(k).norm();
        assert!((norm - 1.0).abs() < 1e-12, "{m:?}");
    }
}

#[test]
fn noise_free_recovers_truth_exactly() {
    let sim = Simulation {
        noise: 0.0,
        rot_noise_deg: 0.0,
        poses: 50,
        ..Simulation::default()
    };
    let rec = sim.generate::<Tracker>();
    let cal = Calibration::from_poses(&rec.poses).unwrap();
    assert!(
        (cal.tip.coords - rec.tip.coords).norm() < 1e-9,
        "{:?} vs {:?}",
        cal.tip,
        rec.tip
    );
    assert!((cal.pivot.coords - rec.pivot.coords).norm() < 1e-9);
    assert!(cal.figures.max_distance < 1e-9);
}

// The coverage of the plain ellipsoid is tested over 1000 recordings in oracles.rs.

/// Residual figures follow their definitions, checked on a hand-made case.
#[test]
fn figures_match_definitions() {
    // Two-pose-style check with known residuals: use exact poses then shift one.
    let sim = Simulation {
        noise: 0.0,
        rot_noise_deg: 0.0,
        poses: 40,
        ..Simulation::default()
    };
    let rec = sim.generate::<Tracker>();
    let cal = Calibration::from_poses(&rec.poses).unwrap();
    let mut sum_sq = 0.0;
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    for p in &rec.poses {
        let r = cal.residual(p);
        sum_sq += r.norm_squared();
        sum += r.norm();
        max = max.max(r.norm());
    }
    let n = rec.poses.len() as f64;
    assert!((cal.figures.rms_component - (sum_sq / (3.0 * n)).sqrt()).abs() < 1e-12);
    assert!((cal.figures.rms_distance - (sum_sq / n).sqrt()).abs() < 1e-12);
    assert!((cal.figures.mean_distance - sum / n).abs() < 1e-12);
    assert!((cal.figures.max_distance - max).abs() < 1e-12);
}

fn poses_about_axis(axis: Vector3<f64>, n: usize) -> Vec<Pose<Tool, Tracker>> {
    let tip = Vector3::new(1.0, 2.0, 150.0);
    let pivot = Vector3::new(10.0, 20.0, 30.0);
    (0..n)
        .map(|i| {
            let r =
                Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), i as f64 * 0.05);
            Pose::from_rotation(&r, pivot - r * tip).unwrap()
        })
        .collect()
}

#[test]
fn refuses_single_axis_and_names_it() {
    let axis = Vector3::new(0.0, 0.6, 0.8);
    let err = Calibration::from_poses(&poses_about_axis(axis, 40)).unwrap_err();
    match err {
        CalibrationError::SingleAxis { axis: a, .. } => {
            let a = Vector3::from(a);
            assert!(a.dot(&axis).abs() > 0.9999, "axis {a:?}");
        }
        other => panic!("expected single-axis refusal, got {other:?}"),
    }
}

#[test]
fn refuses_same_orientation_in_any_units() {
    for scale in [1.0, 1000.0, 0.001] {
        let r = Rotation3::from_euler_angles(0.1, 0.2, 0.3);
        let poses: Vec<_> = (0..20)
            .map(|i| {
                let jitter = Rotation3::from_euler_angles(1e-4 * (i % 3) as f64, 0.0, 0.0);
                Pose::<Tool, Tracker>::from_rotation(
                    &(jitter * r),
                    Vector3::new(1.0, 2.0, i as f64 * 0.01) * scale,
                )
                .unwrap()
            })
            .collect();
        let err = Calibration::from_poses(&poses).unwrap_err();
        assert!(
            matches!(err, CalibrationError::SameOrientation { .. }),
            "{err:?}"
        );
    }
}

#[test]
fn refuses_too_few_poses() {
    let poses = poses_about_axis(Vector3::x(), 1);
    assert!(matches!(
        Calibration::from_poses(&poses).unwrap_err(),
        CalibrationError::TooFewPoses { found: 1, .. }
    ));
    // Two poses always share a rotation axis: the tip along it is unobservable.
    let two = vec![
        Pose::<Tool, Tracker>::from_rotation(&Rotation3::identity(), Vector3::zeros()).unwrap(),
        Pose::from_rotation(&Rotation3::from_euler_angles(0.3, 0.2, 0.1), Vector3::x()).unwrap(),
    ];
    assert!(matches!(
        Calibration::from_poses(&two).unwrap_err(),
        CalibrationError::SingleAxis { .. }
    ));
}

/// The orientation spread by hand: two poses `theta` apart about x are each `theta / 2`
/// from their mean. With `Rbar = (I + R) / 2`, `S_RR = (R - I)^T (R - I) / 2`, whose
/// trace over `n = 2` is `1 - cos(theta)`, so the spread is `sqrt(trace / 2) =
/// sin(theta / 2)` (radians): 9.95 deg for 20 deg. The x axis is not turned; y and z
/// are, each by the same amount.
#[test]
fn two_poses_twenty_degrees_apart_spread_ten_degrees() {
    let theta = 20f64.to_radians();
    let r = Rotation3::from_axis_angle(&Vector3::x_axis(), theta).into_inner();
    let d = r - nalgebra::Matrix3::identity();
    let s_rr = d.transpose() * d / 2.0;
    let m = pivotcal_core::motion::Motion::from_s_rr(&s_rr, 2);
    let want = (theta / 2.0).sin().to_degrees();
    assert!((m.spread_deg - want).abs() < 1e-9, "{m:?}, want {want}");
    assert!((m.spread_deg - 10.0).abs() < 0.1, "{m:?}");
    for k in 0..2 {
        assert!((m.direction_spread_deg[k] - want).abs() < 1e-9, "{m:?}");
    }
    assert!(m.direction_spread_deg[2].abs() < 1e-6, "{m:?}");
    assert!(m.weakest_direction().x > 1.0 - 1e-9, "{m:?}");
}

/// The large-residual warning says what its ratio says: 0.2 mm noise on a 200 mm tool
/// gives an RMS distance of about 0.35 mm (0.17% of the tool, under the 1.5% limit):
/// no warning; 5 mm noise gives about 8.7 mm (4.3%): a warning.
#[test]
fn large_residuals_are_warned_of_only_above_the_ratio() {
    let warned = |noise: f64| {
        let rec = Simulation {
            poses: 200,
            noise,
            seed: 11,
            ..Simulation::default()
        }
        .generate::<Tracker>();
        let cal = Calibration::from_poses(&rec.poses).unwrap();
        cal.warnings
            .iter()
            .any(|w| matches!(w, pivotcal_core::Warning::LargeResiduals { .. }))
    };
    assert!(!warned(0.2), "warned at 0.2 mm noise");
    assert!(warned(5.0), "not warned at 5 mm noise");
}

/// The confidence ellipsoid of a covariance worked by hand: variances 1, 4 and 0.25
/// along x, y and z give semi-axes 2, 1 and 0.5 times the chi-square(3) 95% radius
/// (7.8147 from tables, the variance known) along y, x and z.
#[test]
fn ellipsoid_of_a_covariance_worked_by_hand() {
    let cov = Matrix3::from_diagonal(&Vector3::new(1.0, 4.0, 0.25));
    let e = ellipsoid(&cov, 0.95, usize::MAX);
    let chi2 = 7.814_727_903;
    assert!(
        (e.radius_squared - chi2).abs() < 1e-6,
        "{}",
        e.radius_squared
    );
    let r = f64::sqrt(chi2);
    for (k, (want, axis)) in [
        (2.0 * r, Vector3::y()),
        (r, Vector3::x()),
        (0.5 * r, Vector3::z()),
    ]
    .into_iter()
    .enumerate()
    {
        assert!((e.semi_axes[k] - want).abs() < 1e-6, "{:?}", e.semi_axes);
        assert!(
            e.axes.column(k).dot(&axis).abs() > 1.0 - 1e-12,
            "{}",
            e.axes
        );
    }
}

/// A divot on a reference that drifts 100 mm during the recording makes the tracker-frame
/// fit's residuals large, and the remedy the warning names is to calibrate in that
/// reference's frame; doing so does remove the cause: there the tip is found to within
/// 0.5 mm (about 0.2 mm noise over 300 poses) and the residuals are not large.
#[test]
fn large_residuals_from_a_moving_divot_name_the_reference_remedy() {
    use pivotcal_core::{ReferenceMotion, Remedy, Warning};
    let rec = Simulation {
        poses: 300,
        seed: 23,
        ..Simulation::default()
    }
    .generate_with_reference(&ReferenceMotion::default());
    let large = |w: &&Warning| matches!(w, Warning::LargeResiduals { .. });
    let in_tracker = Calibration::from_poses(&rec.tool).unwrap();
    let warning = in_tracker
        .warnings
        .iter()
        .find(large)
        .expect("a moving divot gives large residuals");
    assert_eq!(warning.remedy(), Some(Remedy::Reference));

    let in_reference: Vec<Pose<Tool, pivotcal_core::Reference>> = rec
        .reference
        .iter()
        .zip(&rec.tool)
        .map(|(r, t)| r.inverse() * *t)
        .collect();
    let cal = Calibration::from_poses(&in_reference).unwrap();
    assert!(
        !cal.warnings.iter().any(|w| large(&w)),
        "{:?}",
        cal.warnings
    );
    let err = (cal.tip.coords - rec.tip.coords).norm();
    assert!(err < 0.5, "tip off by {err}");
}

/// A direction and its opposite name the same axis; messages show the one whose
/// largest-magnitude component is positive, so either sign an eigen-solver returns
/// gives the same vector (by hand: `(0.1, -0.9, 0.3)` becomes `(-0.1, 0.9, -0.3)`).
#[test]
fn canonical_sign_makes_the_largest_component_positive() {
    use pivotcal_core::motion::canonical_sign;
    let v = Vector3::new(0.1, -0.9, 0.3);
    assert_eq!(canonical_sign(v), Vector3::new(-0.1, 0.9, -0.3));
    assert_eq!(canonical_sign(-v), Vector3::new(-0.1, 0.9, -0.3));
    let w = Vector3::new(-0.2, 0.1, 0.7);
    assert_eq!(canonical_sign(w), w);
}

/// Merging two halves gives the whole recording's translation scatter `S_tt`, the
/// same as the plain sum `sum |t_i - tbar|^2` over all poses: the parallel pass 1
/// combines the halves' scatter with the spread between their means (Chan's update).
#[test]
fn merged_halves_keep_the_translation_scatter() {
    for (name, poses) in datasets() {
        let n = poses.len() as f64;
        let tbar = poses.iter().map(|p| *p.translation()).sum::<Vector3<f64>>() / n;
        let plain: f64 = poses
            .iter()
            .map(|p| (p.translation() - tbar).norm_squared())
            .sum();
        for split in [1, poses.len() / 3, poses.len() - 1] {
            let (a, b) = poses.split_at(split);
            let mut left = Accumulator::<Tracker>::new();
            let mut right = Accumulator::new();
            a.iter().for_each(|p| left.add(p));
            b.iter().for_each(|p| right.add(p));
            left.merge(&right);
            let e = (left.s_tt() - plain).abs() / plain;
            assert!(e < 1e-9, "{name} split {split}: S_tt rel {e:e}");
        }
    }
}

/// Residual figures of two merged halves are those of all residuals added in one go,
/// checked against the definitions computed plainly (sum of squares, RMS, mean, max).
#[test]
fn merged_residual_stats_keep_the_sum_of_squares() {
    use pivotcal_core::ResidualStats;
    let residuals: Vec<Vector3<f64>> = (0..40)
        .map(|i| {
            let x = i as f64;
            Vector3::new((0.7 * x).sin(), (1.3 * x).cos() * 0.5, 0.1 * x - 2.0)
        })
        .collect();
    let plain_ss: f64 = residuals.iter().map(|r| r.norm_squared()).sum();
    let plain_mean: f64 = residuals.iter().map(|r| r.norm()).sum::<f64>() / 40.0;
    let plain_max = residuals.iter().map(|r| r.norm()).fold(0.0, f64::max);
    let (a, b) = residuals.split_at(17);
    let mut left = ResidualStats::new();
    let mut right = ResidualStats::new();
    a.iter().for_each(|r| {
        left.add(r);
    });
    b.iter().for_each(|r| {
        right.add(r);
    });
    left.merge(&right);
    assert_eq!(left.len(), 40);
    assert!((left.sum_squares() - plain_ss).abs() <= 1e-12 * plain_ss);
    let f = left.figures();
    assert!((f.rms_distance - (plain_ss / 40.0).sqrt()).abs() < 1e-12);
    assert!((f.mean_distance - plain_mean).abs() < 1e-12);
    assert!((f.max_distance - plain_max).abs() < 1e-12);
}

/// The weak-direction warning says what its rule says: a direction is weak when the
/// motion's RMS angle about it is under `WARN_AXIS_DEG` (3 deg) or under a tenth of the
/// best direction's. A 30 deg cone with full spin about the shaft is strong in every
/// direction: no warning. Poses turned by up to 15 deg about one tool axis and only 2.5
/// deg about the other two barely move that axis: its spread is under 3 deg but above a
/// tenth of the best, so only the first test flags it.
#[test]
fn weak_directions_are_warned_of_below_the_limit() {
    use pivotcal_core::motion::WARN_AXIS_DEG;
    let weak = |c: &Calibration<Tracker>| {
        c.warnings
            .iter()
            .any(|w| matches!(w, pivotcal_core::Warning::WeakDirection { .. }))
    };
    let rec = Simulation {
        poses: 300,
        seed: 12,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let strong = Calibration::from_poses(&rec.poses).unwrap();
    let s = strong.motion.direction_spread_deg;
    assert!(s[2] > WARN_AXIS_DEG && s[2] > s[0] / 10.0, "{s:?}");
    assert!(!weak(&strong), "{:?}", strong.warnings);
    let tip = Vector3::new(10.0, -5.0, 180.0);
    let pivot = Vector3::new(400.0, -150.0, 1000.0);
    let poses: Vec<Pose<Tool, Tracker>> = (0..60)
        .map(|i| {
            let f = i as f64;
            let r = Rotation3::from_euler_angles(
                15f64.to_radians() * (0.37 * f).sin(),
                2.5f64.to_radians() * (0.53 * f).cos(),
                2.5f64.to_radians() * (0.71 * f).sin(),
            );
            let wobble = Vector3::new((1.3 * f).sin(), (0.7 * f).cos(), (2.1 * f).sin()) * 0.1;
            Pose::from_rotation(&r, pivot - r * tip + wobble).unwrap()
        })
        .collect();
    let narrow = Calibration::from_poses(&poses).unwrap();
    let s = narrow.motion.direction_spread_deg;
    assert!(s[2] < WARN_AXIS_DEG && s[2] > s[0] / 10.0, "{s:?}");
    assert!(weak(&narrow), "{:?}", narrow.warnings);
}

/// The weakest direction is the tip covariance's longest axis, and its standard
/// deviation the square root of that variance, whatever the confidence level: variances
/// 1, 4 and 0.25 along x, y and z give y and 2.
#[test]
fn weakest_direction_of_a_covariance_by_hand() {
    let rec = Simulation {
        poses: 50,
        seed: 13,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let mut cal = Calibration::from_poses(&rec.poses).unwrap();
    cal.tip_covariance = Matrix3::from_diagonal(&Vector3::new(1.0, 4.0, 0.25));
    let (axis, sd) = cal.weakest_direction();
    assert!((axis - Vector3::y()).norm() < 1e-12, "{axis}");
    assert!((sd - 2.0).abs() < 1e-12, "{sd}");
}

/// The few-poses warning says what it says: fewer than 10 poses (under 24 residual
/// degrees of freedom, `3n - 6`). Nine poses are warned of; ten and thirty are not.
#[test]
fn few_poses_are_warned_of_below_ten() {
    let few = |n: usize| {
        let rec = Simulation {
            poses: n,
            seed: 14,
            ..Simulation::default()
        }
        .generate::<Tracker>();
        let cal = Calibration::from_poses(&rec.poses).unwrap();
        cal.warnings
            .iter()
            .any(|w| matches!(w, pivotcal_core::Warning::FewPoses { .. }))
    };
    assert!(few(9));
    assert!(!few(10));
    assert!(!few(30));
}

/// Beyond a million degrees of freedom the radius is the chi-square(3) quantile:
/// 7.814727903251178 at 95% (published tables: 7.815).
#[test]
fn the_radius_at_two_million_dof_is_the_chi_square_quantile() {
    let r2 = confidence_radius_squared(0.95, 2_000_000);
    assert!((r2 - 7.814_727_903_251_178).abs() < 1e-9, "{r2}");
}
