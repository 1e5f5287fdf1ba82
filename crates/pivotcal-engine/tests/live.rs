//! The live calibration against the independent simulator: it stops when its rule
//! says (the target only once the coverage allows it, the clock even without a pose),
//! its answer is the file calibration of the poses it was given, its status is the
//! least squares of the poses so far, and in a reference's frame it pairs each pose
//! with the reference's and says how.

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

/// The clock alone stops a run with a time limit (no pose needed), and the reason is
/// kept; a run without one never stops on the clock.
#[test]
fn the_clock_stops_a_run_without_a_pose() {
    let rule = StopRule {
        seconds: Some(5.0),
        ..StopRule::default()
    };
    let mut live = LiveCalibration::<Tracker>::new("sim", Options::default(), rule, None);
    assert_eq!(live.tick(4.999), None);
    assert_eq!(live.stopped(), None);
    assert_eq!(live.tick(5.0), Some(StopReason::Seconds { seconds: 5.0 }));
    assert_eq!(live.stopped(), Some(&StopReason::Seconds { seconds: 5.0 }));
    assert!(live.is_empty());
    let mut free =
        LiveCalibration::<Tracker>::new("sim", Options::default(), StopRule::default(), None);
    assert_eq!(free.tick(1e9), None);
}

/// The target radius is not taken as reached while the motion leaves a tool direction
/// uncovered: with a coverage nothing reaches, an easy target never stops the run; with
/// none asked, the same target stops it at its first full calibration.
#[test]
fn the_target_waits_for_the_coverage() {
    let all = poses(&Scenario {
        poses: 300,
        ..Scenario::default()
    });
    let rule = |min: f64| StopRule {
        until_ci: Some(100.0),
        min_coverage_deg: Some(min),
        ..StopRule::default()
    };
    let (_, stop, _) = run(&all, rule(179.0));
    assert_eq!(stop, None);
    let (live, stop, _) = run(&all, rule(0.0));
    match stop {
        Some(StopReason::Radius { radius, target }) => {
            assert_eq!(target, 100.0);
            assert!(radius < 100.0);
        }
        other => panic!("{other:?}"),
    }
    assert!(live.len() <= 60, "{}", live.len());
    assert!(live.finish().reached());
}

/// What a display shows: nothing solved before ten poses; then the least-squares tip
/// and RMS distance of the poses so far and of the last twenty, as the oracle computes
/// them, and the count of messages without a pose in the run's record.
#[test]
fn the_status_is_the_least_squares_of_the_poses_so_far() {
    let all = poses(&Scenario {
        poses: 200,
        ..Scenario::default()
    });
    let mut live =
        LiveCalibration::<Tracker>::new("sim", Options::default(), StopRule::default(), None);
    let mut given = Vec::new();
    for (k, (time, pose)) in all.iter().enumerate() {
        if k == 9 {
            let s = live.status();
            assert_eq!(s.poses, 9);
            assert!(s.tip.is_none() && s.rms_distance.is_none());
        }
        if k % 50 == 7 {
            live.push_unusable(pivotcal_core::SkipReason::Missing { tool: None });
        }
        let step = live.push(*time, *time, pose, None);
        given.push(step.recorded.expect("recorded").pose);
    }
    let s = live.status();
    assert_eq!(s.poses, all.len() as u64);
    let plain: Vec<_> = given.iter().map(plain_pose).collect();
    let o = pivotcal_testkit::oracle::one_step(&plain);
    let tip = s.tip.unwrap();
    assert!(
        (0..3).all(|k| (tip[k] - o.tip[k]).abs() < 1e-7),
        "{tip:?} {:?}",
        o.tip
    );
    assert!((s.rms_distance.unwrap() - o.rms_distance).abs() < 1e-7 * o.rms_distance);
    let recent = &plain[plain.len() - 20..];
    let ss: f64 = recent
        .iter()
        .map(|p| {
            let q = p.apply(o.tip);
            (0..3).map(|k| (q[k] - o.pivot[k]).powi(2)).sum::<f64>()
        })
        .sum();
    let rms_recent = (ss / 20.0).sqrt();
    assert!((s.recent_rms_distance.unwrap() - rms_recent).abs() < 1e-6 * rms_recent);
    assert!(s.map.is_some() && s.radius.is_some());
    let outcome = live.finish();
    let report = outcome.calibrate(None).unwrap();
    assert_eq!(report.poses_total, all.len() + 4);
    assert_eq!(
        report
            .skipped
            .get(&pivotcal_core::SkipReason::Missing { tool: None }),
        Some(&4)
    );
}

/// In a reference's frame: each tool pose is taken relative to the reference's, a pose
/// without its reference is not used, and the run's record says how they were paired,
/// with the largest gap given.
#[test]
fn a_reference_frame_run_pairs_each_pose_with_the_reference() {
    use pivotcal_core::{Reference, ReferenceMotion, Simulation};
    let rec = Simulation {
        poses: 300,
        seed: 9,
        ..Simulation::default()
    }
    .generate_with_reference(&ReferenceMotion::default());
    let pairing = pivotcal_engine::LivePairing {
        reference: "ref".into(),
        max_gap_s: 0.02,
    };
    let options = Options {
        reference: Some("ref".into()),
        ..Options::default()
    };
    let mut live =
        LiveCalibration::<Reference>::new("sim", options, StopRule::default(), Some(pairing));
    for (k, (tool, reference)) in rec.tool.iter().zip(&rec.reference).enumerate() {
        let t = k as f64 * 0.025;
        let gap = if k == 100 { 0.015 } else { 0.001 };
        let step = live.push(t, t, tool, Some((reference, gap)));
        let relative = step.recorded.expect("paired").pose;
        let expected = reference.inverse() * *tool;
        assert!((relative.translation() - expected.translation()).norm() < 1e-9);
        if k == 150 {
            // No reference in this message: not used.
            assert!(live.push(t, t, tool, None).recorded.is_none());
        }
    }
    assert_eq!(live.len(), 300);
    let report = live.finish().calibrate(None).unwrap();
    assert!((report.tip - rec.tip.coords).norm() < 1.0);
    assert!((report.pivot - rec.pivot.coords).norm() < 1.0);
    let p = report.reference_pairing.expect("a pairing");
    assert_eq!(p.reference, "ref");
    assert_eq!(p.rule, pivotcal_engine::PairingRule::AtToolTime);
    assert_eq!((p.max_gap_s, p.largest_gap_s), (Some(0.02), 0.015));
    assert_eq!(report.poses_total, 301);
}

fn plain_pose<W: pivotcal_core::Frame>(p: &Pose<Tool, W>) -> pivotcal_testkit::oracle::PlainPose {
    let (r, t) = (p.rotation(), p.translation());
    pivotcal_testkit::oracle::PlainPose {
        r: [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[(i, j)])),
        t: [t.x, t.y, t.z],
    }
}
