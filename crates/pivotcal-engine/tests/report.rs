//! The report's fields from simulated recordings with a known answer: tip and pivot
//! within their stated uncertainty of the truth, the counts of poses read, used and
//! rejected against the simulated slips, the robust threshold as given, the reference
//! frame's pairing and the reference's motion in the figures' data, and the residual
//! model the figures draw.

mod common;

use common::one_step;
use pivotcal_core::{ReferenceMotion, Simulation, Tracker};
use pivotcal_engine::{
    calibrate, calibrate_with_data, EngineKeys, FrameName, Layout, Method, Options, PairingRule,
    Poses, ReferencePairing, Robust,
};
use pivotcal_testkit::oracle::rel;

/// `x^T C^-1 x` for a 3-vector error and its covariance.
fn mahalanobis2(e: &nalgebra::Vector3<f64>, c: &nalgebra::Matrix3<f64>) -> f64 {
    (e.transpose() * c.try_inverse().expect("invertible") * e)[0]
}

/// A clean recording with the default options: the tip and pivot within their
/// covariance's reach of the truth (chi-square with 3 degrees of freedom, 99.99%: 21.1),
/// every pose used, and the figures the oracle's.
#[test]
fn a_clean_recording_reports_the_truth_and_the_oracles_figures() {
    let rec = Simulation {
        poses: 800,
        seed: 5,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let r = calibrate(
        &Poses::new("clean", &rec.poses).with_units(Some("mm".into())),
        &Options::default(),
    )
    .unwrap();
    let (et, ep) = (r.tip - rec.tip.coords, r.pivot - rec.pivot.coords);
    assert!(mahalanobis2(&et, &r.tip_covariance) < 21.1, "tip {et:?}");
    assert!(
        mahalanobis2(&ep, &r.pivot_covariance) < 21.1,
        "pivot {ep:?}"
    );
    assert_eq!((r.poses_total, r.poses_used), (800, 800));
    assert_eq!((r.poses_rejected, r.poses_trimmed), (0, 0));
    assert!(r.outliers.is_empty() && r.skipped.is_empty());
    assert_eq!(r.frame, FrameName::Tracker);
    assert_eq!(r.units.as_deref(), Some("mm"));
    assert_eq!(r.input.as_deref(), Some("clean (poses in memory)"));
    assert_eq!((r.method, r.robust), (Method::OneStep, Robust::Auto));
    let o = one_step(&rec.poses);
    assert!(rel(r.rms_distance, o.rms_distance, 1e-12) < 1e-7);
    assert!(rel(r.residual_variance.unwrap(), o.residual_variance, 1e-12) < 1e-7);
    // The motion: a 30 deg cone, full spin.
    let tilt = r.tilt_max_deg.expect("a tilt");
    assert!((25.0..36.0).contains(&tilt), "{tilt}");
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    // The JSON carries the same tip.
    let json: serde_json::Value = serde_json::from_str(&r.to_json()).unwrap();
    let tip: Vec<f64> = serde_json::from_value(json["tip"].clone()).unwrap();
    assert!((tip[0] - r.tip.x).abs() < 1e-9 && (tip[2] - r.tip.z).abs() < 1e-9);
    let keys: EngineKeys = r.to_file().extra;
    assert_eq!(keys.poses_rejected, 0);
}

/// A tenth of the poses slipped 5 to 20 mm out of the divot: the robust search rejects
/// slipped poses only, nearly all of them, and the tip stays within reach of the truth.
/// With a threshold of 30 mm given, no slip is beyond it and none is rejected.
#[test]
fn slips_are_rejected_and_the_threshold_is_the_one_given() {
    let rec = Simulation {
        poses: 600,
        outlier_fraction: 0.1,
        slip_range: (5.0, 20.0),
        seed: 11,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let slipped: Vec<usize> = (0..rec.poses.len()).filter(|&i| rec.slipped[i]).collect();
    assert!(slipped.len() > 30);
    let poses = Poses::new("slips", &rec.poses);
    for robust in [Robust::Auto, Robust::Ransac] {
        let r = calibrate(
            &poses,
            &Options {
                robust,
                ..Options::default()
            },
        )
        .unwrap();
        // Of the poses that did not slip, a tracker's noise puts one in a thousand
        // beyond a 3.3 sigma limit.
        let wrong = r.outliers.iter().filter(|i| !rec.slipped[**i]).count();
        assert!(wrong <= 3, "{robust:?}: {wrong} rejected that did not slip");
        assert!(10 * r.outliers.len() >= 9 * slipped.len(), "{robust:?}");
        assert_eq!(r.poses_rejected, r.outliers.len());
        assert_eq!((r.poses_total, r.poses_used), (600, 600 - r.outliers.len()));
        assert!((r.tip - rec.tip.coords).norm() < 1.0, "{robust:?}");
        let wide = calibrate(
            &poses,
            &Options {
                robust,
                threshold: Some(30.0),
                ..Options::default()
            },
        )
        .unwrap();
        assert_eq!(wide.poses_rejected, 0, "{robust:?}");
    }
    // Without a robust step, the slips pull the answer and nothing is rejected.
    let plain = calibrate(
        &poses,
        &Options {
            robust: Robust::None,
            ..Options::default()
        },
    )
    .unwrap();
    assert_eq!(plain.poses_rejected, 0);
    let o = one_step(&rec.poses);
    assert!(common::max_diff(&plain.tip, &o.tip) < 1e-7);
}

/// The residuals the figures draw are measured with the calibration's own residual
/// variance when no noise model was fitted (isotropic; the oracle's variance for the
/// plain least squares), and with the noise model where one was: the translation
/// noise along the tip's direction, and the rotation noise carried to the tip across
/// it.
#[test]
fn the_figures_residual_model_is_the_calibrations() {
    let rec = Simulation {
        poses: 500,
        seed: 3,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    for method in [
        Method::OneStep,
        Method::TwoStep,
        Method::Sphere,
        Method::Corrected,
        Method::Weighted,
    ] {
        let options = Options {
            method,
            robust: Robust::None,
            ..Options::default()
        };
        let out = calibrate_with_data(&Poses::new("sim", &rec.poses), &options, &Layout::default());
        let r = out.result.unwrap();
        let data = out.data.unwrap().unwrap();
        let residuals = data.residuals.expect("residuals");
        let model = residuals.model.expect("a residual model");
        let var = r.residual_variance.unwrap();
        // The report names the estimator that ran.
        assert_eq!((r.method, r.robust), (method, Robust::None));
        match &r.noise_model {
            None => {
                assert!(!model.fitted, "{method:?}");
                assert!(rel(model.along, var, 1e-12) < 1e-9, "{method:?}");
                assert!(rel(model.across, var, 1e-12) < 1e-9, "{method:?}");
            }
            Some(noise) => {
                assert!(model.fitted, "{method:?}");
                let t2 = noise.trans_sd.powi(2);
                let rot = noise.rot_sd_deg.to_radians() * r.tip.norm();
                assert!(rel(model.along, t2, 1e-12) < 1e-9, "{method:?}");
                assert!(
                    rel(model.across, t2 + rot * rot, 1e-12) < 1e-9,
                    "{method:?}"
                );
            }
        }
        if method == Method::OneStep {
            let o = one_step(&rec.poses);
            assert!(rel(var, o.residual_variance, 1e-12) < 1e-9);
        }
        assert_eq!(data.total, 500);
        assert_eq!(data.usable, 500);
        assert!(data.reference.is_none());
    }
}

fn reference_recording() -> (Poses, pivotcal_core::SimulatedReferenceRecording) {
    let rec = Simulation {
        poses: 500,
        seed: 21,
        ..Simulation::default()
    }
    .generate_with_reference(&ReferenceMotion::default());
    let mut poses = Poses::empty("with reference", "poses in memory");
    for (t, r) in rec.tool.iter().zip(&rec.reference) {
        poses.push(None, Ok(*t), Some(Ok(*r)));
    }
    (poses, rec)
}

/// In the reference's frame: the divot found in the reference's frame, the pairing as
/// the source states it, and the figures' data hold the reference's motion, 100 mm and
/// 20 deg over the recording, from its poses as the test reads them. In the tracker's
/// frame the same records give no reference motion.
#[test]
fn a_moving_reference_is_reported_in_its_frame() {
    let (mut poses, rec) = reference_recording();
    let pairing = ReferencePairing {
        reference: "reference".into(),
        rule: PairingRule::AtToolTime,
        max_gap_s: Some(0.02),
        largest_gap_s: 0.004,
    };
    poses.set_pairing(Some(pairing.clone()));
    let options = Options {
        reference: Some("reference".into()),
        ..Options::default()
    };
    let out = calibrate_with_data(&poses, &options, &Layout::default());
    let r = out.result.unwrap();
    assert_eq!(r.frame, FrameName::Reference);
    assert!(r.in_reference());
    assert_eq!(r.reference_pairing, Some(pairing));
    assert!((r.tip - rec.tip.coords).norm() < 1.0);
    assert!((r.pivot - rec.pivot.coords).norm() < 1.0);
    let columns = out
        .data
        .unwrap()
        .unwrap()
        .reference
        .expect("the reference's motion");
    let first = rec.reference[0];
    let moved = rec
        .reference
        .iter()
        .map(|p| (p.translation() - first.translation()).norm())
        .fold(0.0, f64::max);
    let turned = rec
        .reference
        .iter()
        .map(|p| {
            let rel = first.rotation().transpose() * p.rotation();
            ((rel.trace() - 1.0) / 2.0)
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees()
        })
        .fold(0.0, f64::max);
    let max = |f: &dyn Fn(&pivotcal_engine::report_data::ReferenceColumn) -> f64| {
        columns.iter().map(f).fold(0.0, f64::max)
    };
    assert!(
        (max(&|c| c.displacement.max) - moved).abs() < 1e-9,
        "{moved}"
    );
    assert!(
        (max(&|c| c.angle_deg.max) - turned).abs() < 1e-6,
        "{turned}"
    );
    assert!((moved - 100.0).abs() < 2.0 && (turned - 20.0).abs() < 1.0);
    let n: u64 = columns.iter().map(|c| c.displacement.count).sum();
    assert_eq!(n, 500);
    // The tracker's frame: the reference is not looked at.
    let tracker = calibrate_with_data(
        &poses,
        &Options {
            robust: Robust::Ransac,
            ..Options::default()
        },
        &Layout::default(),
    );
    assert!(tracker.data.unwrap().unwrap().reference.is_none());
    let r = tracker.result.unwrap();
    assert_eq!(r.frame, FrameName::Tracker);
    assert_eq!(r.reference_pairing, None);
}
