//! The live calibration against the independent simulator: it stops when its rule
//! says, and its answer is the file calibration of the poses it was given.

use pivotcal_core::{Pose, Tool, Tracker};
use pivotcal_engine::{
    calibrate, FileSource, LiveCalibration, Note, Options, Poses, StopReason, StopRule,
};
use pivotcal_io::ReadOptions;
use pivotcal_trackersim::Scenario;
use std::io::Write;

/// The simulator's poses as the tracker reports them, with their times.
fn poses(scenario: &Scenario) -> Vec<(f64, Pose<Tool, Tracker>)> {
    scenario
        .generate()
        .tool
        .iter()
        .flatten()
        .map(|p| (p.time, Pose::new(p.r, p.t).expect("a rotation")))
        .collect()
}

/// Feeds poses until the rule stops; returns the calibration, the reason and the
/// poses given.
fn run(
    poses: &[(f64, Pose<Tool, Tracker>)],
    rule: StopRule,
) -> (LiveCalibration<Tracker>, Option<StopReason>, Vec<Note>) {
    let mut live = LiveCalibration::<Tracker>::new("sim", Options::default(), rule, None);
    let mut notes = Vec::new();
    for (time, pose) in poses {
        let step = live.push(*time, *time, pose, None);
        notes.extend(step.note);
        if let Some(stop) = step.stop {
            return (live, Some(stop), notes);
        }
    }
    (live, None, notes)
}

fn radius(report: &pivotcal_engine::Report) -> f64 {
    report.tip_ellipsoid.as_ref().unwrap().semi_axes[0]
}

#[test]
fn it_stops_once_the_radius_is_below_the_target_and_not_much_later() {
    let scenario = Scenario {
        poses: 6000,
        seed: 7,
        ..Scenario::default()
    };
    let truth = scenario.generate().tip;
    let all = poses(&scenario);
    let target = 0.25;
    let rule = StopRule {
        until_ci: Some(target),
        ..StopRule::default()
    };
    let (live, stop, _) = run(&all, rule);
    let Some(StopReason::Radius {
        radius: r,
        target: t,
    }) = stop
    else {
        panic!("stopped for {stop:?}");
    };
    assert_eq!(t, target);
    assert!(r < target, "radius {r}");
    let n = live.len() as usize;
    assert!(n > 100 && n < all.len(), "stopped at {n}");
    let report = live.finish().calibrate(None).unwrap();
    assert!(radius(&report) < target);
    assert_eq!(report.poses_used, n);
    // The truth is inside the radius it claims (at 95%: this seed's).
    assert!(
        (report.tip - truth).norm() < target,
        "tip {} truth {truth}",
        report.tip
    );
    // The poses a check earlier (a twentieth fewer, at least 25) had not got there.
    let earlier = n - (n / 21).max(25);
    let rec = Poses::new(
        "earlier",
        &all[..earlier].iter().map(|p| p.1).collect::<Vec<_>>(),
    );
    let before = calibrate(&rec, &Options::default()).unwrap();
    assert!(
        radius(&before) >= target * 0.97,
        "{} at {earlier}",
        radius(&before)
    );
}

#[test]
fn its_answer_is_the_file_calibration_of_the_recorded_poses() {
    let scenario = Scenario {
        poses: 900,
        seed: 3,
        slip_fraction: 0.05,
        ..Scenario::default()
    };
    let all = poses(&scenario);
    let mut live =
        LiveCalibration::<Tracker>::new("sim", Options::default(), StopRule::default(), None);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.csv");
    let mut csv = std::fs::File::create(&path).unwrap();
    writeln!(csv, "time,x,y,z,qw,qx,qy,qz").unwrap();
    let mut notes = Vec::new();
    for (time, pose) in &all {
        let step = live.push(*time, *time, pose, None);
        assert!(step.stop.is_none());
        notes.extend(step.note);
        let rec = step.recorded.unwrap();
        let ([x, y, z], [qw, qx, qy, qz]) = (rec.translation, rec.quaternion);
        writeln!(csv, "{time},{x},{y},{z},{qw},{qx},{qy},{qz}").unwrap();
    }
    drop(csv);
    // The slips were seen as they happened.
    assert!(
        notes
            .iter()
            .any(|n| matches!(n, Note::Rejected { new, .. } if *new > 0)),
        "{notes:?}"
    );
    let status = live.status();
    assert!(status.rejected > 0 && status.map.is_some() && status.guidance.is_some());
    let report = live.finish().calibrate(None).unwrap();
    let file = FileSource::open(path.to_str().unwrap(), &ReadOptions::default()).unwrap();
    let offline = calibrate(&file, &Options::default()).unwrap();
    assert_eq!(report.tip, offline.tip);
    assert_eq!(report.pivot, offline.pivot);
    assert_eq!(report.tip_covariance, offline.tip_covariance);
    assert_eq!(report.outliers, offline.outliers);
    assert!(report.poses_rejected > 0);
    // No target, no warning about one.
    assert!(report
        .warnings
        .iter()
        .all(|w| !w.to_string().contains("target")));
}

#[test]
fn poses_and_seconds_stop_it_and_an_unreached_target_is_said() {
    let all = poses(&Scenario {
        poses: 400,
        ..Scenario::default()
    });
    let (live, stop, _) = run(
        &all,
        StopRule {
            poses: Some(150),
            until_ci: Some(1e-6),
            ..StopRule::default()
        },
    );
    assert_eq!(stop, Some(StopReason::Poses { poses: 150 }));
    let outcome = live.finish();
    assert!(!outcome.reached());
    let report = outcome.calibrate(None).unwrap();
    assert_eq!(report.poses_used, 150);
    assert!(
        report
            .warnings
            .iter()
            .any(|w| matches!(w, pivotcal_core::Warning::Unconverged { .. })),
        "{:?}",
        report.warnings
    );
    // 40 Hz: 5 s is 200 poses (the one at 5.0 s is the 201st).
    let (live, stop, _) = run(
        &all,
        StopRule {
            seconds: Some(5.0),
            ..StopRule::default()
        },
    );
    assert_eq!(stop, Some(StopReason::Seconds { seconds: 5.0 }));
    let t_last = all[live.len() as usize - 1].0;
    assert!(t_last >= 5.0 && all[live.len() as usize - 2].0 < 5.0);
}

#[test]
fn a_target_below_the_trackers_accuracy_stops_once_the_noise_is_below_the_floor() {
    // 0.25 mm stated accuracy gives this motion a 95% floor of tenths of a millimetre;
    // a target of 0.01 cannot be reached, and the run should stop once the noise's part
    // of the radius has shrunk to a quarter of the floor (radius <= 1.25 floor), not
    // while the radius is still well above it.
    let scenario = Scenario {
        poses: 6000,
        seed: 5,
        ..Scenario::default()
    };
    let all = poses(&scenario);
    let options = Options {
        tracker_accuracy: Some(0.25),
        ..Options::default()
    };
    let rule = StopRule {
        until_ci: Some(0.01),
        ..StopRule::default()
    };
    let mut live = LiveCalibration::<Tracker>::new("sim", options, rule, None);
    let mut stop = None;
    for (time, pose) in &all {
        if let Some(s) = live.push(*time, *time, pose, None).stop {
            stop = Some(s);
            break;
        }
    }
    let Some(StopReason::BelowAccuracy {
        radius: r,
        floor,
        target,
        accuracy,
    }) = stop
    else {
        panic!("stopped for {stop:?}");
    };
    assert_eq!((target, accuracy), (0.01, 0.25));
    assert!(floor >= target, "floor {floor}");
    // The radius holds the floor and at most a little noise above it.
    assert!(r >= floor && r <= 1.25 * floor, "radius {r}, floor {floor}");
    let n = live.len() as usize;
    assert!(n < all.len(), "stopped at {n}");
    let report = live.finish().calibrate(None).unwrap();
    assert!(
        (radius(&report) - r).abs() < 1e-9 * r,
        "{} {r}",
        radius(&report)
    );
}
