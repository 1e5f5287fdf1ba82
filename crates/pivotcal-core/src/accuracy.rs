//! The tracker's stated accuracy, carried to the tip and the pivot: the error that no
//! single recording can show.
//!
//! A tracker's error depends smoothly on where in its volume the markers are (field
//! distortion, residual lens and registration error). Within one pivot recording the
//! tool sweeps a small cap of that volume, so the error changes little from pose to
//! pose, and whatever of it looks like a different tip or pivot is absorbed into the
//! answer: the residuals never see it, and repeat recordings disagree by more than
//! their ellipsoids. Tracker makers state the size of this error as an RMS over the
//! volume (for example 0.25 mm for an optical tracker).
//!
//! Model: near the pivot the error field is `d(x) = a + B (x - pivot)`, with `a` of the
//! stated RMS (3D) and a gradient `B` whose entries have standard deviation
//! `accuracy / L`, where `L` is the distance over which the field changes by its own
//! size ([`TrackerKind::length`]). The constant `a` moves the
//! pivot and nothing else. Of the gradient, the rigid fit of each pose takes the
//! antisymmetric part as a rotation of the whole tool, which moves the tip point not at
//! all; the symmetric part `S` moves the tool's origin, on a lever of `-R_i tip` from
//! the tip, by `-S R_i tip`, an error that turns with the tool and so reaches the tip.
//! The least-squares answer's error is linear in `S`, so its covariance is the sum over
//! the six entries of `S` of their variances times the outer products of their effects.
//!
//! It needs two sums over the poses of the solve, `sum R_i tip` and the 27 numbers
//! `sum R_i[j][a] (R_i tip)[l]`: O(1) memory, one pass.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// What kind of tracker made the poses: it sets how fast the tracker's systematic
/// error changes across the volume as the model sees it.
///
/// An electromagnetic sensor reports its own pose, so of the field's gradient only the
/// symmetric part reaches the tip. An optical tracker fits each pose to markers that the
/// field displaces one by one, and a stretch of a marker array that is not round turns
/// the fitted pose as well, so the same field moves the tip about twice as much.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TrackerKind {
    /// Markers seen by cameras, the pose fitted per frame (NDI Polaris, OptiTrack,
    /// Vicon, Atracsys).
    #[default]
    Optical,
    /// A sensor in a generated field reporting its own pose (NDI Aurora, Polhemus).
    Electromagnetic,
}

impl TrackerKind {
    /// Every kind, in the order of the help.
    pub const ALL: [TrackerKind; 2] = [TrackerKind::Optical, TrackerKind::Electromagnetic];

    /// The name on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            TrackerKind::Optical => "optical",
            TrackerKind::Electromagnetic => "electromagnetic",
        }
    }

    /// The distance over which the kind's systematic error changes by its own size
    /// (mm): the scale of the gradient the model takes. Both are measured on the
    /// independent tracker simulator's smooth distortion fields (components of 300 to
    /// 1500 mm wavelength, whose own gradient scale is about 320 mm), where with them
    /// the 95% ellipsoid holds the truth 95% of the time when the field's RMS is given
    /// (docs/accuracy.md). Optical tools' fitted rotations make theirs the shorter;
    /// the electromagnetic one is below the field's own scale because over a sweep the
    /// field is not linear.
    pub fn length(self) -> f64 {
        match self {
            TrackerKind::Optical => 120.0,
            TrackerKind::Electromagnetic => 240.0,
        }
    }
}

impl std::fmt::Display for TrackerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for TrackerKind {
    type Err = String;

    /// `optical`, `electromagnetic` or its short form `em`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "optical" => Ok(TrackerKind::Optical),
            "electromagnetic" | "em" => Ok(TrackerKind::Electromagnetic),
            _ => Err(format!(
                "unknown tracker kind {s:?}: expected optical or electromagnetic (em)"
            )),
        }
    }
}

/// A tracker's stated accuracy: the RMS of its systematic error over its volume (3D,
/// input units, as tracker makers state it) and the kind of tracker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accuracy {
    /// The stated RMS accuracy (3D, input units).
    pub rms: f64,
    /// The kind of tracker.
    pub kind: TrackerKind,
}

impl Accuracy {
    /// An optical tracker's accuracy of `rms`.
    pub fn optical(rms: f64) -> Self {
        Accuracy {
            rms,
            kind: TrackerKind::Optical,
        }
    }

    /// The standard deviation of each diagonal entry of the field's gradient.
    pub fn gradient_sd(&self) -> f64 {
        self.rms / self.kind.length()
    }

    /// The variance of each component of the field's constant part.
    pub fn constant_variance(&self) -> f64 {
        self.rms * self.rms / 3.0
    }
}

/// The sums over the poses of a solve that carry the tracker's accuracy to the answer.
#[derive(Clone, Debug)]
pub struct AccuracySums {
    tip: Vector3<f64>,
    v: Vector3<f64>,
    /// `t[a][j][l] = sum R[j][a] v[l]`, flattened `a * 9 + j * 3 + l`.
    t: [f64; 27],
    n: u64,
}

impl AccuracySums {
    /// Starts the sums for the final tip.
    pub fn new(tip: Vector3<f64>) -> Self {
        AccuracySums {
            tip,
            v: Vector3::zeros(),
            t: [0.0; 27],
            n: 0,
        }
    }

    /// Adds a pose of the solve.
    #[inline]
    pub fn add(&mut self, r: &Matrix3<f64>) {
        let v = r * self.tip;
        self.v += v;
        for a in 0..3 {
            for j in 0..3 {
                let rja = r[(j, a)];
                for l in 0..3 {
                    self.t[a * 9 + j * 3 + l] += rja * v[l];
                }
            }
        }
        self.n += 1;
    }

    /// Combines the sums over two parts of one solve.
    pub fn merge(&mut self, other: &Self) {
        self.v += other.v;
        for (a, b) in self.t.iter_mut().zip(&other.t) {
            *a += b;
        }
        self.n += other.n;
    }

    /// Poses added.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// Whether no pose was added.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// `sum R_i tip`.
    pub(crate) fn sum_v(&self) -> Vector3<f64> {
        self.v
    }

    /// `sum R_i^T e_j (R_i tip)[l]`: the effect, summed over the poses, of a unit entry
    /// `(j, l)` of the field's gradient on the tool's origin, seen in the tool frame.
    pub(crate) fn column(&self, j: usize, l: usize) -> Vector3<f64> {
        Vector3::new(
            self.t[j * 3 + l],
            self.t[9 + j * 3 + l],
            self.t[18 + j * 3 + l],
        )
    }

    /// The covariance of `[pivot; tip]` that a tracker of RMS accuracy `accuracy` (3D,
    /// input units) adds to a solve with inverse normal matrix `p`.
    pub fn covariance(&self, accuracy: Accuracy, p: &Matrix6<f64>) -> Matrix6<f64> {
        let sd = accuracy.gradient_sd();
        let mut cov = Matrix6::zeros();
        for j in 0..3 {
            for l in j..3 {
                // The effect on sum J_i^T delta_i of a unit S entry (j, l), with
                // delta_i = -S v_i: [S sum v; -sum R^T S v].
                let (sv, rtsv, var) = if j == l {
                    let mut sv = Vector3::zeros();
                    sv[j] = self.v[l];
                    (sv, self.column(j, l), sd * sd)
                } else {
                    let mut sv = Vector3::zeros();
                    sv[j] = self.v[l];
                    sv[l] = self.v[j];
                    (sv, self.column(j, l) + self.column(l, j), sd * sd / 2.0)
                };
                let u = Vector6::new(sv.x, sv.y, sv.z, -rtsv.x, -rtsv.y, -rtsv.z);
                let dx = p * u;
                cov += dx * dx.transpose() * var;
            }
        }
        // The constant part moves the pivot alone.
        let a = accuracy.constant_variance();
        for k in 0..3 {
            cov[(k, k)] += a;
        }
        cov
    }
}

/// The accuracy term for poses in memory (rotations of the solve's poses).
pub fn accuracy_covariance(
    rotations: impl IntoIterator<Item = Matrix3<f64>>,
    tip: Vector3<f64>,
    accuracy: Accuracy,
    p: &Matrix6<f64>,
) -> Matrix6<f64> {
    let mut sums = AccuracySums::new(tip);
    for r in rotations {
        sums.add(&r);
    }
    sums.covariance(accuracy, p)
}

/// The accuracy covariance of `[pivot; tip]` of a typical pivot recording of the tip
/// `tip`: the shaft tilted up to 30 degrees evenly about its mean direction and spun 30
/// degrees each way. It stands in for a stored calibration whose own recording is not
/// at hand. The model's gradient is as likely in any direction, so the tracker frame's
/// orientation does not matter.
pub fn typical_covariance(tip: Vector3<f64>, accuracy: Accuracy) -> Option<Matrix6<f64>> {
    use nalgebra::{Rotation3, Unit};
    let u = Unit::try_new(tip, 1e-12)?;
    let e1 = Unit::new_normalize(u.cross(&if u.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    }));
    let e2 = Unit::new_normalize(u.cross(&e1));
    let mut rotations = Vec::new();
    for k in 0..24 {
        let az = std::f64::consts::TAU * k as f64 / 24.0;
        for tilt_deg in [7.5f64, 15.0, 22.5, 30.0] {
            for spin_deg in [-30.0f64, 0.0, 30.0] {
                let axis =
                    Unit::new_normalize(e1.into_inner() * az.cos() + e2.into_inner() * az.sin());
                let r = Rotation3::from_axis_angle(&axis, tilt_deg.to_radians())
                    * Rotation3::from_axis_angle(&u, spin_deg.to_radians());
                rotations.push(*r.matrix());
            }
        }
    }
    let p = normal_matrix(&rotations).try_inverse()?;
    Some(accuracy_covariance(rotations, tip, accuracy, &p))
}

/// `sum J_i^T J_i` of the one-step solve over `rotations` (`J_i = [-I | R_i]`).
fn normal_matrix(rotations: &[Matrix3<f64>]) -> Matrix6<f64> {
    let mut normal = Matrix6::zeros();
    for r in rotations {
        let mut m = Matrix6::identity();
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-r));
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-r.transpose()));
        normal += m;
    }
    normal
}

/// The tip's covariance from the tracker's accuracy alone, for a solve over
/// `rotations`: what no number of poses with that motion takes away (more poses of the
/// same motion leave it as it is). `None` when the motion does not determine the tip.
pub fn tip_covariance(
    rotations: &[Matrix3<f64>],
    tip: Vector3<f64>,
    accuracy: Accuracy,
) -> Option<Matrix3<f64>> {
    let p = normal_matrix(rotations).try_inverse()?;
    let c = accuracy_covariance(rotations.iter().copied(), tip, accuracy, &p);
    Some(c.fixed_view::<3, 3>(3, 3).into_owned())
}

/// The largest semi-axis of the 95% ellipsoid of a tip covariance `c`, with the
/// covariance known (chi-square, 3 degrees of freedom): the floor a 95% radius cannot
/// go below when `c` is a part that more poses do not shrink.
pub fn radius95(c: &Matrix3<f64>) -> f64 {
    let l = nalgebra::SymmetricEigen::new((c + c.transpose()) * 0.5)
        .eigenvalues
        .max();
    (crate::noise::CHI2_3_95 * l.max(0.0)).sqrt()
}
