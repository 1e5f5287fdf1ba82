//! The streaming least-squares estimator: one pass, O(1) memory, mergeable.
//!
//! Eliminating the pivot from `R_i tip + t_i = pivot` leaves the 3x3 normal system
//!
//! ```text
//! S_RR tip = -S_Rt,   S_RR = sum (R_i - Rbar)^T (R_i - Rbar),
//!                     S_Rt = sum (R_i - Rbar)^T (t_i - tbar),
//! pivot = Rbar tip + tbar,
//! ```
//!
//! which is exactly the one-step least-squares solution (`S_RR` is the Schur
//! complement of the pivot block of `A^T A`). The sums are accumulated with centred,
//! Welford-style updates, so large tracker coordinates (a pivot a metre from the
//! camera) do not cancel digits the way raw sums `sum R^T R - n Rbar^T Rbar` would.
//! Two accumulators combine exactly (Chan et al.'s pairwise update), which serves
//! parallel parsing and live calibration.

use crate::frame::{Frame, Tool};
use crate::pose::Pose;
use nalgebra::{Matrix3, Vector3};
use std::marker::PhantomData;

/// Centred sums of a recording, in frame `W` (the frame the pivot is fixed in).
#[derive(Clone, Debug, PartialEq)]
pub struct Accumulator<W: Frame> {
    n: u64,
    mean_r: Matrix3<f64>,
    mean_t: Vector3<f64>,
    s_rr: Matrix3<f64>,
    s_rt: Vector3<f64>,
    s_tt: f64,
    frame: PhantomData<W>,
}

impl<W: Frame> Default for Accumulator<W> {
    fn default() -> Self {
        Self::new()
    }
}

impl<W: Frame> Accumulator<W> {
    /// An empty accumulator.
    pub fn new() -> Self {
        Accumulator {
            n: 0,
            mean_r: Matrix3::zeros(),
            mean_t: Vector3::zeros(),
            s_rr: Matrix3::zeros(),
            s_rt: Vector3::zeros(),
            s_tt: 0.0,
            frame: PhantomData,
        }
    }

    /// Adds one pose (Welford update).
    #[inline]
    pub fn add(&mut self, pose: &Pose<Tool, W>) {
        self.add_parts(pose.rotation(), pose.translation());
    }

    #[inline]
    fn add_parts(&mut self, r: &Matrix3<f64>, t: &Vector3<f64>) {
        self.n += 1;
        let inv_n = 1.0 / self.n as f64;
        let d_r = r - self.mean_r;
        let d_t = t - self.mean_t;
        self.mean_r += d_r * inv_n;
        self.mean_t += d_t * inv_n;
        let e_r = r - self.mean_r;
        let e_t = t - self.mean_t;
        self.s_rr += d_r.transpose() * e_r;
        self.s_rt += d_r.transpose() * e_t;
        self.s_tt += d_t.dot(&e_t);
    }

    /// Combines another accumulator into this one; the result equals accumulating both
    /// recordings in sequence (up to rounding).
    pub fn merge(&mut self, other: &Self) {
        if other.n == 0 {
            return;
        }
        if self.n == 0 {
            *self = other.clone();
            return;
        }
        let na = self.n as f64;
        let nb = other.n as f64;
        let n = na + nb;
        let d_r = other.mean_r - self.mean_r;
        let d_t = other.mean_t - self.mean_t;
        let w = na * nb / n;
        self.s_rr += other.s_rr + d_r.transpose() * d_r * w;
        self.s_rt += other.s_rt + d_r.transpose() * d_t * w;
        self.s_tt += other.s_tt + d_t.norm_squared() * w;
        self.mean_r += d_r * (nb / n);
        self.mean_t += d_t * (nb / n);
        self.n += other.n;
    }

    /// Number of poses accumulated.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// True when no pose was added.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// `Rbar`, the mean rotation matrix (not itself a rotation).
    pub fn mean_rotation(&self) -> &Matrix3<f64> {
        &self.mean_r
    }

    /// `tbar`, the mean translation.
    pub fn mean_translation(&self) -> &Vector3<f64> {
        &self.mean_t
    }

    /// `S_RR = sum (R_i - Rbar)^T (R_i - Rbar)`, symmetrised. Unitless; divided by `n`
    /// it is the covariance of the rotations, which measures the motion.
    pub fn s_rr(&self) -> Matrix3<f64> {
        (self.s_rr + self.s_rr.transpose()) * 0.5
    }

    /// `S_Rt = sum (R_i - Rbar)^T (t_i - tbar)`.
    pub fn s_rt(&self) -> &Vector3<f64> {
        &self.s_rt
    }

    /// `S_tt = sum |t_i - tbar|^2`.
    pub fn s_tt(&self) -> f64 {
        self.s_tt
    }
}
