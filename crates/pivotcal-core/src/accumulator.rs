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

    /// Adds a batch's sums (see [`Batch`]) and empties it.
    pub fn flush(&mut self, batch: &mut Batch<W>) {
        if batch.n > 0 {
            self.merge(&batch.centred());
        }
        batch.n = 0;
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

/// The poses most recently added to a [`Batch`] before it must be flushed.
pub const BATCH: u64 = 256;

/// Sums of up to [`BATCH`] consecutive poses taken about the first of them, then
/// merged into an [`Accumulator`] as centred sums ([`Accumulator::flush`]).
///
/// Why: the Welford update divides and updates the means at every pose, and the
/// streaming pass of a recording adds a million poses (203 instructions a pose by
/// Welford, 139 in batches: callgrind, `bench/stages.py`). Plain sums of `R - R0` and `t - t0` (`R0`, `t0` the batch's first
/// pose) do not lose digits to a large offset the way raw sums would: what cancels in
/// `sum d^T d - n dbar^T dbar` is the size of the spread within a few hundred
/// consecutive poses, not the tracker's coordinates.
#[derive(Clone, Debug)]
pub struct Batch<W: Frame> {
    n: u64,
    r0: Matrix3<f64>,
    t0: Vector3<f64>,
    sum_r: Matrix3<f64>,
    sum_t: Vector3<f64>,
    s_rr: Matrix3<f64>,
    s_rt: Vector3<f64>,
    s_tt: f64,
    frame: PhantomData<W>,
}

impl<W: Frame> Default for Batch<W> {
    fn default() -> Self {
        Self::new()
    }
}

impl<W: Frame> Batch<W> {
    /// An empty batch.
    pub fn new() -> Self {
        Batch {
            n: 0,
            r0: Matrix3::zeros(),
            t0: Vector3::zeros(),
            sum_r: Matrix3::zeros(),
            sum_t: Vector3::zeros(),
            s_rr: Matrix3::zeros(),
            s_rt: Vector3::zeros(),
            s_tt: 0.0,
            frame: PhantomData,
        }
    }

    /// Adds one pose; true when the batch is full and must be flushed before the next.
    #[inline(always)]
    pub fn add(&mut self, pose: &Pose<Tool, W>) -> bool {
        let (r, t) = (pose.rotation(), pose.translation());
        if self.n == 0 {
            self.r0 = *r;
            self.t0 = *t;
            self.sum_r = Matrix3::zeros();
            self.sum_t = Vector3::zeros();
            self.s_rr = Matrix3::zeros();
            self.s_rt = Vector3::zeros();
            self.s_tt = 0.0;
        }
        self.n += 1;
        let d_r = r - self.r0;
        let d_t = t - self.t0;
        self.sum_r += d_r;
        self.sum_t += d_t;
        // `d_r^T d_r` is symmetric: its upper triangle, mirrored when the batch is
        // read ([`Batch::centred`]). The same products in the same order, so the same
        // bits, in 18 of the 27 multiply-adds.
        let (c0, c1, c2) = (d_r.column(0), d_r.column(1), d_r.column(2));
        let s = &mut self.s_rr;
        s[(0, 0)] += c0.dot(&c0);
        s[(0, 1)] += c0.dot(&c1);
        s[(1, 1)] += c1.dot(&c1);
        s[(0, 2)] += c0.dot(&c2);
        s[(1, 2)] += c1.dot(&c2);
        s[(2, 2)] += c2.dot(&c2);
        self.s_rt += d_r.transpose() * d_t;
        self.s_tt += d_t.norm_squared();
        self.n >= BATCH
    }

    /// Poses held.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// True when no pose is held.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The same sums as an accumulator of the batch's poses alone.
    fn centred(&self) -> Accumulator<W> {
        let n = self.n as f64;
        let mut s_rr = self.s_rr;
        for j in 0..3 {
            for i in 0..j {
                s_rr[(j, i)] = s_rr[(i, j)];
            }
        }
        let mean_dr = self.sum_r / n;
        let mean_dt = self.sum_t / n;
        Accumulator {
            n: self.n,
            mean_r: self.r0 + mean_dr,
            mean_t: self.t0 + mean_dt,
            s_rr: s_rr - mean_dr.transpose() * mean_dr * n,
            s_rt: self.s_rt - mean_dr.transpose() * mean_dt * n,
            s_tt: self.s_tt - mean_dt.norm_squared() * n,
            frame: PhantomData,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    /// A batch flushed every 256 poses gives the sums a plain second implementation
    /// (two-pass: the means first, then the centred products) gives, for poses a metre
    /// from the origin with a spread of a few centimetres, within 1e-9 relative.
    #[test]
    fn batches_agree_with_two_pass_sums() {
        let mut state = 7u64;
        let mut rnd = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let poses: Vec<Pose<Tool, crate::Tracker>> = (0..1000)
            .map(|_| {
                let r = Rotation3::from_euler_angles(rnd(), rnd(), rnd() * 3.0);
                let t = Vector3::new(
                    1000.0 + 30.0 * rnd(),
                    -400.0 + 30.0 * rnd(),
                    1500.0 + 30.0 * rnd(),
                );
                Pose::from_rotation(&r, t).unwrap()
            })
            .collect();
        let mut acc = Accumulator::new();
        let mut batch = Batch::new();
        for p in &poses {
            if batch.add(p) {
                acc.flush(&mut batch);
            }
        }
        acc.flush(&mut batch);
        let n = poses.len() as f64;
        let mean_r = poses.iter().map(|p| p.rotation()).sum::<Matrix3<f64>>() / n;
        let mean_t = poses.iter().map(|p| p.translation()).sum::<Vector3<f64>>() / n;
        let (mut s_rr, mut s_rt, mut s_tt) = (Matrix3::zeros(), Vector3::zeros(), 0.0);
        for p in &poses {
            let (dr, dt) = (p.rotation() - mean_r, p.translation() - mean_t);
            s_rr += dr.transpose() * dr;
            s_rt += dr.transpose() * dt;
            s_tt += dt.norm_squared();
        }
        let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= 1e-9 * scale;
        assert_eq!(acc.len(), 1000);
        for (a, b) in acc.mean_rotation().iter().zip(mean_r.iter()) {
            assert!(close(*a, *b, 1.0), "{a} {b}");
        }
        for (a, b) in acc.mean_translation().iter().zip(mean_t.iter()) {
            assert!(close(*a, *b, 1000.0), "{a} {b}");
        }
        for (a, b) in acc.s_rr().iter().zip(s_rr.iter()) {
            assert!(close(*a, *b, s_rr.amax()), "{a} {b}");
        }
        for (a, b) in acc.s_rt().iter().zip(s_rt.iter()) {
            assert!(close(*a, *b, s_rt.amax()), "{a} {b}");
        }
        assert!(close(acc.s_tt(), s_tt, s_tt));
    }
}
