//! Rotations written for the simulator alone: unit quaternions (scalar first), rotation
//! vectors, and the Kabsch fit of a rigid body to measured markers. They are kept apart
//! from the estimators' own rotation code so that a shared mistake cannot hide.

use nalgebra::{Matrix3, Vector3};

/// The rotation matrix of the unit quaternion `[w, x, y, z]` (normalised first).
pub fn quat_to_matrix(q: [f64; 4]) -> Matrix3<f64> {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let (w, x, y, z) = (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
    Matrix3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    )
}

/// The unit quaternion `[w, x, y, z]` of a rotation matrix, with `w >= 0`, so that a
/// file written from it has one sign convention throughout.
pub fn matrix_to_quat(r: &Matrix3<f64>) -> [f64; 4] {
    let tr = r[(0, 0)] + r[(1, 1)] + r[(2, 2)];
    // Take the largest of w, x, y, z from the diagonal: dividing by it stays accurate.
    let q = if tr > r[(0, 0)].max(r[(1, 1)]).max(r[(2, 2)]) {
        let s = 2.0 * (1.0 + tr).sqrt();
        [
            0.25 * s,
            (r[(2, 1)] - r[(1, 2)]) / s,
            (r[(0, 2)] - r[(2, 0)]) / s,
            (r[(1, 0)] - r[(0, 1)]) / s,
        ]
    } else if r[(0, 0)] >= r[(1, 1)] && r[(0, 0)] >= r[(2, 2)] {
        let s = 2.0 * (1.0 + r[(0, 0)] - r[(1, 1)] - r[(2, 2)]).sqrt();
        [
            (r[(2, 1)] - r[(1, 2)]) / s,
            0.25 * s,
            (r[(0, 1)] + r[(1, 0)]) / s,
            (r[(0, 2)] + r[(2, 0)]) / s,
        ]
    } else if r[(1, 1)] >= r[(2, 2)] {
        let s = 2.0 * (1.0 + r[(1, 1)] - r[(0, 0)] - r[(2, 2)]).sqrt();
        [
            (r[(0, 2)] - r[(2, 0)]) / s,
            (r[(0, 1)] + r[(1, 0)]) / s,
            0.25 * s,
            (r[(1, 2)] + r[(2, 1)]) / s,
        ]
    } else {
        let s = 2.0 * (1.0 + r[(2, 2)] - r[(0, 0)] - r[(1, 1)]).sqrt();
        [
            (r[(1, 0)] - r[(0, 1)]) / s,
            (r[(0, 2)] + r[(2, 0)]) / s,
            (r[(1, 2)] + r[(2, 1)]) / s,
            0.25 * s,
        ]
    };
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let sign = if q[0] < 0.0 { -1.0 } else { 1.0 };
    [
        sign * q[0] / n,
        sign * q[1] / n,
        sign * q[2] / n,
        sign * q[3] / n,
    ]
}

/// The rotation by `|v|` radians about `v` (Rodrigues' formula).
pub fn rotation_vector(v: &Vector3<f64>) -> Matrix3<f64> {
    let angle = v.norm();
    if angle < 1e-300 {
        return Matrix3::identity();
    }
    let k = v / angle;
    let kx = Matrix3::new(0.0, -k.z, k.y, k.z, 0.0, -k.x, -k.y, k.x, 0.0);
    Matrix3::identity() + kx * angle.sin() + kx * kx * (1.0 - angle.cos())
}

/// The rotation vector of a rotation matrix (inverse of [`rotation_vector`] for angles
/// below 180 degrees).
pub fn rotation_angle_deg(r: &Matrix3<f64>) -> f64 {
    let c = ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
    c.acos().to_degrees()
}

/// The smallest rotation taking unit vector `a` onto unit vector `b`.
pub fn rotation_between(a: &Vector3<f64>, b: &Vector3<f64>) -> Matrix3<f64> {
    let a = a.normalize();
    let b = b.normalize();
    let axis = a.cross(&b);
    let s = axis.norm();
    let c = a.dot(&b);
    if s < 1e-12 {
        if c > 0.0 {
            return Matrix3::identity();
        }
        // Opposite vectors: half a turn about any axis perpendicular to `a`.
        let helper = if a.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let perp = a.cross(&helper).normalize();
        return rotation_vector(&(perp * std::f64::consts::PI));
    }
    rotation_vector(&(axis / s * s.atan2(c)))
}

/// The rotation whose columns map tool axes (`u` first, then `v` made perpendicular to
/// it) onto tracker axes (`a` first, then `b` made perpendicular to it).
pub fn frame_to_frame(
    u: &Vector3<f64>,
    v: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
) -> Matrix3<f64> {
    let basis = |p: &Vector3<f64>, q: &Vector3<f64>| {
        let e1 = p.normalize();
        let e2 = (q - e1 * e1.dot(q)).normalize();
        let e3 = e1.cross(&e2);
        Matrix3::from_columns(&[e1, e2, e3])
    };
    basis(a, b) * basis(u, v).transpose()
}

/// The rigid motion `(R, t)` that best maps `model` points onto `measured` points in
/// the least-squares sense (Kabsch / Umeyama without scale), with `det R = +1` even when
/// the best orthogonal fit would be a reflection. `None` with fewer than three pairs.
pub fn kabsch(
    model: &[Vector3<f64>],
    measured: &[Vector3<f64>],
) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    if model.len() != measured.len() || model.len() < 3 {
        return None;
    }
    let n = model.len() as f64;
    let cm = model.iter().sum::<Vector3<f64>>() / n;
    let cp = measured.iter().sum::<Vector3<f64>>() / n;
    let mut h = Matrix3::zeros();
    for (m, p) in model.iter().zip(measured) {
        h += (m - cm) * (p - cp).transpose();
    }
    let svd = h.svd(true, true);
    let u = svd.u?;
    let v = svd.v_t?.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let r = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    Some((r, cp - r * cm))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_round_trip() {
        for q in [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.5, -0.5, 0.5, 0.5],
            [0.1, 0.7, -0.3, 0.2],
        ] {
            let r = quat_to_matrix(q);
            assert!((r.determinant() - 1.0).abs() < 1e-12);
            let back = quat_to_matrix(matrix_to_quat(&r));
            assert!((back - r).norm() < 1e-12, "{q:?}");
        }
        // A quarter turn about z takes x to y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let r = quat_to_matrix([h, 0.0, 0.0, h]);
        assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-12);
    }

    #[test]
    fn rotation_vector_and_between() {
        let r = rotation_vector(&Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-12);
        assert!((rotation_angle_deg(&r) - 90.0).abs() < 1e-9);
        let a = Vector3::new(1.0, 2.0, 3.0).normalize();
        for b in [Vector3::new(-1.0, 0.5, 0.2).normalize(), -a, a] {
            let r = rotation_between(&a, &b);
            assert!((r * a - b).norm() < 1e-12);
            assert!((r.determinant() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn kabsch_recovers_an_exact_pose() {
        let r = rotation_vector(&Vector3::new(0.3, -1.2, 2.0));
        let t = Vector3::new(10.0, -20.0, -1500.0);
        let model = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.0, 28.6, 41.0),
            Vector3::new(0.0, 0.0, 88.0),
            Vector3::new(0.0, -44.3, 40.5),
        ];
        let measured: Vec<_> = model.iter().map(|m| r * m + t).collect();
        let (rf, tf) = kabsch(&model, &measured).unwrap();
        assert!((rf - r).norm() < 1e-12);
        assert!((tf - t).norm() < 1e-9);
        // Three points are enough; two are not.
        assert!(kabsch(&model[..3], &measured[..3]).is_some());
        assert!(kabsch(&model[..2], &measured[..2]).is_none());
    }

    #[test]
    fn kabsch_never_returns_a_reflection() {
        // Mirrored measurements: the best orthogonal fit is a reflection.
        let model = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(50.0, 0.0, 0.0),
            Vector3::new(0.0, 60.0, 0.0),
            Vector3::new(0.0, 0.0, 70.0),
        ];
        let measured: Vec<_> = model.iter().map(|m| Vector3::new(-m.x, m.y, m.z)).collect();
        let (r, _) = kabsch(&model, &measured).unwrap();
        assert!((r.determinant() - 1.0).abs() < 1e-12);
    }
}
