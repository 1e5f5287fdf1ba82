//! The catalogue scenarios have the structure their documentation promises.

use nalgebra::{Matrix3, Vector3};
use pivotcal_trackersim::rot::rotation_angle_deg;
use pivotcal_trackersim::{interleaved_tools, Recording, Scenario, Sensor};

fn noiseless(mut s: Scenario) -> Scenario {
    s.sensor = s.sensor.noiseless();
    s
}

fn fraction_none(rec: &Recording) -> f64 {
    rec.divot_of_pose.iter().filter(|d| d.is_none()).count() as f64 / rec.divot_of_pose.len() as f64
}

/// The tip in the frame of the pivots: the tracker's, or the reference's at the pose's
/// time (the latest reference frame).
fn tip_in_pivot_frame(rec: &Recording, i: usize) -> Option<Vector3<f64>> {
    let p = rec.tool[i]?;
    let x = p.apply(&rec.tip);
    match &rec.reference {
        None => Some(x),
        Some(_) => {
            let r = rec.reference_at(p.time)?;
            Some(r.r.transpose() * (x - r.t))
        }
    }
}

fn worst_divot_error(rec: &Recording) -> f64 {
    (0..rec.tool.len())
        .filter_map(|i| {
            Some((tip_in_pivot_frame(rec, i)? - rec.pivots[rec.divot_of_pose[i]?]).norm())
        })
        .fold(0.0, f64::max)
}

fn rotations(rec: &Recording) -> Vec<Matrix3<f64>> {
    rec.tool.iter().map(|p| p.unwrap().r).collect()
}

/// Frames whose orientation equals the previous frame's (held still; noiseless only).
fn still_frames(rec: &Recording) -> usize {
    rotations(rec)
        .windows(2)
        .filter(|w| (w[1] - w[0]).norm() < 1e-12)
        .count()
}

#[test]
fn several_divots_are_visited_in_turn_with_transits() {
    for k in [2, 3, 4] {
        let s = Scenario::several_divots(k);
        let rec = noiseless(s).generate();
        assert_eq!(rec.pivots.len(), k);
        let visits: Vec<usize> = rec.divot_of_pose.iter().flatten().copied().collect();
        assert!(
            visits.windows(2).all(|w| w[1] == w[0] || w[1] == w[0] + 1),
            "in turn"
        );
        assert_eq!(visits.first(), Some(&0));
        assert_eq!(visits.last(), Some(&(k - 1)));
        let transit = fraction_none(&rec);
        assert!((transit - 0.2).abs() < 0.02, "{k}: {transit}");
        assert!(worst_divot_error(&rec) < 1e-9);
        // Transit poses really are away from every divot (beyond the first frames).
        let far = (0..rec.tool.len())
            .filter(|&i| rec.divot_of_pose[i].is_none())
            .filter(|&i| {
                let x = tip_in_pivot_frame(&rec, i).unwrap();
                rec.pivots.iter().all(|p| (x - p).norm() > 2.0)
            })
            .count();
        let none = rec.divot_of_pose.iter().filter(|d| d.is_none()).count();
        assert!(far as f64 > 0.8 * none as f64, "{far} of {none}");
        // Five still frames at both ends of each visit.
        assert!(still_frames(&rec) >= k * 2 * 4, "{}", still_frames(&rec));
    }
    assert_eq!(Scenario::four_landmarks().divots.len(), 4);
}

#[test]
fn moved_divot_jumps_5_mm_half_way() {
    let rec = noiseless(Scenario::moved_divot()).generate();
    assert_eq!(rec.pivots.len(), 2);
    assert!(((rec.pivots[1] - rec.pivots[0]).norm() - 5.0).abs() < 1e-9);
    assert!(rec.reference.is_none());
    let n = rec.tool.len();
    assert!(rec.divot_of_pose[..n / 2].iter().all(|d| *d == Some(0)));
    assert!(rec.divot_of_pose[n / 2..].iter().all(|d| *d == Some(1)));
    assert!(worst_divot_error(&rec) < 1e-9);
}

#[test]
fn interleaved_tools_alternate_frame_by_frame() {
    let il = interleaved_tools(4);
    let rec = &il.recording;
    assert_eq!(rec.tool.len(), 500);
    assert_eq!(rec.pivots.len(), 2);
    assert!((il.tips[0] - il.tips[1]).norm() > 10.0);
    assert!((rec.pivots[0] - rec.pivots[1]).norm() > 50.0);
    let times: Vec<f64> = rec.tool.iter().map(|p| p.unwrap().time).collect();
    assert!(times.windows(2).all(|w| w[1] > w[0]), "time order");
    for (i, p) in rec.tool.iter().enumerate() {
        let k = il.tool_of_pose[i];
        assert_eq!(k, i % 2);
        assert_eq!(rec.divot_of_pose[i], Some(k));
        let p = p.unwrap();
        // Its own tip meets its own pivot within the noise; the other tool's does not.
        assert!((p.apply(&il.tips[k]) - rec.pivots[k]).norm() < 4.0);
        assert!((p.apply(&il.tips[1 - k]) - rec.pivots[1 - k]).norm() > 10.0);
    }
}

#[test]
fn no_pivot_has_no_fixed_point() {
    let rec = noiseless(Scenario::no_pivot()).generate();
    assert!(rec.pivots.is_empty());
    assert!(rec.divot_of_pose.iter().all(Option::is_none));
    let tips: Vec<Vector3<f64>> = rec
        .tool
        .iter()
        .map(|p| p.unwrap().apply(&rec.tip))
        .collect();
    let spread = tips
        .iter()
        .map(|x| (x - tips[0]).norm())
        .fold(0.0, f64::max);
    assert!(spread > 20.0 && spread <= 80.0 + 1e-9, "{spread}");
}

#[test]
fn phantom_registration_is_like_a_plus_recording() {
    let s = Scenario::phantom_registration();
    let rec = noiseless(s.clone()).generate();
    assert_eq!(rec.tool.len(), 1000);
    assert_eq!(rec.pivots.len(), 8);
    let transit = fraction_none(&rec);
    assert!((0.2..=0.3).contains(&transit), "{transit}");
    // Not coplanar: the landmarks span 3D (smallest principal extent of several mm).
    let c = rec.pivots.iter().sum::<Vector3<f64>>() / 8.0;
    let mut m = Matrix3::zeros();
    for p in &rec.pivots {
        m += (p - c) * (p - c).transpose();
    }
    let ev = m.symmetric_eigenvalues();
    assert!((ev.min() / 8.0).sqrt() > 5.0, "{ev:?}");
    let face_a = rec.pivots[..4].iter().sum::<Vector3<f64>>() / 4.0;
    let face_b = rec.pivots[4..].iter().sum::<Vector3<f64>>() / 4.0;
    let apart = (face_b - face_a).norm();
    assert!((120.0..=160.0).contains(&apart), "{apart}");
    // The pivots are in the reference frame, and every divot pose meets its pivot.
    let refs = rec.reference.as_ref().expect("a reference");
    assert_eq!(refs.len(), 1000);
    assert!(
        worst_divot_error(&rec) < 1e-9,
        "{}",
        worst_divot_error(&rec)
    );
    // The reference drifts 100 mm (plus its jitter) and jitters 1-2 mm.
    let t0 = s.reference_truth(0.0).unwrap().1;
    let t1 = s.reference_truth(49.95).unwrap().1;
    let travel = (t1 - t0).norm();
    assert!((travel - 100.0).abs() < 8.0, "{travel}");
    // Every landmark is held still at both ends of its visit (10 frames each).
    assert!(still_frames(&rec) >= 8 * 2 * 9, "{}", still_frames(&rec));
    // Each visit sweeps: its orientations span at least 20 degrees.
    let r = rotations(&rec);
    for k in 0..8 {
        let idx: Vec<usize> = (0..1000)
            .filter(|&i| rec.divot_of_pose[i] == Some(k))
            .collect();
        let span = idx
            .iter()
            .map(|&i| rotation_angle_deg(&(r[i] * r[idx[0]].transpose())))
            .fold(0.0, f64::max);
        assert!(span > 20.0, "landmark {k}: {span}");
    }
    // In the tracker frame, the divot moves: a tracker-frame pivot cannot fit.
    let first = rec.tool[10].unwrap().apply(&rec.tip);
    let idx0: Vec<usize> = (0..1000)
        .filter(|&i| rec.divot_of_pose[i] == Some(0))
        .collect();
    let last = rec.tool[*idx0.last().unwrap()].unwrap().apply(&rec.tip);
    assert!((last - first).norm() > 0.5);
}

#[test]
fn slipping_tip_leaves_the_divot_in_40_percent() {
    let rec = noiseless(Scenario::slipping_tip()).generate();
    let slipped = fraction_none(&rec);
    assert!((slipped - 0.4).abs() < 0.01, "{slipped}");
    for i in 0..rec.tool.len() {
        if rec.divot_of_pose[i].is_none() {
            let d = (rec.tool[i].unwrap().apply(&rec.tip) - rec.pivots[0]).norm();
            assert!((2.0 - 1e-9..=20.0 + 1e-9).contains(&d), "{d}");
        }
    }
    assert!(worst_divot_error(&rec) < 1e-9);
}

#[test]
fn single_axis_turns_about_one_axis() {
    let rec = noiseless(Scenario::single_axis()).generate();
    let r = rotations(&rec);
    let axis_of = |m: &Matrix3<f64>| {
        Vector3::new(
            m[(2, 1)] - m[(1, 2)],
            m[(0, 2)] - m[(2, 0)],
            m[(1, 0)] - m[(0, 1)],
        )
    };
    let mut axes = Vec::new();
    for m in &r {
        let rel = m * r[0].transpose();
        let a = axis_of(&rel);
        if a.norm() > 1e-3 {
            axes.push(a.normalize());
        }
    }
    assert!(axes.len() > 100);
    assert!(axes.iter().all(|a| a.dot(&axes[0]).abs() > 1.0 - 1e-9));
}

#[test]
fn resting_tip_is_still_most_of_the_time() {
    let rec = noiseless(Scenario::resting_tip()).generate();
    let still = still_frames(&rec) as f64 / rec.tool.len() as f64;
    assert!(still > 0.75, "{still}");
    assert!(rec.divot_of_pose.iter().all(|d| *d == Some(0)));
}

#[test]
fn lagging_reference_runs_at_its_own_rate_and_late() {
    let s = Scenario::lagging_reference();
    let rec = noiseless(s.clone()).generate();
    let refs = rec.reference.as_ref().unwrap();
    let duration: f64 = 499.0 / 40.0;
    assert_eq!(refs.len(), (duration * 30.0).floor() as usize + 1);
    for p in refs.iter().flatten() {
        let (r, t) = s.reference_truth(p.time - 0.05).unwrap();
        assert!((p.r - r).norm() < 1e-9 && (p.t - t).norm() < 1e-9);
    }
    // Paired by time, the late reference leaves the tip off its pivot by the motion
    // of 50 ms.
    assert!(worst_divot_error(&rec) > 1e-3);
}

#[test]
fn float32_rounds_translations_and_rotations() {
    let s = Scenario {
        float32: true,
        ..Scenario::default()
    };
    let rec = s.generate();
    for p in rec.tool.iter().flatten() {
        assert!(p.t.iter().all(|&x| x == x as f32 as f64));
        assert!(p.r.iter().all(|&x| x == x as f32 as f64));
    }
    let rec = Scenario::default().generate();
    let unrounded = rec
        .tool
        .iter()
        .flatten()
        .filter(|p| p.t.iter().any(|&x| x != x as f32 as f64))
        .count();
    assert!(unrounded > 490);
}

#[test]
fn em_sensor_is_noisy_and_distorted() {
    let s = Scenario::em_sensor();
    let rec = s.generate();
    assert_eq!(rec.distortion_rms, 1.5);
    let Sensor::Em { position_sd, .. } = s.sensor else {
        panic!("an EM sensor")
    };
    assert!((0.5..=1.0).contains(&position_sd));
    let worst = (0..rec.tool.len())
        .map(|i| (rec.tool[i].unwrap().apply(&rec.tip) - rec.pivots[0]).norm())
        .fold(0.0, f64::max);
    assert!(worst > 1.0, "{worst}");
}

#[test]
fn lost_markers_lose_the_frame_below_three() {
    let mut s = Scenario {
        poses: 4000,
        ..Scenario::default()
    };
    if let Sensor::Optical {
        missing_marker_prob,
        ..
    } = &mut s.sensor
    {
        *missing_marker_prob = 0.3;
    }
    let rec = s.generate();
    let lost = rec.tool.iter().filter(|p| p.is_none()).count() as f64 / 4000.0;
    // Four markers: lost when two or more are missing.
    let want = 1.0 - 0.7f64.powi(4) - 4.0 * 0.3 * 0.7f64.powi(3);
    assert!((lost - want).abs() < 0.025, "{lost} vs {want}");
}

#[test]
fn still_tools_stay_still() {
    let s = Scenario::default();
    let tool = pivotcal_trackersim::tools::reference_frame();
    let pose = (Matrix3::identity(), Vector3::new(100.0, 0.0, -1600.0));
    let poses = s.still_tool(&tool, pose, 1);
    assert_eq!(poses.len(), s.poses);
    let worst = poses
        .iter()
        .flatten()
        .map(|p| (p.t - pose.1).norm())
        .fold(0.0, f64::max);
    assert!(worst > 0.0 && worst < 3.0, "{worst}");
}
