//! Where the tool has tilted and where to tilt it next, in the tracker's own words.
//!
//! A hand pivoting a tool about its tip moves the top of the tool over a cap of the
//! sphere around the mean shaft direction. [`TiltMap`] is that cap seen from above the
//! tool, in Lambert's azimuthal equal-area projection (equal areas of directions cover
//! equal areas of the map, so a sparse region on the map is a sparse region of
//! tilts). [`Guidance`] names the tilt that adds most to what the poses so far tell
//! least: the tilt direction, among eight on the map, that most raises the smallest
//! eigenvalue of the rotation sums `S_RR` (the least-squares tip covariance is
//! `sigma^2 S_RR^-1`, so this shrinks the largest axis of the tip's ellipsoid most).
//!
//! # Words
//!
//! The words are the tracker frame's axes ([`Side`]): right is `+x`, up is `+y`,
//! towards the tracker is `+z`. For a camera that looks down its `-z` axis at a
//! working volume in front of it (NDI Polaris and the simulator of this workspace),
//! right and up are the camera's own, and towards is towards the camera.

use nalgebra::{Matrix3, Rotation3, SymmetricEigen, Unit, Vector3};
use std::fmt;

/// A direction named by the tracker frame's axes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// `+x`.
    Right,
    /// `-x`.
    Left,
    /// `+y`.
    Up,
    /// `-y`.
    Down,
    /// `+z`: towards the tracker (a camera looking down its `-z`).
    Towards,
    /// `-z`: away from the tracker.
    Away,
}

impl Side {
    /// The unit axis in the tracker frame.
    pub fn axis(self) -> Vector3<f64> {
        match self {
            Side::Right => Vector3::x(),
            Side::Left => -Vector3::x(),
            Side::Up => Vector3::y(),
            Side::Down => -Vector3::y(),
            Side::Towards => Vector3::z(),
            Side::Away => -Vector3::z(),
        }
    }

    /// The other way along the same axis.
    pub fn opposite(self) -> Side {
        match self {
            Side::Right => Side::Left,
            Side::Left => Side::Right,
            Side::Up => Side::Down,
            Side::Down => Side::Up,
            Side::Towards => Side::Away,
            Side::Away => Side::Towards,
        }
    }

    /// The word, as a hand follows it.
    pub fn word(self) -> &'static str {
        match self {
            Side::Right => "right",
            Side::Left => "left",
            Side::Up => "up",
            Side::Down => "down",
            Side::Towards => "towards the tracker",
            Side::Away => "away from the tracker",
        }
    }

    /// The axis with its sign, for the word's reader to check against the tracker.
    pub fn axis_name(self) -> &'static str {
        match self {
            Side::Right => "+x",
            Side::Left => "-x",
            Side::Up => "+y",
            Side::Down => "-y",
            Side::Towards => "+z",
            Side::Away => "-z",
        }
    }
}

/// The tilt directions of the poses so far, projected onto a disc.
#[derive(Clone, Debug, PartialEq)]
pub struct TiltMap {
    /// The mean shaft direction (from the tip towards the tool) in the working frame:
    /// the map's centre.
    pub mean_direction: Vector3<f64>,
    /// The side the map's `+x` (to the right on the map) points to.
    pub horizontal: Side,
    /// The side the map's `+y` (up on the map) points to.
    pub vertical: Side,
    /// The tilt from the mean at the disc's edge (degrees).
    pub edge_deg: f64,
    /// Every pose's tilt direction on the disc (radius 1 at `edge_deg`; tilts beyond
    /// it are left out).
    pub points: Vec<[f64; 2]>,
    /// The largest tilt from the mean (degrees).
    pub max_tilt_deg: f64,
}

/// Where to tilt the tool next.
#[derive(Clone, Debug, PartialEq)]
pub struct Guidance {
    /// One side, or two for a diagonal (the horizontal one first).
    pub sides: Vec<Side>,
    /// The tilt asked for on the map (the map's coordinates).
    pub target: [f64; 2],
    /// How far to tilt from the mean direction (degrees).
    pub tilt_deg: f64,
}

impl fmt::Display for Guidance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let words: Vec<&str> = self.sides.iter().map(|s| s.word()).collect();
        let axes: Vec<&str> = self.sides.iter().map(|s| s.axis_name()).collect();
        write!(
            f,
            "tilt the top {} ({}) to about {:.0} deg",
            words.join(" and "),
            axes.join(" "),
            self.tilt_deg
        )
    }
}

/// The plane of the map: the mean direction and two unit directions perpendicular to
/// it, each along one tracker axis as nearly as it can be.
struct Plane {
    m: Vector3<f64>,
    h: Vector3<f64>,
    v: Vector3<f64>,
    horizontal: Side,
    vertical: Side,
}

impl Plane {
    /// The tracker axis closest to the mean direction is the one the user looks along;
    /// the other two span the map.
    fn new(m: Vector3<f64>) -> Plane {
        let a = m.abs();
        let (horizontal, vertical) = if a.z >= a.x && a.z >= a.y {
            (Side::Right, Side::Up)
        } else if a.y >= a.x {
            (Side::Right, Side::Towards)
        } else {
            (Side::Towards, Side::Up)
        };
        let h = (horizontal.axis() - m * m.dot(&horizontal.axis())).normalize();
        let v0 = vertical.axis() - m * m.dot(&vertical.axis());
        let v = (v0 - h * h.dot(&v0)).normalize();
        Plane {
            m,
            h,
            v,
            horizontal,
            vertical,
        }
    }

    /// A tilt direction on the map: its angle from the mean (radians) and its unit
    /// direction on the map.
    fn polar(&self, s: &Vector3<f64>) -> (f64, [f64; 2]) {
        let theta = s.dot(&self.m).clamp(-1.0, 1.0).acos();
        let (x, y) = (s.dot(&self.h), s.dot(&self.v));
        let r = x.hypot(y);
        if r < 1e-12 {
            (theta, [0.0, 0.0])
        } else {
            (theta, [x / r, y / r])
        }
    }
}

/// The shaft's direction in the tool frame, from the tip towards the tool's origin.
fn shaft_in_tool(tip: &Vector3<f64>) -> Option<Vector3<f64>> {
    (tip.norm() > 1e-9).then(|| -tip.normalize())
}

/// Lambert's equal-area radius of a tilt `theta` on a disc whose edge is `edge`.
fn lambert(theta: f64, edge: f64) -> f64 {
    (theta / 2.0).sin() / (edge / 2.0).sin()
}

/// The map of the tilt directions of `rotations` (tool to working frame) for a tool
/// whose tip is `tip` (tool frame); `None` for a tip at the tool's origin.
pub fn tilt_map(rotations: &[Matrix3<f64>], tip: &Vector3<f64>) -> Option<TiltMap> {
    let u = shaft_in_tool(tip)?;
    let shafts: Vec<Vector3<f64>> = rotations.iter().map(|r| r * u).collect();
    let sum: Vector3<f64> = shafts.iter().sum();
    if sum.norm() < 1e-9 {
        return None;
    }
    let plane = Plane::new(sum.normalize());
    let polar: Vec<(f64, [f64; 2])> = shafts.iter().map(|s| plane.polar(s)).collect();
    let max_tilt = polar.iter().map(|p| p.0).fold(0.0, f64::max).to_degrees();
    // The disc shows the cap the hand covers, in steps of 15 deg, up to the hemisphere.
    let edge_deg = ((max_tilt * 1.2 / 15.0).ceil() * 15.0).clamp(30.0, 90.0);
    let edge = edge_deg.to_radians();
    let points = polar
        .iter()
        .filter(|(t, _)| *t <= edge)
        .map(|(t, d)| {
            let r = lambert(*t, edge);
            [d[0] * r, d[1] * r]
        })
        .collect();
    Some(TiltMap {
        mean_direction: plane.m,
        horizontal: plane.horizontal,
        vertical: plane.vertical,
        edge_deg,
        points,
        max_tilt_deg: max_tilt,
    })
}

/// The sides of a map direction at `k` eighths of a turn from the map's `+x`.
fn sides_of(k: usize, plane: &Plane) -> Vec<Side> {
    let (h, v) = (plane.horizontal, plane.vertical);
    match k % 8 {
        0 => vec![h],
        1 => vec![h, v],
        2 => vec![v],
        3 => vec![h.opposite(), v],
        4 => vec![h.opposite()],
        5 => vec![h.opposite(), v.opposite()],
        6 => vec![v.opposite()],
        _ => vec![h, v.opposite()],
    }
}

/// The rotation closest to `m` (the polar factor of its SVD).
fn nearest_rotation(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        let mut u = u;
        u.column_mut(2).neg_mut();
        r = u * vt;
    }
    Some(r)
}

/// The tilt to ask for next, from the rotation sums of the poses so far (`s_rr`, their
/// mean rotation matrix `mean`, `n` poses) and the map.
///
/// Each of the eight directions of the map is tried at the tilt the hand reaches
/// (`tilt_deg`): the one whose poses (a tenth of the run more of them) raise the
/// smallest eigenvalue of `S_RR` most wins.
pub fn guidance(
    s_rr: &Matrix3<f64>,
    mean: &Matrix3<f64>,
    n: u64,
    map: &TiltMap,
    tilt_deg: f64,
) -> Option<Guidance> {
    let plane = Plane::new(map.mean_direction);
    let rest = nearest_rotation(mean)?;
    let weight = (n as f64 / 10.0).max(5.0);
    let theta = tilt_deg.to_radians();
    let score = |k: usize| {
        let phi = k as f64 * std::f64::consts::FRAC_PI_4;
        let d = plane.h * phi.cos() + plane.v * phi.sin();
        let axis = Unit::new_normalize(plane.m.cross(&d));
        let q = Rotation3::from_axis_angle(&axis, theta);
        let diff = q.matrix() * rest - mean;
        let s = s_rr + diff.transpose() * diff * weight;
        SymmetricEigen::new((s + s.transpose()) * 0.5)
            .eigenvalues
            .min()
    };
    let best = (0..8).max_by(|&a, &b| score(a).total_cmp(&score(b)))?;
    let phi = best as f64 * std::f64::consts::FRAC_PI_4;
    let r = lambert(theta, map.edge_deg.to_radians());
    Some(Guidance {
        sides: sides_of(best, &plane),
        target: [phi.cos() * r, phi.sin() * r],
        tilt_deg,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shaft_along_z_maps_right_and_up() {
        let p = Plane::new(Vector3::z());
        assert_eq!((p.horizontal, p.vertical), (Side::Right, Side::Up));
        let (t, d) = p.polar(&Vector3::new(0.5, 0.0, 1.0).normalize());
        assert!((t.to_degrees() - 26.565).abs() < 1e-3);
        assert!((d[0] - 1.0).abs() < 1e-12 && d[1].abs() < 1e-12);
    }

    #[test]
    fn an_upright_shaft_maps_right_and_towards() {
        let p = Plane::new(Vector3::new(0.1, 0.9, 0.3).normalize());
        assert_eq!((p.horizontal, p.vertical), (Side::Right, Side::Towards));
    }

    #[test]
    fn lambert_is_equal_area() {
        // The cap of half the edge's solid angle fills half the disc's area.
        let edge = 60f64.to_radians();
        let half_area = ((1.0 + edge.cos()) / 2.0).acos();
        assert!((lambert(half_area, edge).powi(2) - 0.5).abs() < 1e-12);
    }
}
