//! The electromagnetic tracker and the textbook isotropic model. An EM sensor reports
//! its own position and orientation: noise is per coordinate and per axis, and the
//! field distortion moves the position by `d(x)` and turns the orientation by half the
//! field's curl there, so position and orientation errors are systematic together.

use crate::field::Field;
use crate::rot::rotation_vector;
use nalgebra::{Matrix3, Vector3};
use rand::Rng;

fn normal3<R: Rng>(rng: &mut R, sd: f64) -> Vector3<f64> {
    Vector3::new(
        sd * crate::field::normal(rng),
        sd * crate::field::normal(rng),
        sd * crate::field::normal(rng),
    )
}

/// An EM sensor's report of pose `(r, t)`: position noise `position_sd` mm per
/// coordinate, orientation noise `orientation_sd_deg` per axis (a rotation vector with
/// independent normal components, applied in the tracker frame).
pub(crate) fn em<R: Rng>(
    rng: &mut R,
    (r, t): (&Matrix3<f64>, &Vector3<f64>),
    position_sd: f64,
    orientation_sd_deg: f64,
    field: Option<&Field>,
) -> (Matrix3<f64>, Vector3<f64>) {
    let (dist_t, dist_r) = match field {
        Some(f) => (f.at(t), rotation_vector(&f.rotation_at(t))),
        None => (Vector3::zeros(), Matrix3::identity()),
    };
    let noise_t = normal3(rng, position_sd);
    let noise_r = rotation_vector(&normal3(rng, orientation_sd_deg.to_radians()));
    (noise_r * dist_r * r, t + dist_t + noise_t)
}

/// The textbook model: independent isotropic noise on the translation (`trans_sd` mm
/// per coordinate) and on the rotation (`rot_sd_deg` per axis). Distortion, when asked
/// for, acts on the pose as on an EM sensor.
pub(crate) fn isotropic<R: Rng>(
    rng: &mut R,
    pose: (&Matrix3<f64>, &Vector3<f64>),
    trans_sd: f64,
    rot_sd_deg: f64,
    field: Option<&Field>,
) -> (Matrix3<f64>, Vector3<f64>) {
    em(rng, pose, trans_sd, rot_sd_deg, field)
}
