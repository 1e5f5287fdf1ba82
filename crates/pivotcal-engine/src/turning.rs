//! Which of a file's tools pivot: a tool fixed in the scene (a reference, a phantom, a
//! second stylus lying on the table) keeps one orientation, while the tool being
//! calibrated turns about its tip. Telling them apart lets a front end pick the tool
//! that pivots when the file holds several, and say why.

use crate::{Error, PoseSource};
use nalgebra::{Rotation3, UnitQuaternion, Vector4};

/// A tool turns when its median rotation from its mean orientation exceeds this
/// (degrees). A tracked tool at rest shows its tracker's rotation noise, a tenth of a
/// degree or so on optical and electromagnetic trackers, and a hand holding one still
/// about a degree; pivoting for a calibration tilts it by 10 degrees or more.
pub const TURNS_DEG: f64 = 2.0;

/// How much one tool's orientation changed over a recording.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Turning {
    /// Usable poses.
    pub poses: usize,
    /// The median angle (degrees) between a pose's rotation and the mean orientation.
    /// The median, so that the tracker's occasional wild pose does not make a tool at
    /// rest look as if it moved.
    pub median_deg: f64,
}

impl Turning {
    /// Whether the tool turns enough to be pivoting ([`TURNS_DEG`]), with the 3 poses a
    /// calibration needs at least.
    pub fn turns(&self) -> bool {
        self.poses >= 3 && self.median_deg > TURNS_DEG
    }
}

/// Bins of the angle histogram, over 0 to 180 degrees: medians to 0.01 degree.
const BINS: usize = 18_000;

/// The unit quaternion of a rotation matrix, as 4 numbers.
fn quaternion(r: &nalgebra::Matrix3<f64>) -> Vector4<f64> {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    q.into_inner().coords
}

/// The angle (degrees) between the rotations of two unit quaternions.
fn angle_deg(a: &Vector4<f64>, b: &Vector4<f64>) -> f64 {
    2.0 * a.dot(b).abs().min(1.0).acos().to_degrees()
}

/// Calls `f` with the quaternion of every usable pose, in order.
fn each(source: &dyn PoseSource, mut f: impl FnMut(Vector4<f64>)) -> Result<(), Error> {
    for part in source.parts(1)? {
        for record in part {
            if let Ok(pose) = record?.pose {
                f(quaternion(pose.rotation()));
            }
        }
    }
    Ok(())
}

/// The mean orientation of the poses within `limit` degrees of `center` (all poses
/// without one), and how many there are.
fn mean_within(
    source: &dyn PoseSource,
    center: Option<(&Vector4<f64>, f64)>,
) -> Result<(Option<Vector4<f64>>, usize), Error> {
    let mut first: Option<Vector4<f64>> = center.map(|c| *c.0);
    let mut sum = Vector4::zeros();
    let mut n = 0usize;
    each(source, |q| {
        if center.is_some_and(|(c, limit)| angle_deg(&q, c) > limit) {
            return;
        }
        let f = *first.get_or_insert(q);
        // q and -q are one rotation: add each on the side of the first.
        sum += if q.dot(&f) < 0.0 { -q } else { q };
        n += 1;
    })?;
    let norm = sum.norm();
    Ok(((norm > 0.0).then(|| sum / norm), n))
}

/// The median angle (degrees) of the poses' rotations from `mean`.
fn median_from(source: &dyn PoseSource, mean: &Vector4<f64>, poses: usize) -> Result<f64, Error> {
    let mut histogram = vec![0usize; BINS];
    each(source, |q| {
        let bin = ((angle_deg(&q, mean) / 180.0 * BINS as f64) as usize).min(BINS - 1);
        histogram[bin] += 1;
    })?;
    let half = poses.div_ceil(2);
    let mut seen = 0;
    for (bin, n) in histogram.iter().enumerate() {
        seen += n;
        if seen >= half {
            return Ok((bin as f64 + 0.5) * 180.0 / BINS as f64);
        }
    }
    Ok(180.0)
}

/// Measures how the tool turned, in memory independent of the recording's length. The
/// mean of all poses is pulled aside by wild ones, so the orientation the median is
/// taken from is the mean of the nearer half of the poses to it: a tool at rest whose
/// tracker glitches now and then keeps its small median.
pub fn turning(source: &dyn PoseSource) -> Result<Turning, Error> {
    let (Some(all), poses) = mean_within(source, None)? else {
        return Ok(Turning {
            poses: 0,
            median_deg: 0.0,
        });
    };
    let first = median_from(source, &all, poses)?;
    let (near, _) = mean_within(source, Some((&all, first)))?;
    let median_deg = median_from(source, &near.unwrap_or(all), poses)?;
    Ok(Turning { poses, median_deg })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Poses;
    use pivotcal_core::{Pose, Simulation, Tool, Tracker};

    #[test]
    fn a_pivoting_tool_turns_and_one_at_rest_does_not() {
        let rec = Simulation::default().generate::<Tracker>();
        let t = turning(&Poses::new("pivoting", &rec.poses)).unwrap();
        assert!(t.turns(), "{t:?}");
        assert_eq!(t.poses, rec.poses.len());
        // At rest: one pose, with 0.1 degree of noise about two axes, and every tenth
        // pose far off (a tracker's glitch): still not turning.
        let axis = nalgebra::Vector3::new(0.3, -0.5, 0.8).normalize();
        let base = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), 2.0);
        let rest: Vec<Pose<Tool, Tracker>> = (0..200)
            .map(|i| {
                let wobble = if i % 10 == 0 {
                    40f64.to_radians()
                } else {
                    0.1f64.to_radians() * ((i as f64) * 0.7).sin()
                };
                let r = base * Rotation3::from_euler_angles(wobble, -wobble, 0.0);
                Pose::from_rotation(&r, nalgebra::Vector3::new(1.0, 2.0, -900.0)).unwrap()
            })
            .collect();
        let t = turning(&Poses::new("at rest", &rest)).unwrap();
        assert!(!t.turns() && t.median_deg < 0.3, "{t:?}");
    }
}
