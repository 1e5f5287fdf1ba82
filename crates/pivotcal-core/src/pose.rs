//! Rigid poses between typed frames, with validating constructors.
//!
//! A `Pose<Tool, Tracker>` is what a tracker reports: `p_tracker = R * p_tool + t`
//! (docs/conventions.md, EQ-1 of the HiBall report, PLUS's `StylusToTracker`).
//!
//! The rotation is stored exactly as read (after validation), not re-orthonormalised:
//! published one-step results are computed from the matrices as files hold them, and we
//! must reproduce them to the last digit. Quaternions are normalised (their norm must be
//! within [`QUATERNION_NORM_TOLERANCE`] of 1) and converted exactly.

use crate::frame::Frame;
use crate::point::Point;
use nalgebra::{Matrix3, Matrix4, Rotation3, UnitQuaternion, Vector3};
use std::marker::PhantomData;
use std::ops::Mul;

/// Largest accepted `max |R^T R - I|` (element-wise) for a rotation read as a matrix.
///
/// Loose on purpose: real files print matrices with four significant digits
/// (`1.149e-001`), which leaves deviations of a few 1e-4; a scaled or sheared matrix
/// deviates by far more.
pub const ORTHONORMALITY_TOLERANCE: f64 = 1e-2;

/// Largest accepted `| |q| - 1 |` for a quaternion (docs/conventions.md).
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Why a set of numbers is not a valid pose.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// A number is NaN or infinite.
    #[error("a pose value is not a finite number ({0})")]
    NonFinite(f64),
    /// The rotation part is not orthonormal within the tolerance.
    #[error("the rotation matrix is not orthonormal: max |R^T R - I| = {deviation:.3e} (tolerance {ORTHONORMALITY_TOLERANCE:.0e}); is the matrix scaled, transposed with its translation, or not a rotation?")]
    NotOrthonormal {
        /// The measured `max |R^T R - I|`.
        deviation: f64,
    },
    /// The rotation part is a reflection (determinant -1).
    #[error("the rotation matrix has determinant {det:.4} (a reflection, not a rotation)")]
    Reflection {
        /// The determinant found.
        det: f64,
    },
    /// The quaternion's norm is too far from 1.
    #[error("quaternion norm is {norm:.6}, more than {QUATERNION_NORM_TOLERANCE:.0e} from 1 (are the columns in the right order, or is a column missing?)")]
    QuaternionNorm {
        /// The norm found.
        norm: f64,
    },
    /// The bottom row of a 4x4 homogeneous matrix is not `0 0 0 1`.
    #[error("the bottom row of the 4x4 matrix is [{0}, {1}, {2}, {3}], not [0, 0, 0, 1]")]
    BadBottomRow(f64, f64, f64, f64),
    /// A slice of the wrong length was given.
    #[error("expected {expected} numbers for a pose, found {found}")]
    WrongLength {
        /// Numbers expected.
        expected: usize,
        /// Numbers given.
        found: usize,
    },
}

/// A rigid transform mapping points of frame `From` into frame `To`:
/// `p_To = R * p_From + t`.
///
/// ```
/// use pivotcal_core::{Pose, Point, Tool, Tracker};
/// let pose = Pose::<Tool, Tracker>::from_quaternion([1.0, 2.0, 3.0], [1.0, 0.0, 0.0, 0.0]).unwrap();
/// let p: Point<Tracker> = pose.transform_point(&Point::<Tool>::new(0.0, 0.0, 10.0));
/// assert_eq!(p.to_array(), [1.0, 2.0, 13.0]);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose<From: Frame, To: Frame> {
    rotation: Matrix3<f64>,
    translation: Vector3<f64>,
    frames: PhantomData<fn(From) -> To>,
}

impl PoseError {
    /// What is wrong in a few words, without the numbers (for counting skipped poses by
    /// reason).
    pub fn summary(&self) -> &'static str {
        match self {
            PoseError::NonFinite(_) => "not a finite number",
            PoseError::NotOrthonormal { .. } => "rotation not orthonormal",
            PoseError::Reflection { .. } => "rotation is a reflection",
            PoseError::QuaternionNorm { .. } => "quaternion norm not 1",
            PoseError::BadBottomRow(..) => "bottom row not 0 0 0 1",
            PoseError::WrongLength { .. } => "wrong number of values",
        }
    }
}

/// How far the bottom row of a homogeneous matrix may be from `0 0 0 1`.
const BOTTOM_ROW_TOLERANCE: f64 = 1e-6;

fn check_finite(values: impl IntoIterator<Item = f64>) -> Result<(), PoseError> {
    for v in values {
        if !v.is_finite() {
            return Err(PoseError::NonFinite(v));
        }
    }
    Ok(())
}

/// The whole validation of [`Pose::new`] in a few dozen flops, without saying why a
/// pose fails: the six distinct entries of `R^T R - I` within the tolerance, `det R > 0`
/// and a finite translation. A NaN or infinite entry fails a comparison, so it needs no
/// test of its own.
#[inline(always)]
fn is_valid(r: &Matrix3<f64>, t: &Vector3<f64>) -> bool {
    let c0 = r.column(0);
    let c1 = r.column(1);
    let c2 = r.column(2);
    let tol = ORTHONORMALITY_TOLERANCE;
    let near = |x: f64, target: f64| (x - target).abs() <= tol;
    near(c0.dot(&c0), 1.0)
        && near(c1.dot(&c1), 1.0)
        && near(c2.dot(&c2), 1.0)
        && near(c0.dot(&c1), 0.0)
        && near(c0.dot(&c2), 0.0)
        && near(c1.dot(&c2), 0.0)
        && c0.dot(&c1.cross(&c2)) > 0.0
        && t.x.is_finite()
        && t.y.is_finite()
        && t.z.is_finite()
}

impl<From: Frame, To: Frame> Pose<From, To> {
    /// A pose from a rotation matrix and a translation, validated: every number finite,
    /// `R` orthonormal within [`ORTHONORMALITY_TOLERANCE`] and with determinant +1.
    /// The matrix is kept as given.
    #[inline]
    pub fn new(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Result<Self, PoseError> {
        if is_valid(&rotation, &translation) {
            return Ok(Self::new_unchecked(rotation, translation));
        }
        // Say what is wrong (the check above only says whether something is).
        check_finite(rotation.iter().copied().chain(translation.iter().copied()))?;
        let deviation = (rotation.transpose() * rotation - Matrix3::identity()).amax();
        if deviation > ORTHONORMALITY_TOLERANCE {
            return Err(PoseError::NotOrthonormal { deviation });
        }
        let det = rotation.determinant();
        if det <= 0.0 {
            return Err(PoseError::Reflection { det });
        }
        Ok(Self::new_unchecked(rotation, translation))
    }

    /// A pose from the exact bits of a pose that [`Pose::new`] (or another constructor)
    /// accepted, read back from a binary copy the caller wrote itself, such as the
    /// spool between a calibration's two passes, and guarded against corruption there
    /// (a checksum): the rotation check is not repeated, which cost more than reading
    /// the copy. Anything else must go through [`Pose::new`].
    #[inline]
    pub fn from_checked_bits(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Self {
        Self::new_unchecked(rotation, translation)
    }

    /// A pose from parts known to be valid (a rotation built by this crate).
    pub(crate) fn new_unchecked(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Self {
        Pose {
            rotation,
            translation,
            frames: PhantomData,
        }
    }

    /// A pose from an exact rotation and a translation (no validation needed beyond
    /// finiteness of the translation).
    pub fn from_rotation(
        rotation: &Rotation3<f64>,
        translation: Vector3<f64>,
    ) -> Result<Self, PoseError> {
        check_finite(translation.iter().copied())?;
        check_finite(rotation.matrix().iter().copied())?;
        Ok(Self::new_unchecked(*rotation.matrix(), translation))
    }

    /// A pose from a translation `[x, y, z]` and a quaternion `[w, x, y, z]` (scalar
    /// first). The quaternion's norm must be within [`QUATERNION_NORM_TOLERANCE`] of 1;
    /// it is then normalised. The order is fixed here: readers map named columns to it.
    pub fn from_quaternion(translation: [f64; 3], wxyz: [f64; 4]) -> Result<Self, PoseError> {
        check_finite(translation.iter().copied().chain(wxyz.iter().copied()))?;
        let [w, x, y, z] = wxyz;
        let n2 = w * w + x * x + y * y + z * z;
        let norm = n2.sqrt();
        if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            return Err(PoseError::QuaternionNorm { norm });
        }
        // The rotation of q / |q|, without normalising first: with s = 2 / |q|^2 the
        // usual formula is exact for any non-zero q (one division instead of two
        // square roots and a scaling; this runs once per pose read).
        let s = 2.0 / n2;
        let (xs, ys, zs) = (x * s, y * s, z * s);
        let (wx, wy, wz) = (w * xs, w * ys, w * zs);
        let (xx, xy, xz) = (x * xs, x * ys, x * zs);
        let (yy, yz, zz) = (y * ys, y * zs, z * zs);
        let rotation = Matrix3::new(
            1.0 - (yy + zz),
            xy - wz,
            xz + wy,
            xy + wz,
            1.0 - (xx + zz),
            yz - wx,
            xz - wy,
            yz + wx,
            1.0 - (xx + yy),
        );
        Ok(Self::new_unchecked(rotation, Vector3::from(translation)))
    }

    /// A pose from 12 numbers: a 3x4 matrix `[R | t]` in row-major order.
    pub fn from_row_major_3x4(m: &[f64]) -> Result<Self, PoseError> {
        if m.len() != 12 {
            return Err(PoseError::WrongLength {
                expected: 12,
                found: m.len(),
            });
        }
        let rotation = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
        Self::new(rotation, Vector3::new(m[3], m[7], m[11]))
    }

    /// A pose from 16 numbers: a homogeneous 4x4 matrix in row-major order, whose
    /// bottom row must be `0 0 0 1` (within 1e-6).
    pub fn from_row_major_4x4(m: &[f64]) -> Result<Self, PoseError> {
        // The ordinary case in one test (the in-memory fast path checks a million of
        // these), the checks one by one out of line: a NaN fails every
        // comparison, so [`Self::row_major_4x4_checked`], which says what is wrong, is
        // needed only when this fails.
        if let Ok(m) = <&[f64; 16]>::try_from(m) {
            let rotation = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
            let translation = Vector3::new(m[3], m[7], m[11]);
            let tol = BOTTOM_ROW_TOLERANCE;
            let bottom_ok = (m[12].abs() <= tol)
                & (m[13].abs() <= tol)
                & (m[14].abs() <= tol)
                & ((m[15] - 1.0).abs() <= tol);
            if bottom_ok && is_valid(&rotation, &translation) {
                return Ok(Self::new_unchecked(rotation, translation));
            }
        }
        Self::row_major_4x4_checked(m)
    }

    /// [`Self::from_row_major_4x4`] check by check, for the error that names the first
    /// problem.
    #[cold]
    #[inline(never)]
    fn row_major_4x4_checked(m: &[f64]) -> Result<Self, PoseError> {
        if m.len() != 16 {
            return Err(PoseError::WrongLength {
                expected: 16,
                found: m.len(),
            });
        }
        check_finite(m.iter().copied())?;
        let bottom = [m[12], m[13], m[14], m[15]];
        let tol = BOTTOM_ROW_TOLERANCE;
        if bottom[0].abs() > tol
            || bottom[1].abs() > tol
            || bottom[2].abs() > tol
            || (bottom[3] - 1.0).abs() > tol
        {
            return Err(PoseError::BadBottomRow(
                bottom[0], bottom[1], bottom[2], bottom[3],
            ));
        }
        Self::from_row_major_3x4(&m[..12])
    }

    /// A pose from a homogeneous 4x4 matrix.
    pub fn from_matrix4(m: &Matrix4<f64>) -> Result<Self, PoseError> {
        let mut row_major = [0.0; 16];
        for r in 0..4 {
            for c in 0..4 {
                row_major[4 * r + c] = m[(r, c)];
            }
        }
        Self::from_row_major_4x4(&row_major)
    }

    /// The identity transform.
    pub fn identity() -> Self {
        Self::new_unchecked(Matrix3::identity(), Vector3::zeros())
    }

    /// The rotation matrix `R`, as given.
    pub fn rotation(&self) -> &Matrix3<f64> {
        &self.rotation
    }

    /// The translation `t`: the `From` frame's origin in `To` coordinates.
    pub fn translation(&self) -> &Vector3<f64> {
        &self.translation
    }

    /// The rotation as a unit quaternion (of the nearest exact rotation).
    pub fn quaternion(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_matrix_eps(&self.rotation, 1e-12, 100, UnitQuaternion::identity())
    }

    /// The homogeneous 4x4 matrix, row-major.
    pub fn to_row_major_4x4(&self) -> [f64; 16] {
        let r = &self.rotation;
        let t = &self.translation;
        [
            r[(0, 0)],
            r[(0, 1)],
            r[(0, 2)],
            t.x, //
            r[(1, 0)],
            r[(1, 1)],
            r[(1, 2)],
            t.y, //
            r[(2, 0)],
            r[(2, 1)],
            r[(2, 2)],
            t.z, //
            0.0,
            0.0,
            0.0,
            1.0,
        ]
    }

    /// The homogeneous 4x4 matrix.
    pub fn to_matrix4(&self) -> Matrix4<f64> {
        Matrix4::from_row_slice(&self.to_row_major_4x4())
    }

    /// Maps a point of frame `From` into frame `To`.
    pub fn transform_point(&self, p: &Point<From>) -> Point<To> {
        Point::from_vector(self.rotation * p.coords + self.translation)
    }

    /// The inverse transform, `To -> From`. Uses `R^T`, exact for a rotation and within
    /// the validation tolerance for a matrix as read.
    pub fn inverse(&self) -> Pose<To, From> {
        let rt = self.rotation.transpose();
        Pose::new_unchecked(rt, -(rt * self.translation))
    }

    /// The inverse transform with the frames as labelled: what a pose stored the other
    /// way round (a `TrackerToTool` transform read as `ToolToTracker`) means once the
    /// mistake is undone. `R^T`, `-R^T t`, like [`Pose::inverse`].
    pub fn inverted(&self) -> Self {
        let rt = self.rotation.transpose();
        Pose::new_unchecked(rt, -(rt * self.translation))
    }

    /// True when rotation and translation are bit-for-bit equal (a tracker resending
    /// its last frame).
    pub fn is_exact_repeat_of(&self, other: &Self) -> bool {
        self.rotation == other.rotation && self.translation == other.translation
    }
}

/// Composition: `(B -> C) * (A -> B) = (A -> C)`. Frames that do not chain do not
/// compile, so `inverse(ReferenceToTracker) * StylusToTracker` is the only way to get
/// `StylusToReference` from those two:
///
/// ```
/// use pivotcal_core::{Pose, Reference, Tool, Tracker};
/// let stylus = Pose::<Tool, Tracker>::identity();
/// let reference = Pose::<Reference, Tracker>::identity();
/// let in_reference: Pose<Tool, Reference> = reference.inverse() * stylus;
/// ```
///
/// while the classic mistakes do not compile:
///
/// ```compile_fail
/// use pivotcal_core::{Pose, Reference, Tool, Tracker};
/// let stylus = Pose::<Tool, Tracker>::identity();
/// let reference = Pose::<Reference, Tracker>::identity();
/// let wrong = reference * stylus; // frames do not chain
/// ```
///
/// ```compile_fail
/// use pivotcal_core::{Pose, Reference, Tool, Tracker};
/// let stylus = Pose::<Tool, Tracker>::identity();
/// let reference = Pose::<Reference, Tracker>::identity();
/// let wrong: Pose<Tool, Reference> = stylus.inverse() * reference.inverse(); // Tracker -> Tool, not Tool -> Reference
/// ```
impl<A: Frame, B: Frame, C: Frame> Mul<Pose<A, B>> for Pose<B, C> {
    type Output = Pose<A, C>;
    fn mul(self, rhs: Pose<A, B>) -> Pose<A, C> {
        Pose::new_unchecked(
            self.rotation * rhs.rotation,
            self.rotation * rhs.translation + self.translation,
        )
    }
}

impl<A: Frame, B: Frame, C: Frame> Mul<&Pose<A, B>> for &Pose<B, C> {
    type Output = Pose<A, C>;
    fn mul(self, rhs: &Pose<A, B>) -> Pose<A, C> {
        *self * *rhs
    }
}

#[cfg(test)]
mod validation_tests {
    use super::*;
    use crate::frame::{Tool, Tracker};
    use proptest::prelude::*;

    /// The validation spelled out: every number finite, `max |R^T R - I|` within the
    /// tolerance, `det R > 0` (nalgebra's own product and determinant).
    fn reference_check(r: &Matrix3<f64>, t: &Vector3<f64>) -> bool {
        r.iter().chain(t.iter()).all(|v| v.is_finite())
            && (r.transpose() * r - Matrix3::identity()).amax() <= ORTHONORMALITY_TOLERANCE
            && r.determinant() > 0.0
    }

    proptest! {
        #[test]
        fn fast_check_agrees_with_the_definition(
            axis in prop::array::uniform3(-1.0f64..1.0),
            angle in -3.2f64..3.2,
            scale in prop::sample::select(vec![1.0, 1.0, 1.0 + 4e-3, 1.0 + 2e-2, 0.9, -1.0]),
            shear in prop::sample::select(vec![0.0, 0.0, 3e-3, 2e-2]),
            poison in prop::sample::select(vec![None, Some(f64::NAN), Some(f64::INFINITY)]),
            at in 0usize..12,
        ) {
            let a = Vector3::from(axis);
            let rot = if a.norm() > 1e-6 {
                *Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(a), angle).matrix()
            } else {
                Matrix3::identity()
            };
            let mut r = rot * scale;
            r[(0, 1)] += shear;
            let mut t = Vector3::new(1.0, -2.0, 3.0);
            if let Some(v) = poison {
                if at < 9 { r[(at % 3, at / 3)] = v } else { t[at - 9] = v }
            }
            let fast = Pose::<Tool, Tracker>::new(r, t).is_ok();
            prop_assert_eq!(fast, reference_check(&r, &t), "r {} t {}", r, t);
        }
    }
}
