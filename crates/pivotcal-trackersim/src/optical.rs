//! The optical tracker: each marker is seen with noise that is small across the image
//! (lateral, camera x and y) and larger along the line of sight (depth, camera z),
//! displaced by the field distortion, sometimes not seen at all; the tracker then fits
//! the tool's marker geometry to what it saw. Tip error therefore comes out
//! anisotropic and correlated between position and orientation, as on a real camera.

use crate::field::Field;
use crate::rot::kabsch;
use nalgebra::{Matrix3, Vector3};
use rand::Rng;

/// The markers of a tool at pose `(r, t)` as the camera measures them: `None` for a
/// marker not seen.
pub(crate) fn observe<R: Rng>(
    rng: &mut R,
    markers: &[Vector3<f64>],
    (r, t): (&Matrix3<f64>, &Vector3<f64>),
    lateral_sd: f64,
    depth_sd: f64,
    missing_marker_prob: f64,
    field: Option<&Field>,
) -> Vec<Option<Vector3<f64>>> {
    markers
        .iter()
        .map(|m| {
            let truth = r * m + t;
            let noise = Vector3::new(
                lateral_sd * crate::field::normal(rng),
                lateral_sd * crate::field::normal(rng),
                depth_sd * crate::field::normal(rng),
            );
            // Draw the visibility after the noise so that the noise stream does not
            // depend on the missing probability.
            let seen = missing_marker_prob <= 0.0 || !rng.random_bool(missing_marker_prob.min(1.0));
            let distortion = field.map_or(Vector3::zeros(), |f| f.at(&truth));
            seen.then_some(truth + distortion + noise)
        })
        .collect()
}

/// The pose the tracker reports: the Kabsch fit of the seen markers, or `None` when
/// fewer than three were seen.
pub(crate) fn fit(
    markers: &[Vector3<f64>],
    seen: &[Option<Vector3<f64>>],
) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let (model, measured): (Vec<_>, Vec<_>) = markers
        .iter()
        .zip(seen)
        .filter_map(|(m, s)| s.map(|s| (*m, s)))
        .unzip();
    kabsch(&model, &measured)
}
