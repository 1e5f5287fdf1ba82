//! How much a tool turned, against hand-made rotations: a tool swung by a known angle
//! either way about its rest has that median angle, a tenth of wild poses do not move
//! it, rows without a pose are not counted, and a source with no usable pose has none.

use nalgebra::{Rotation3, Unit, Vector3};
use pivotcal_core::{Pose, SkipReason, Tool, Tracker};
use pivotcal_engine::{turning, Poses, TURNS_DEG};

fn pose(axis: &Vector3<f64>, deg: f64) -> Pose<Tool, Tracker> {
    pose_about(Rotation3::from_euler_angles(0.3, -0.2, 1.1), axis, deg)
}

fn pose_about(base: Rotation3<f64>, axis: &Vector3<f64>, deg: f64) -> Pose<Tool, Tracker> {
    let r = base * Rotation3::from_axis_angle(&Unit::new_normalize(*axis), deg.to_radians());
    Pose::from_rotation(&r, Vector3::new(10.0, -20.0, -800.0)).unwrap()
}

/// Swung `a` degrees either way about one axis: the mean is the rest, the median
/// angle `a` (to the histogram's 0.01 degree), and it turns when `a` exceeds 2 degrees.
#[test]
fn the_median_angle_is_the_swing() {
    let axis = Vector3::new(0.2, 0.9, -0.3);
    let other = Vector3::new(1.0, 0.0, 0.4);
    for a in [0.5, 5.0, 25.0] {
        let mut poses = Poses::empty("swing", "poses in memory");
        for i in 0..300 {
            let deg = if i % 2 == 0 { a } else { -a };
            if i % 10 == 5 {
                // A wild pose, and a row without one.
                poses.push(None, Ok(pose(&other, 120.0)), None);
                poses.push(None, Err(SkipReason::Missing { tool: None }), None);
            }
            poses.push(None, Ok(pose(&axis, deg)), None);
        }
        let t = turning(&poses).unwrap();
        assert_eq!(t.poses, 330, "{a}");
        assert!((t.median_deg - a).abs() < 0.02, "{a}: {t:?}");
        assert_eq!(t.turns(), a > TURNS_DEG, "{a}");
    }
}

/// Swung either way about a half turn whose axis lies between two tracker axes: the two
/// sides' quaternions come out with opposite signs (`q` and `-q` are one rotation; which
/// one a matrix gives depends on its largest component), and the median is still the
/// swing.
#[test]
fn a_swing_about_a_half_turn_is_measured_the_same() {
    let axis = Unit::new_normalize(Vector3::new(1.0, -1.0, 0.0));
    let half = Rotation3::from_axis_angle(&axis, std::f64::consts::PI);
    let quaternion = |p: &Pose<Tool, Tracker>| {
        nalgebra::UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            *p.rotation(),
        ))
    };
    for a in [3.0, 10.0] {
        let swing: Vec<_> = (0..200)
            .map(|i| pose_about(half, &Vector3::z(), if i % 2 == 0 { a } else { -a }))
            .collect();
        // The case this is about: the two sides' quaternions on opposite sides.
        let (q0, q1) = (quaternion(&swing[0]), quaternion(&swing[1]));
        assert!(q0.coords.dot(&q1.coords) < 0.0, "{q0:?} {q1:?}");
        let t = turning(&Poses::new("half turn", &swing)).unwrap();
        assert!((t.median_deg - a).abs() < 0.02, "{a}: {t:?}");
    }
}

/// No usable pose: nothing turned, and nothing to calibrate.
#[test]
fn no_usable_pose_has_no_turning() {
    let mut poses = Poses::empty("none", "poses in memory");
    for _ in 0..5 {
        poses.push(None, Err(SkipReason::Empty { tool: None }), None);
    }
    let t = turning(&poses).unwrap();
    assert_eq!((t.poses, t.median_deg), (0, 0.0));
    assert!(!t.turns());
    let t = turning(&Poses::empty("empty", "nothing")).unwrap();
    assert_eq!((t.poses, t.median_deg), (0, 0.0));
}
