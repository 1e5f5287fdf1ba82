//! Checking a stored calibration against a new recording, through the engine: from the
//! rotation of the poses and against the stored divot, a stored tip equal to the
//! simulation's truth is unchanged and one moved by 3 mm is changed by that much, each
//! report naming the mode it used; the change's uncertainty from the rotation is the
//! calibration's own of the same poses, with a confidence region once every direction
//! is observed.

use pivotcal_core::verify::Request;
use pivotcal_core::{Simulation, Tracker};
use pivotcal_engine::{stored, verify, Duplicates, Poses};

fn recording() -> (Poses, pivotcal_core::SimulatedRecording<Tracker>) {
    let rec = Simulation {
        poses: 600,
        seed: 8,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    (Poses::new("check", &rec.poses), rec)
}

fn arr(v: &nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

#[test]
fn the_true_tip_is_unchanged_and_a_moved_one_changed_in_both_modes() {
    let (poses, rec) = recording();
    let truth = rec.tip.coords;
    let moved = truth + nalgebra::Vector3::new(0.0, 0.0, 3.0);
    for (same_divot, mode) in [(false, "rotation"), (true, "same-divot")] {
        let request = Request {
            tolerance: Some(1.0),
            same_divot,
            ..Request::default()
        };
        let pivot = Some(arr(&rec.pivot.coords));
        let at_truth = verify(
            &poses,
            &stored(arr(&truth), None, pivot, None),
            &request,
            false,
            Duplicates::Drop,
        )
        .unwrap();
        assert_eq!(at_truth.mode, mode);
        assert_eq!(at_truth.verdict, "unchanged", "{mode}: {at_truth:?}");
        assert!(at_truth.distance < 0.5, "{mode}: {}", at_truth.distance);
        assert_eq!(at_truth.poses_used, 600);
        let off = verify(
            &poses,
            &stored(arr(&moved), None, pivot, None),
            &request,
            false,
            Duplicates::Drop,
        )
        .unwrap();
        assert_eq!(off.mode, mode);
        assert_eq!(off.verdict, "changed", "{mode}: {off:?}");
        // The change takes the stored tip back to the truth.
        assert!((off.distance - 3.0).abs() < 0.5, "{mode}: {}", off.distance);
        assert!(
            (off.change[2] + 3.0).abs() < 0.5,
            "{mode}: {:?}",
            off.change
        );
        assert!((nalgebra::Vector3::from(off.tip) - truth).norm() < 0.5);
        assert_eq!(off.stored_tip, arr(&moved));
        // Every direction is observed by a full cone: a confidence region.
        assert_eq!(off.observed.len(), 3, "{mode}");
        let region = off.region.as_ref().expect("a region");
        assert!(region.semi_axes.iter().all(|a| *a > 0.0 && a.is_finite()));
    }
}

/// From the rotation, with the stored tip taken as exact, the change's covariance is
/// the new recording's tip covariance: the calibration of the same poses states it.
#[test]
fn the_changes_uncertainty_is_the_recordings_tip_uncertainty() {
    let (poses, rec) = recording();
    let check = verify(
        &poses,
        &stored(arr(&rec.tip.coords), None, None, None),
        &Request::default(),
        false,
        Duplicates::Drop,
    )
    .unwrap();
    let report = pivotcal_engine::calibrate(&poses, &pivotcal_engine::Options::default()).unwrap();
    let (a, b) = (
        check.check.covariance.trace(),
        report.tip_covariance.trace(),
    );
    assert!((a / b - 1.0).abs() < 0.3, "verify {a}, calibrate {b}");
    assert_eq!(check.verdict, "no change detected");
}

/// A tool only spun about one axis shows nothing of the tip along that axis: that
/// direction is unobserved, and no confidence region is drawn.
#[test]
fn a_spin_about_one_axis_leaves_a_direction_unobserved() {
    let rec = Simulation {
        poses: 400,
        cone_deg: 0.0,
        seed: 2,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let check = verify(
        &Poses::new("spin", &rec.poses),
        &stored(arr(&rec.tip.coords), None, None, None),
        &Request::default(),
        false,
        Duplicates::Drop,
    )
    .unwrap();
    assert!(check.observed.len() < 3, "{:?}", check.observed);
    assert!(!check.unobserved.is_empty());
    assert!(check.region.is_none());
}
