//! Tilt and spin: a recording's orientations split into tilting the tool's axis (the
//! cone its directions sweep) and spinning the tool about that axis.
//!
//! The axis is a tool-frame direction, normally the line from the tool's origin to the
//! tip (for a stylus whose markers sit behind its tip, the shaft). Pose `i` points it
//! along `s_i = R_i a` in the tracker frame; `m` is their mean direction. The **tilt**
//! of a pose is the angle between `s_i` and `m`; the **spin** is its rotation about the
//! axis, measured after the tilt is undone by the smallest rotation taking `s_i` back to
//! `m` (the swing-twist split of the pose).
//!
//! Each figure is the angle whose cosine is the mean cosine: the tilt is
//! `acos(mean cos(tilt_i))`, the cone's half-angle when the poses sweep its rim and
//! close to the RMS tilt for poses spread over it (a cone of 30 degrees filled evenly
//! reads 21.1); the spin is `acos(|mean of (cos, sin)(spin_i)|)` (a spin evenly within
//! `+-s` reads `acos(sin s / s)`: 11.5 for 20 degrees, 90 for a spin all the way round).
//! The widest tilt is the largest of the `tilt_i`. Everything is a sum over poses, so
//! parts of a recording merge exactly.

use nalgebra::{Matrix3, Vector3};

/// Below this widest tilt (degrees), with more motion than that overall, a warning says
/// the tool was spun rather than tilted.
pub const WARN_TILT_DEG: f64 = 10.0;

/// Running sums for the tilt and spin of a set of rotations about one tool axis.
#[derive(Clone, Debug, PartialEq)]
pub struct TiltSpin {
    /// The axis, a unit tool-frame vector.
    axis: Vector3<f64>,
    /// A unit tool-frame vector across the axis (spin is measured on it).
    across: Vector3<f64>,
    /// The mean direction of the axis, a unit tracker-frame vector, and two unit
    /// vectors across it.
    mean: Vector3<f64>,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    poses: u64,
    /// Sum of `1 - cos(tilt_i)` (as half the squared chord, exact for small angles).
    sum_versine: f64,
    /// Largest `1 - cos(tilt_i)`.
    max_versine: f64,
    /// Poses whose spin is defined (not tilted a half-turn) and the sums of the unit
    /// vectors of their spin angles.
    spun: u64,
    sum_cos: f64,
    sum_sin: f64,
}

/// The figures of a [`TiltSpin`], degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TiltSpinFigures {
    /// `acos(mean cos(tilt))`: the tilt of the axis from its mean direction.
    pub tilt_deg: f64,
    /// The largest tilt of any pose.
    pub tilt_max_deg: f64,
    /// `acos(|mean (cos, sin)(spin)|)`: the spin about the axis.
    pub spin_deg: f64,
}

fn unit_across(v: &Vector3<f64>) -> Vector3<f64> {
    let helper = if v.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    v.cross(&helper).normalize()
}

impl TiltSpin {
    /// Sums for the tool-frame `axis`, with the mean direction taken from the mean of
    /// the rotation matrices (`mean_rotation * axis`, normalised). `None` when the axis
    /// is zero or the rotations average out to no direction.
    pub fn new(axis: &Vector3<f64>, mean_rotation: &Matrix3<f64>) -> Option<Self> {
        let axis = axis.try_normalize(1e-12)?;
        let mean = (mean_rotation * axis).try_normalize(1e-9)?;
        let e1 = unit_across(&mean);
        let e2 = mean.cross(&e1);
        Some(TiltSpin {
            across: unit_across(&axis),
            axis,
            mean,
            e1,
            e2,
            poses: 0,
            sum_versine: 0.0,
            max_versine: 0.0,
            spun: 0,
            sum_cos: 0.0,
            sum_sin: 0.0,
        })
    }

    /// Adds one pose's rotation (tool to tracker).
    #[inline]
    pub fn add(&mut self, r: &Matrix3<f64>) {
        let s = r * self.axis;
        let chord = s - self.mean;
        let versine = 0.5 * chord.norm_squared();
        self.poses += 1;
        self.sum_versine += versine;
        self.max_versine = self.max_versine.max(versine);
        let c = 1.0 - versine;
        if 1.0 + c < 1e-9 {
            return;
        }
        // The smallest rotation taking s to m, Rodrigues' form with k = s x m:
        // v' = v + k x v + k x (k x v) / (1 + c), applied to the across vector.
        let v = r * self.across;
        let k = s.cross(&self.mean);
        let kv = k.cross(&v);
        let v = v + kv + k.cross(&kv) / (1.0 + c);
        let (x, y) = (v.dot(&self.e1), v.dot(&self.e2));
        let len = (x * x + y * y).sqrt();
        if len > 0.0 {
            self.spun += 1;
            self.sum_cos += x / len;
            self.sum_sin += y / len;
        }
    }

    /// Adds the sums of another part of the same recording (made with the same axis
    /// and mean rotation).
    pub fn merge(&mut self, other: &TiltSpin) {
        self.poses += other.poses;
        self.sum_versine += other.sum_versine;
        self.max_versine = self.max_versine.max(other.max_versine);
        self.spun += other.spun;
        self.sum_cos += other.sum_cos;
        self.sum_sin += other.sum_sin;
    }

    /// Poses added.
    pub fn len(&self) -> u64 {
        self.poses
    }

    /// Whether none was added.
    pub fn is_empty(&self) -> bool {
        self.poses == 0
    }

    /// The figures; `None` before any pose.
    pub fn figures(&self) -> Option<TiltSpinFigures> {
        if self.poses == 0 {
            return None;
        }
        // cos(theta) = 1 - 2 sin^2(theta / 2): theta = 2 asin(sqrt(versine / 2)).
        let angle = |versine: f64| 2.0 * (versine / 2.0).clamp(0.0, 1.0).sqrt().asin();
        let spin = if self.spun > 0 {
            let rho = (self.sum_cos.powi(2) + self.sum_sin.powi(2)).sqrt() / self.spun as f64;
            rho.clamp(-1.0, 1.0).acos()
        } else {
            f64::NAN
        };
        Some(TiltSpinFigures {
            tilt_deg: angle(self.sum_versine / self.poses as f64).to_degrees(),
            tilt_max_deg: angle(self.max_versine).to_degrees(),
            spin_deg: spin.to_degrees(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};

    /// Poses built as the simulation builds them (tilt about a horizontal axis, a fixed
    /// base, spin about the tool axis): the figures are the known angles.
    fn figures_of(tilts: &[(f64, f64)], spins: &[f64]) -> TiltSpinFigures {
        let a = Vector3::new(0.3, -0.2, 1.0).normalize();
        let base = Rotation3::rotation_between(&a, &-Vector3::z()).unwrap();
        let rs: Vec<Matrix3<f64>> = tilts
            .iter()
            .zip(spins)
            .map(|(&(theta, phi), &spin)| {
                let axis = Unit::new_normalize(Vector3::new(phi.cos(), phi.sin(), 0.0));
                let tilt = Rotation3::from_axis_angle(&axis, theta.to_radians());
                let spin = Rotation3::from_axis_angle(&Unit::new_normalize(a), spin.to_radians());
                (tilt * base * spin).into_inner()
            })
            .collect();
        let mean = rs.iter().sum::<Matrix3<f64>>() / rs.len() as f64;
        let mut t = TiltSpin::new(&a, &mean).unwrap();
        for r in &rs[..rs.len() / 2] {
            t.add(r);
        }
        let mut rest = TiltSpin::new(&a, &mean).unwrap();
        for r in &rs[rs.len() / 2..] {
            rest.add(r);
        }
        t.merge(&rest);
        t.figures().unwrap()
    }

    #[test]
    fn a_cone_rim_reads_its_half_angle_and_spin_its_spread() {
        let n = 720;
        let tilts: Vec<(f64, f64)> = (0..n)
            .map(|i| (25.0, i as f64 / n as f64 * std::f64::consts::TAU))
            .collect();
        // Spin evenly within +-20 degrees: acos(sin s / s).
        let spins: Vec<f64> = (0..n)
            .map(|i| -20.0 + 40.0 * (i as f64 + 0.5) / n as f64)
            .collect();
        let f = figures_of(&tilts, &spins);
        assert!((f.tilt_deg - 25.0).abs() < 1e-9, "{f:?}");
        assert!((f.tilt_max_deg - 25.0).abs() < 1e-9, "{f:?}");
        let s = 20f64.to_radians();
        let want = (s.sin() / s).acos().to_degrees();
        assert!((f.spin_deg - want).abs() < 0.01, "{f:?} vs {want}");
    }

    #[test]
    fn pure_spin_has_no_tilt_and_pure_tilt_no_spin() {
        let n = 360;
        let f = figures_of(
            &vec![(0.0, 0.0); n],
            &(0..n).map(|i| i as f64 - 180.0).collect::<Vec<_>>(),
        );
        assert!(f.tilt_deg < 1e-6 && f.tilt_max_deg < 1e-6, "{f:?}");
        assert!((f.spin_deg - 90.0).abs() < 1e-6, "{f:?}");
        let f = figures_of(
            &(0..n)
                .map(|i| (10.0 + 20.0 * (i % 2) as f64, i as f64))
                .collect::<Vec<_>>(),
            &vec![0.0; n],
        );
        // The mean direction is the base one only on average: a fraction of a degree.
        assert!(f.spin_deg < 0.5, "{f:?}");
        assert!((f.tilt_max_deg - 30.0).abs() < 0.5, "{f:?}");
    }
    /// Spin is defined for every tilt short of a half-turn: two poses tilted 120
    /// degrees from the mean direction (a tool turned over), spun +20 and -20 degrees
    /// about their axis, read tilt 120 and spin `acos(cos 20)` = 20 by hand (the swing
    /// about x leaves the twist about the axis as it was).
    #[test]
    fn poses_tilted_past_a_right_angle_keep_their_spin() {
        let a = Vector3::z();
        let mut t = TiltSpin::new(&a, &Matrix3::identity()).unwrap();
        for spin in [20.0f64, -20.0] {
            let r = Rotation3::from_axis_angle(&Vector3::x_axis(), 120f64.to_radians())
                * Rotation3::from_axis_angle(&Vector3::z_axis(), spin.to_radians());
            t.add(r.matrix());
        }
        let f = t.figures().unwrap();
        assert!((f.tilt_deg - 120.0).abs() < 1e-9, "{f:?}");
        assert!((f.tilt_max_deg - 120.0).abs() < 1e-9, "{f:?}");
        assert!((f.spin_deg - 20.0).abs() < 1e-9, "{f:?}");
    }

    /// A tool whose axis is its frame's y axis (the helper direction of the other
    /// cases), spun about it evenly within +-20 degrees and not tilted: tilt 0 and spin
    /// `acos(sin s / s)`, as for any other axis.
    #[test]
    fn an_axis_along_y_reads_its_spin() {
        let a = Vector3::y();
        let n = 720;
        let rs: Vec<Matrix3<f64>> = (0..n)
            .map(|i| {
                let spin = (-20.0 + 40.0 * (i as f64 + 0.5) / n as f64).to_radians();
                Rotation3::from_axis_angle(&Unit::new_normalize(a), spin).into_inner()
            })
            .collect();
        let mean = rs.iter().sum::<Matrix3<f64>>() / n as f64;
        let mut t = TiltSpin::new(&a, &mean).unwrap();
        for r in &rs {
            t.add(r);
        }
        let f = t.figures().unwrap();
        assert!(f.tilt_deg < 1e-6 && f.tilt_max_deg < 1e-6, "{f:?}");
        let s = 20f64.to_radians();
        let want = (s.sin() / s).acos().to_degrees();
        assert!((f.spin_deg - want).abs() < 0.01, "{f:?} vs {want}");
    }

    /// A new accumulator is empty, and one pose makes it not.
    #[test]
    fn one_pose_makes_it_not_empty() {
        let a = Vector3::z();
        let mut t = TiltSpin::new(&a, &Matrix3::identity()).unwrap();
        assert!(t.is_empty());
        t.add(&Matrix3::identity());
        assert!(!t.is_empty());
        assert_eq!(t.len(), 1);
    }
}
