//! The noise model fitted to the residuals against the noise the simulation put in, and
//! the estimators' merge (the parallel pass 1) against the same poses added in one go.

use nalgebra::{Matrix3, Matrix6, Rotation3, Vector3};
use pivotcal_core::robust::AutoPass;
use pivotcal_core::{
    fit_noise, weighted, Accumulator, NoiseEstimator, NoiseModel, Pose, Simulation, Solution, Tool,
    Tracker, Warning,
};

fn solve(poses: &[Pose<Tool, Tracker>]) -> Solution<Tracker> {
    let mut acc = Accumulator::new();
    for p in poses {
        acc.add(p);
    }
    Solution::from_accumulator(&acc).unwrap()
}

fn recording(n: usize, noise: f64, rot_deg: f64, seed: u64) -> Vec<Pose<Tool, Tracker>> {
    Simulation {
        poses: n,
        noise,
        rot_noise_deg: rot_deg,
        seed,
        ..Simulation::default()
    }
    .generate::<Tracker>()
    .poses
}

/// Both parts of the model are recovered when both are present: the rotation noise
/// (0.1 deg at a 200 mm tip, about 0.35 mm) dominates the 0.05 mm translation noise, so a
/// fit that ignored the rotation part would put all of it into `trans_sd`. With 6000
/// residual components the estimates' relative standard deviation is a few percent, so
/// 15% bands are far outside chance.
#[test]
fn rotation_and_translation_noise_are_both_recovered() {
    let poses = recording(6000, 0.05, 0.1, 41);
    let sol = solve(&poses);
    let fit = fit_noise(&sol, &poses);
    let rot = fit.model.rot_sd_deg();
    assert!((rot - 0.1).abs() < 0.015, "rot_sd {rot} deg, put in 0.1");
    let t = fit.model.trans_sd;
    assert!((t - 0.05).abs() < 0.0075 * 2.0, "trans_sd {t}, put in 0.05");
    // Translation noise alone: no rotation part is invented.
    let poses = recording(6000, 0.2, 0.0, 42);
    let sol = solve(&poses);
    let fit = fit_noise(&sol, &poses);
    assert!((fit.model.trans_sd - 0.2).abs() < 0.01, "{:?}", fit.model);
    assert!(fit.model.rot_sd_deg() < 0.01, "{:?}", fit.model);
}

/// The covariance under the fitted model predicts the scatter of the tip over
/// independent recordings (rotation noise dominating, where a translation-only model
/// would be wrong by the lever arm).
#[test]
fn covariance_under_the_fitted_model_matches_the_scatter() {
    let trials = 200;
    let mut sq = 0.0;
    let mut predicted = 0.0;
    for seed in 0..trials {
        let poses = recording(400, 0.05, 0.1, 1000 + seed);
        let sol = solve(&poses);
        let fit = fit_noise(&sol, &poses);
        let truth = nalgebra::Vector3::from(Simulation::default().tip);
        sq += (sol.tip.coords - truth).norm_squared();
        // Trace of the tip block ([pivot; tip] order).
        predicted += fit.covariance.fixed_view::<3, 3>(3, 3).trace();
    }
    let ratio = sq / predicted;
    // The mean of 200 squared errors (3 dof each) has a relative sd of about
    // sqrt(2/600) = 6%; rotation noise adds a small bias. 0.7-1.4 is over 5 sd.
    assert!((0.7..1.4).contains(&ratio), "observed/predicted {ratio}");
}

/// Merging per-chunk estimators equals adding every pose to one (pass 1 runs on chunks
/// in parallel).
#[test]
fn merged_estimators_equal_one_estimator_over_all_poses() {
    let poses = recording(900, 0.1, 0.05, 7);
    let sol = solve(&poses);
    let mut whole = NoiseEstimator::new(&sol);
    let mut a = NoiseEstimator::new(&sol);
    let mut b = NoiseEstimator::new(&sol);
    for (i, p) in poses.iter().enumerate() {
        whole.add(p);
        if i < 300 {
            a.add(p);
        } else {
            b.add(p);
        }
    }
    a.merge(&b);
    let (w, m) = (whole.finish(), a.finish());
    assert_eq!(w.poses, m.poses);
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(1e-12);
    assert!(close(w.sum_squares, m.sum_squares));
    assert!(
        close(w.model.trans_sd, m.model.trans_sd),
        "{:?} {:?}",
        w.model,
        m.model
    );
    assert!(
        close(w.model.rot_sd, m.model.rot_sd),
        "{:?} {:?}",
        w.model,
        m.model
    );
    for (x, y) in w.covariance.iter().zip(m.covariance.iter()) {
        assert!((x - y).abs() <= 1e-9 * w.covariance.amax());
    }
}

/// The streaming slip test: a clean recording is not suspected, one with a single
/// 15 mm slip is, and merging chunk passes gives the same verdict.
#[test]
fn the_streaming_slip_test_tells_a_slip_from_noise() {
    let clean = recording(6000, 0.2, 0.02, 11);
    let sol = solve(&clean);
    let mut pass = AutoPass::new(sol.clone());
    for p in &clean {
        pass.add(p);
    }
    assert!(!pass.suspects_slips(), "clean recording suspected of slips");
    assert!(!pass.needs_poses());

    let mut slipped = clean.clone();
    let p = &slipped[3000];
    let moved = Pose::new(
        *p.rotation(),
        p.translation() + nalgebra::Vector3::new(15.0, 0.0, 0.0),
    )
    .unwrap();
    slipped[3000] = moved;
    let sol = solve(&slipped);
    let mut a = AutoPass::new(sol.clone());
    let mut b = AutoPass::new(sol);
    for (i, p) in slipped.iter().enumerate() {
        if i < 2000 {
            a.add(p);
        } else {
            b.add(p);
        }
    }
    a.merge(&b);
    assert!(
        a.suspects_slips(),
        "a 15 mm slip among 0.2 mm noise went unnoticed"
    );
}

/// Rotation noise alone (a tracker whose position is exact but whose orientation
/// jitters): the moment equations may then give a slightly negative translation
/// variance, which is clamped to zero with all of the residual put into rotation.
#[test]
fn rotation_noise_alone_is_all_rotation() {
    for seed in 0..12 {
        let poses = recording(3000, 0.0, 0.1, 60 + seed);
        let fit = fit_noise(&solve(&poses), &poses);
        let rot = fit.model.rot_sd_deg();
        assert!(
            (rot - 0.1).abs() < 0.015,
            "seed {seed}: rot_sd {rot} deg, put in 0.1"
        );
        assert!(fit.model.trans_sd < 0.05, "seed {seed}: {:?}", fit.model);
    }
}

/// The convention warning says which order was read and which fits.
#[test]
fn the_convention_warning_names_both_orders() {
    let w = pivotcal_core::Warning::Convention {
        order: Some(pivotcal_core::QuaternionOrder::ScalarLast),
        inverted: false,
        rms_as_read: 40.0,
        rms: 0.2,
        poses: 100,
    };
    let text = w.to_string();
    assert!(text.contains("x, y, z, w (scalar last)"), "{text}");
    assert!(text.contains("not w, x, y, z as read"), "{text}");
}

/// A tool whose frame has its origin at the tip (tip zero): rotation noise cannot move
/// the tip, so the whole residual is translation noise, `s_t^2 = sum |r_i|^2 / (3n - 6)`,
/// here with residuals put in by hand (and `P` the identity, so the covariance is
/// `s_t^2 I`).
#[test]
fn a_tip_at_the_tool_origin_is_all_translation_noise() {
    let pivot = Vector3::new(10.0, -20.0, 900.0);
    let n = 40;
    let mut est =
        NoiseEstimator::<Tracker>::from_parts(Vector3::zeros(), pivot, Matrix6::identity());
    let mut ss = 0.0;
    for i in 0..n {
        let f = i as f64;
        let r = Rotation3::from_euler_angles(0.1 * f, 0.05 * f, -0.03 * f);
        let e = Vector3::new((0.7 * f).sin(), (1.3 * f).cos(), 0.5 * (0.4 * f).sin()) * 0.3;
        ss += e.norm_squared();
        est.add(&Pose::from_rotation(&r, pivot + e).unwrap());
    }
    let fit = est.finish();
    let s2 = ss / (3.0 * n as f64 - 6.0);
    let sd = fit.model.trans_sd;
    assert!(
        (sd - s2.sqrt()).abs() <= 1e-12 * s2.sqrt(),
        "{sd} vs {}",
        s2.sqrt()
    );
    assert_eq!(fit.model.rot_sd, 0.0);
    assert!((fit.covariance - Matrix6::identity() * s2).amax() <= 1e-12 * s2);
}

/// The estimator counts the poses of its pass: empty before the first, not after, and
/// two halves merged hold as many as were added.
#[test]
fn noise_estimator_counts_its_poses() {
    let poses = recording(40, 0.2, 0.0, 3);
    let sol = solve(&poses);
    let mut a = NoiseEstimator::new(&sol);
    assert!(a.is_empty());
    assert_eq!(a.len(), 0);
    a.add(&poses[0]);
    assert!(!a.is_empty());
    assert_eq!(a.len(), 1);
    let mut b = NoiseEstimator::new(&sol);
    for p in &poses[1..] {
        b.add(p);
    }
    let mut empty = NoiseEstimator::new(&sol);
    empty.merge(&NoiseEstimator::new(&sol));
    assert!(empty.is_empty());
    a.merge(&b);
    assert!(!a.is_empty());
    assert_eq!(a.len(), 40);
}

/// The slip detection limit is `DETECT_FACTOR` times the median tip-to-pivot distance
/// of the least-squares fit; the pass keeps the distances in log bins 1% wide, so the
/// limit is within 1% of that product computed from the sorted distances.
#[test]
fn detection_limit_is_a_multiple_of_the_median_distance() {
    use pivotcal_core::robust::DETECT_FACTOR;
    for (noise, seed) in [(0.2, 12), (3.0, 13), (0.01, 14)] {
        let poses = recording(2001, noise, 0.0, seed);
        let sol = solve(&poses);
        let mut pass = AutoPass::new(sol.clone());
        let mut d: Vec<f64> = poses
            .iter()
            .map(|p| {
                pass.add(p);
                (p.rotation() * sol.tip.coords + p.translation() - sol.pivot.coords).norm()
            })
            .collect();
        d.sort_by(f64::total_cmp);
        let median = d[d.len().div_ceil(2) - 1];
        let ratio = pass.detection_limit() / (DETECT_FACTOR * median);
        assert!(
            (0.99..=1.01).contains(&ratio),
            "noise {noise}: ratio {ratio}"
        );
    }
}

/// The moment equations as the module documents them, written out here from their
/// definitions with plain 6x6 sums: `J_i = [-I | R_i]`, `v_i = R_i tip`, `u_i = v_i /
/// |v_i|`, `B_i B_i^T = |v_i|^2 I - v_i v_i^T`, `G = sum J^T B B^T J`, `K = sum J^T u
/// u^T J`, `P = (sum J^T J)^-1`, and
/// `sum |e|^2 = s_t^2 (3n - 6) + s_r^2 (2 n |tip|^2 - tr(P G))`,
/// `sum (u . e)^2 = s_t^2 (n - tr(P K)) + s_r^2 tr(P K P G)`,
/// solved by Cramer's rule. On residuals put in by hand (mostly across the shaft, a
/// little along it, so both variances come out positive) the estimator gives the same
/// two noise levels and the covariance `s_t^2 P + s_r^2 P G P`.
#[test]
fn the_moment_equations_are_the_documented_ones() {
    let tip = Vector3::new(10.0, -5.0, 180.0);
    let pivot = Vector3::new(400.0, -150.0, 1000.0);
    let n = 30;
    let rotations: Vec<Matrix3<f64>> = (0..n)
        .map(|i| {
            let f = i as f64;
            *Rotation3::from_euler_angles(0.4 * (0.7 * f).sin(), 0.4 * (1.1 * f).cos(), 0.9 * f)
                .matrix()
        })
        .collect();
    let jac = |r: &Matrix3<f64>| {
        let mut j = nalgebra::Matrix3x6::zeros();
        j.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-Matrix3::identity()));
        j.fixed_view_mut::<3, 3>(0, 3).copy_from(r);
        j
    };
    let mut ata = Matrix6::zeros();
    let mut g = Matrix6::zeros();
    let mut k = Matrix6::zeros();
    for r in &rotations {
        let j = jac(r);
        let v = r * tip;
        let u = v / v.norm();
        let bbt = Matrix3::identity() * v.norm_squared() - v * v.transpose();
        ata += j.transpose() * j;
        g += j.transpose() * bbt * j;
        k += j.transpose() * (u * u.transpose()) * j;
    }
    let p = ata.try_inverse().unwrap();
    let mut est = NoiseEstimator::<Tracker>::from_parts(tip, pivot, p);
    let (mut s_tot, mut s_par) = (0.0, 0.0);
    for (i, r) in rotations.iter().enumerate() {
        let f = i as f64;
        let v = r * tip;
        let u = v / v.norm();
        let across = u.cross(&Vector3::new(0.3, 1.0, -0.2)).normalize();
        let e = across * (0.4 * (1.7 * f).cos()) + u * (0.05 * (0.9 * f).sin());
        s_tot += e.norm_squared();
        s_par += u.dot(&e).powi(2);
        let t = pivot + e - v;
        est.add(&Pose::from_rotation(&Rotation3::from_matrix_unchecked(*r), t).unwrap());
    }
    let nf = n as f64;
    let a11 = 3.0 * nf - 6.0;
    let a12 = 2.0 * nf * tip.norm_squared() - (p * g).trace();
    let a21 = nf - (p * k).trace();
    let a22 = (p * k * p * g).trace();
    let det = a11 * a22 - a12 * a21;
    let st2 = (s_tot * a22 - a12 * s_par) / det;
    let sr2 = (a11 * s_par - a21 * s_tot) / det;
    assert!(st2 > 0.0 && sr2 > 0.0, "{st2} {sr2}");
    let fit = est.finish();
    let rel = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs();
    assert!(
        rel(fit.model.trans_sd, st2.sqrt()),
        "{:?} vs {}",
        fit.model,
        st2.sqrt()
    );
    assert!(
        rel(fit.model.rot_sd, sr2.sqrt()),
        "{:?} vs {}",
        fit.model,
        sr2.sqrt()
    );
    let cov = p * st2 + p * g * p * sr2;
    assert!((fit.covariance - cov).amax() <= 1e-9 * cov.amax());
}

/// Slips in the majority (60%, 2 to 20 units off the pivot, among 0.2 noise) make up
/// the median: the largest distance is then within six medians and the max test is
/// blind, but the RMS distance is far above five times the 10th-percentile distance
/// (a clean pose's), so the streaming pass still suspects slips.
#[test]
fn slips_in_the_majority_are_suspected_by_the_rms_test() {
    let rec = Simulation {
        poses: 6000,
        outlier_fraction: 0.6,
        seed: 19,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let sol = solve(&rec.poses);
    let mut pass = AutoPass::new(sol.clone());
    let mut max = 0.0f64;
    for p in &rec.poses {
        let r = pass.add(p);
        max = max.max(r.norm());
    }
    assert!(
        max <= pass.detection_limit(),
        "{max} vs {}",
        pass.detection_limit()
    );
    assert!(pass.suspects_slips());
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
