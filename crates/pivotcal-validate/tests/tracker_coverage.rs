//! The 95% ellipsoid against the independent tracker simulator: two-sided coverage over
//! 1000 recordings per condition, on noise the estimators do not assume (anisotropic
//! marker noise fitted per frame, noise that persists from frame to frame, a smooth
//! field distortion). The seeds are fixed, so each figure is reproducible; the band
//! 0.93-0.97 is what an honest 95% ellipsoid gives over 1000 recordings.

use pivotcal_validate::trackers::{conditions, coverage, TrackerCondition};

fn condition(name: &str) -> TrackerCondition {
    conditions()
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no condition {name}"))
}

fn check(name: &str) {
    let c = coverage(&condition(name), 1000, 2);
    assert!(c.refused <= 50, "{name}: {} refused", c.refused);
    assert!(
        (0.93..=0.97).contains(&c.covered),
        "{name}: 95% ellipsoid covered {:.3} of 1000 recordings",
        c.covered
    );
}

#[test]
fn independent_optical_poses() {
    check("optical, 50 independent poses, 15 deg");
    check("optical, 50 independent poses, 40 deg");
}

#[test]
fn the_fewest_poses() {
    check("optical, 6 independent poses, 30 deg");
    check("optical, 12 independent poses, 30 deg");
}

#[test]
fn a_hand_at_40_hz() {
    check("optical, hand at 40 Hz, 500 poses");
}

#[test]
fn noise_that_persists_fifty_frames_over_1000_poses() {
    check("optical, hand, noise lag-1 0.98");
    check("optical, hand, 200 poses at 20 Hz, lag-1 0.9");
}

#[test]
fn several_divots() {
    check("4 divots with transits, --multi-pivot");
    check("4 divots with transits, noise lag-1 0.9, --multi-pivot");
}

#[test]
fn noise_that_persists_half_a_frame() {
    check("optical, hand, noise lag-1 0.5");
}

#[test]
fn noise_that_persists_ten_frames() {
    check("optical, hand, noise lag-1 0.9");
}

#[test]
fn weighted_with_persistent_noise() {
    check("weighted, hand, noise lag-1 0.9");
}

#[test]
fn distortion_with_the_tracker_accuracy_given() {
    check("optical, hand, distortion 0.25 mm, --tracker-accuracy");
    check("optical, hand, distortion 0.1 mm, --tracker-accuracy");
}

/// An electromagnetic sensor's field distortion, its size given with the tracker's
/// kind: the sensor reports its own pose, so the model's gradient is the field's own.
#[test]
fn em_distortion_with_the_tracker_accuracy_given() {
    check("EM sensor, distortion 0.75 mm, --tracker-accuracy");
    check("EM sensor, distortion 1.5 mm, --tracker-accuracy");
}

/// The distortion that the recording cannot show: without the tracker's accuracy the
/// ellipsoid misses, and the result says what it covers.
#[test]
fn distortion_without_the_tracker_accuracy_is_not_covered_and_says_so() {
    let c = condition("optical, hand, distortion 0.25 mm, not given");
    let cov = coverage(&c, 1000, 2);
    assert!(cov.covered < 0.8, "{:.3}", cov.covered);
    let (report, _) = pivotcal_validate::trackers::calibrate_one(&c, 7).expect("calibrates");
    let u = report.uncertainty.expect("described");
    assert_eq!(u.tracker_accuracy, None);
    assert!(u.covers.contains("noise only"), "{}", u.covers);
}

/// `verify` of an unchanged tool: the 95% region of the change holds zero 93-97% of the
/// time, with independent poses and with noise persisting ten frames.
#[test]
fn verify_of_an_unchanged_tool() {
    for name in [
        "optical, 50 independent poses, 40 deg",
        "optical, hand, noise lag-1 0.9",
    ] {
        let (covered, refused) =
            pivotcal_validate::trackers::verify_coverage(&condition(name), 1000);
        eprintln!("verify, {name}: {covered:.3} covered, {refused} refused");
        assert!(refused <= 50, "{name}: {refused} refused");
        assert!(
            (0.93..=0.97).contains(&covered),
            "{name}: verify's 95% region held the unchanged tip in {covered:.3}"
        );
    }
}
