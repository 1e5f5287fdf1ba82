//! The typed pose algebra against hand-computed cases.

use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3};
use pivotcal_core::spin::tip_transform;
use pivotcal_core::{Point, Pose, Reference, Remedy, Tool, Tracker, Warning};
use std::f64::consts::FRAC_PI_2;

fn close(a: &Matrix3<f64>, b: &Matrix3<f64>) -> bool {
    (a - b).amax() < 1e-12
}

#[test]
fn stylus_in_reference_by_hand() {
    // Reference: turned 90 deg about tracker z, origin at (10, 0, 0).
    let reference = Pose::<Reference, Tracker>::from_rotation(
        &Rotation3::from_axis_angle(&Vector3::z_axis(), FRAC_PI_2),
        Vector3::new(10.0, 0.0, 0.0),
    )
    .unwrap();
    // Stylus: not rotated, origin at (10, 5, 0) in the tracker.
    let stylus =
        Pose::<Tool, Tracker>::from_rotation(&Rotation3::identity(), Vector3::new(10.0, 5.0, 0.0))
            .unwrap();
    let rel: Pose<Tool, Reference> = reference.inverse() * stylus;
    // By hand: the stylus origin is 5 along tracker y from the reference origin, and the
    // reference's x axis points along tracker y, so it is at (5, 0, 0) in the reference.
    assert!((rel.translation() - Vector3::new(5.0, 0.0, 0.0)).norm() < 1e-12);
    // Its rotation is the reference's undone: -90 deg about z.
    let expect = Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    assert!(close(rel.rotation(), &expect), "{}", rel.rotation());
    // A tool point 1 along tool x is tracker (11, 5, 0) and reference (5, -1, 0).
    let p = Point::<Tool>::new(1.0, 0.0, 0.0);
    assert!((stylus.transform_point(&p).coords - Vector3::new(11.0, 5.0, 0.0)).norm() < 1e-12);
    assert!((rel.transform_point(&p).coords - Vector3::new(5.0, -1.0, 0.0)).norm() < 1e-12);
    // And going back: reference * rel is the stylus again.
    let back: Pose<Tool, Tracker> = reference * rel;
    assert!(close(back.rotation(), stylus.rotation()));
    assert!((back.translation() - stylus.translation()).norm() < 1e-12);
}

#[test]
fn inverse_undoes_and_composition_associates() {
    let a = Pose::<Tool, Reference>::from_rotation(
        &Rotation3::from_euler_angles(0.1, -0.4, 0.9),
        Vector3::new(1.0, -2.0, 3.0),
    )
    .unwrap();
    let b = Pose::<Reference, Tracker>::from_rotation(
        &Rotation3::from_euler_angles(-0.7, 0.2, 0.3),
        Vector3::new(-5.0, 4.0, 0.5),
    )
    .unwrap();
    let id: Pose<Tool, Tool> = a.inverse() * a;
    assert!(close(id.rotation(), &Matrix3::identity()));
    assert!(id.translation().norm() < 1e-12);
    let p = Point::<Tool>::new(0.3, 0.2, -0.1);
    let ab: Pose<Tool, Tracker> = b * a;
    let direct = b.transform_point(&a.transform_point(&p));
    assert!((ab.transform_point(&p).coords - direct.coords).norm() < 1e-12);
    // 4x4 matrices: the composition is the matrix product.
    let m = b.to_matrix4() * a.to_matrix4();
    assert!((m - ab.to_matrix4()).amax() < 1e-12);
}

#[test]
fn a_pose_stored_the_other_way_round_is_undone_by_the_matrix_inverse() {
    // A TrackerToTool transform read as ToolToTracker: `inverted` must give the 4x4
    // matrix inverse (nalgebra's general inverse, not the rotation's transpose).
    let stored = Pose::<Tool, Tracker>::from_rotation(
        &Rotation3::from_euler_angles(0.3, 0.5, -1.1),
        Vector3::new(12.0, -40.0, 250.0),
    )
    .unwrap();
    let expected = stored.to_matrix4().try_inverse().unwrap();
    assert!((stored.inverted().to_matrix4() - expected).amax() < 1e-12);
}

#[test]
fn constructors_validate() {
    // Scaled matrix (mm vs m confusion) and a reflection are refused.
    let mut m = [0.0; 16];
    m[0] = 2.0;
    m[5] = 2.0;
    m[10] = 2.0;
    m[15] = 1.0;
    assert!(Pose::<Tool, Tracker>::from_row_major_4x4(&m).is_err());
    m[0] = -1.0;
    m[5] = 1.0;
    m[10] = 1.0;
    assert!(matches!(
        Pose::<Tool, Tracker>::from_row_major_4x4(&m),
        Err(pivotcal_core::PoseError::Reflection { .. })
    ));
    // A quaternion 2e-3 off unit norm is refused; 5e-4 off is normalised.
    assert!(Pose::<Tool, Tracker>::from_quaternion([0.0; 3], [1.002, 0.0, 0.0, 0.0]).is_err());
    let p = Pose::<Tool, Tracker>::from_quaternion([0.0; 3], [1.0005, 0.0, 0.0, 0.0]).unwrap();
    assert!(close(p.rotation(), &Matrix3::identity()));
    assert!(
        Pose::<Tool, Tracker>::from_quaternion([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]).is_err()
    );
    // 90 deg about x as a quaternion (w, x, y, z) = (cos 45, sin 45, 0, 0).
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let q = Pose::<Tool, Tracker>::from_quaternion([0.0; 3], [h, h, 0.0, 0.0]).unwrap();
    let expect = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0);
    assert!(close(q.rotation(), &expect));
    // Row-major 3x4: translation in the last column.
    let r = Pose::<Tool, Tracker>::from_row_major_3x4(&[
        1.0, 0.0, 0.0, 7.0, 0.0, 1.0, 0.0, 8.0, 0.0, 0.0, 1.0, 9.0,
    ])
    .unwrap();
    assert_eq!(r.translation(), &Vector3::new(7.0, 8.0, 9.0));
}

/// The quaternion conversion against nalgebra's own (an independent implementation),
/// for quaternions slightly off unit norm as files print them.
#[test]
fn quaternion_conversion_matches_nalgebra() {
    let mut x: u64 = 12345;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x % 2_000_001) as f64 / 1_000_000.0 - 1.0
    };
    for _ in 0..2000 {
        let q = nalgebra::Quaternion::new(next(), next(), next(), next());
        if q.norm() < 0.1 {
            continue;
        }
        let unit = q / q.norm() * (1.0 + 5e-4 * next());
        let pose =
            Pose::<Tool, Tracker>::from_quaternion([0.0; 3], [unit.w, unit.i, unit.j, unit.k])
                .unwrap();
        let want = nalgebra::UnitQuaternion::from_quaternion(unit).to_rotation_matrix();
        assert!((pose.rotation() - want.matrix()).amax() < 1e-14, "{unit:?}");
    }
}

/// A repeat is a resent frame: rotation and translation both bit-for-bit equal. A tool
/// held still while the tracker reports a new frame keeps its rotation but not its
/// translation (or the reverse), and one ulp is already a new measurement.
#[test]
fn exact_repeat_needs_both_rotation_and_translation_equal() {
    let r = Rotation3::from_euler_angles(0.1, -0.4, 0.9);
    let t = Vector3::new(1.0, -2.0, 3.0);
    let pose = Pose::<Tool, Tracker>::from_rotation(&r, t).unwrap();
    let same = Pose::<Tool, Tracker>::from_rotation(&r, t).unwrap();
    assert!(pose.is_exact_repeat_of(&same));
    let moved = Pose::<Tool, Tracker>::from_rotation(&r, t + Vector3::new(0.0, 0.5, 0.0)).unwrap();
    assert!(!pose.is_exact_repeat_of(&moved));
    let one_ulp = Vector3::new(f64::from_bits(1f64.to_bits() + 1), -2.0, 3.0);
    let nudged = Pose::<Tool, Tracker>::from_rotation(&r, one_ulp).unwrap();
    assert!(!pose.is_exact_repeat_of(&nudged));
    let turned =
        Pose::<Tool, Tracker>::from_rotation(&Rotation3::from_euler_angles(0.1, -0.4, 0.8), t)
            .unwrap();
    assert!(!pose.is_exact_repeat_of(&turned));
}

/// Each kind of bad pose has its own short summary (the key skipped poses are counted
/// by), so two kinds never share one and none is empty.
#[test]
fn each_pose_error_has_its_own_summary() {
    use pivotcal_core::PoseError;
    let errors = [
        Pose::<Tool, Tracker>::new(Matrix3::identity(), Vector3::new(f64::NAN, 0.0, 0.0))
            .unwrap_err(),
        Pose::<Tool, Tracker>::new(Matrix3::identity() * 1.1, Vector3::zeros()).unwrap_err(),
        Pose::<Tool, Tracker>::new(-Matrix3::identity(), Vector3::zeros()).unwrap_err(),
        Pose::<Tool, Tracker>::from_quaternion([0.0; 3], [2.0, 0.0, 0.0, 0.0]).unwrap_err(),
        Pose::<Tool, Tracker>::from_row_major_4x4(&[
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0,
        ])
        .unwrap_err(),
        Pose::<Tool, Tracker>::from_row_major_3x4(&[1.0; 5]).unwrap_err(),
    ];
    let kinds: Vec<std::mem::Discriminant<PoseError>> =
        errors.iter().map(std::mem::discriminant).collect();
    for i in 0..kinds.len() {
        for j in 0..i {
            assert_ne!(kinds[i], kinds[j], "{:?} and {:?}", errors[i], errors[j]);
        }
    }
    let summaries: Vec<&str> = errors.iter().map(PoseError::summary).collect();
    for (e, s) in errors.iter().zip(&summaries) {
        assert!(!s.trim().is_empty(), "{e:?} has an empty summary");
    }
    for i in 0..summaries.len() {
        for j in 0..i {
            assert_ne!(summaries[i], summaries[j]);
        }
    }
}

/// `Point::distance` is the Euclidean distance: from (1, 2, 3) to (4, 6, 15) the
/// differences are 3, 4 and 12, so 13 by hand.
#[test]
fn point_distance_by_hand() {
    let a = Point::<Tool>::new(1.0, 2.0, 3.0);
    let b = Point::<Tool>::new(4.0, 6.0, 15.0);
    assert_eq!(a.distance(&b), 13.0);
    assert_eq!(b.distance(&a), 13.0);
    assert_eq!(a.distance(&a), 0.0);
}

/// A homogeneous 4x4 matrix is read row by row: 90 deg about z with the translation
/// (7, 8, 9) in the last column, written out by hand, is that rotation and
/// translation; and a matrix whose bottom row is not `0 0 0 1` is refused.
#[test]
fn pose_from_a_4x4_matrix_by_hand() {
    let m = Matrix4::new(
        0.0, -1.0, 0.0, 7.0, //
        1.0, 0.0, 0.0, 8.0, //
        0.0, 0.0, 1.0, 9.0, //
        0.0, 0.0, 0.0, 1.0,
    );
    let p = Pose::<Tool, Tracker>::from_matrix4(&m).unwrap();
    let expect = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    assert_eq!(p.rotation(), &expect);
    assert_eq!(p.translation(), &Vector3::new(7.0, 8.0, 9.0));
    // Tool x maps to tracker y: (1, 0, 0) lands at (7, 9, 9).
    let q = p.transform_point(&Point::<Tool>::new(1.0, 0.0, 0.0));
    assert_eq!(q.coords, Vector3::new(7.0, 9.0, 9.0));
    let mut bad = m;
    bad[(3, 0)] = 0.5;
    assert!(matches!(
        Pose::<Tool, Tracker>::from_matrix4(&bad),
        Err(pivotcal_core::PoseError::BadBottomRow(..))
    ));
}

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
