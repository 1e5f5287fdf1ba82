//! The pose noise model and its streaming estimate from the residuals.
//!
//! A tracker's pose error has two parts: translation noise (standard deviation `s_t`
//! per coordinate) and rotation noise (`s_r` radians per axis, applied in the tracker
//! frame). A long tool turns the second into millimetres at the tip, so the residual of
//! pose `i` has covariance
//!
//! ```text
//! Sigma_i = s_t^2 I + s_r^2 B_i B_i^T,   B_i = [R_i tip]x = R_i [tip]x R_i^T
//! ```
//!
//! (the same model underlies the Cramér–Rao bound in [`crate::crb`]). The
//! rotation part is largest across the line from the pivot to the tool and vanishes
//! along it, so the plain one-step covariance `sigma^2 (A^T A)^{-1}`, which assumes
//! `Sigma_i = sigma^2 I`, is wrong in shape once `s_r |tip|` is comparable to `s_t`: its
//! 95% ellipsoid then covers the truth far less often than 95% of the time.
//!
//! [`NoiseEstimator`] fixes that in the CLI's second pass (the residual pass, O(1)
//! memory): it estimates `s_t^2` and `s_r^2` by the method of moments, with the exact
//! expectations of the least-squares residuals (leverage included, so no bias at small
//! `n`), and returns the covariance of the least-squares estimate under that model,
//! `P (s_t^2 A^T A + s_r^2 G) P` with `P = (A^T A)^{-1}`, a model-based sandwich. With
//! no rotation noise it reduces to the plain formula.

use crate::frame::{Frame, Tool};
use crate::pose::Pose;
use crate::solution::Solution;
use nalgebra::{Matrix3, Matrix6, Vector3};
use std::marker::PhantomData;

/// The two noise levels of a tracker's poses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseModel {
    /// Translation noise, standard deviation per coordinate (input units).
    pub trans_sd: f64,
    /// Rotation noise, standard deviation per axis (radians).
    pub rot_sd: f64,
}

impl NoiseModel {
    /// A model from a translation standard deviation (input units) and a rotation
    /// standard deviation in degrees (how trackers' data sheets state it).
    pub fn from_degrees(trans_sd: f64, rot_sd_deg: f64) -> Self {
        NoiseModel {
            trans_sd,
            rot_sd: rot_sd_deg.to_radians(),
        }
    }

    /// The covariance of the residual `R tip + t - pivot` of one pose with rotation `r`:
    /// `s_t^2 I + s_r^2 [R tip]x [R tip]x^T` (tracker frame).
    pub fn residual_covariance(&self, r: &Matrix3<f64>, tip: &Vector3<f64>) -> Matrix3<f64> {
        let v = r * tip;
        Matrix3::identity() * self.trans_sd.powi(2) + cross_outer(&v) * self.rot_sd.powi(2)
    }

    /// The rotation noise in degrees.
    pub fn rot_sd_deg(&self) -> f64 {
        self.rot_sd.to_degrees()
    }
}

/// `[v]x [v]x^T = |v|^2 I - v v^T`.
#[inline]
pub(crate) fn cross_outer(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() * v.norm_squared() - v * v.transpose()
}

/// `J^T M J` for the Jacobian `J = [-I | R]` of a residual with respect to
/// `[pivot; tip]`.
#[inline]
pub(crate) fn jt_m_j(r: &Matrix3<f64>, m: &Matrix3<f64>) -> Matrix6<f64> {
    let mr = m * r;
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(m);
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-mr));
    out.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(-mr.transpose()));
    out.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(r.transpose() * mr));
    out
}

/// `sum_i J_i^T M_i J_i` for `M_i = a_i I + b_i v_i v_i^T` and `J_i = [-I | R_i]`, as
/// three 3x3 blocks (`M`, `M R`, `R^T M R`) instead of a 6x6: with `w = R^T v`,
/// `M R = a R + b v w^T` and `R^T M R = a R^T R + b w w^T`. Built once, from [`Moments`].
#[derive(Clone, Copy, Debug, PartialEq)]
struct BlockSums {
    m: Matrix3<f64>,
    mr: Matrix3<f64>,
    rtmr: Matrix3<f64>,
}

impl BlockSums {
    fn matrix(&self) -> Matrix6<f64> {
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.m);
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-self.mr));
        out.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-self.mr.transpose()));
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.rtmr);
        out
    }
}

/// The per-pose sums behind `G = sum J^T B B^T J` and `K = sum J^T u u^T J`, with
/// `v = R tip`, `w = R^T v`, `B B^T = |v|^2 I - v v^T` and `u u^T = v v^T / |v|^2`.
///
/// Both are linear in a few products of each pose, so the residual pass adds those
/// products (the symmetric ones once: under a hundred floating-point operations a pose) and the blocks are
/// assembled once at the end. This pass runs for every pose of every default
/// calibration, so it is kept to straight-line array code the compiler vectorises.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Moments {
    /// `sum |v|^2`.
    len2: f64,
    /// `sum |v|^2 R` (column-major).
    r: [f64; 9],
    /// `sum |v|^2 R^T R`, upper triangle (`00 01 02 11 12 22`).
    rtr: [f64; 6],
    /// `sum` of the products of [`products`]: `v v^T` (upper triangle), `v w^T`
    /// (column-major), `w w^T` (upper triangle).
    outer: [f64; 21],
    /// The same products, each divided by its pose's `|v|^2`.
    outer_u: [f64; 21],
}

/// Index pairs of a symmetric 3x3 matrix's upper triangle, in [`Moments`]' order.
const UPPER: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

/// `v v^T` (upper), `v w^T` (column-major), `w w^T` (upper), in [`Moments`]' order.
#[inline(always)]
fn products(v: &Vector3<f64>, w: &Vector3<f64>) -> [f64; 21] {
    let mut o = [0.0; 21];
    for (k, &(i, j)) in UPPER.iter().enumerate() {
        o[k] = v[i] * v[j];
        o[15 + k] = w[i] * w[j];
    }
    for c in 0..3 {
        for r in 0..3 {
            o[6 + 3 * c + r] = v[r] * w[c];
        }
    }
    o
}

/// The symmetric matrix of an upper triangle in [`UPPER`] order.
fn symmetric(a: &[f64]) -> Matrix3<f64> {
    let mut m = Matrix3::zeros();
    for (k, &(i, j)) in UPPER.iter().enumerate() {
        m[(i, j)] = a[k];
        m[(j, i)] = a[k];
    }
    m
}

impl Moments {
    fn zeros() -> Self {
        Moments {
            len2: 0.0,
            r: [0.0; 9],
            rtr: [0.0; 6],
            outer: [0.0; 21],
            outer_u: [0.0; 21],
        }
    }

    /// Adds one pose with rotation `r`, `v = r tip`, `w = r^T v` and `len2 = |v|^2 > 0`.
    #[inline]
    fn add(&mut self, r: &Matrix3<f64>, v: &Vector3<f64>, w: &Vector3<f64>, len2: f64) {
        let inv = 1.0 / len2;
        self.len2 += len2;
        for (s, x) in self.r.iter_mut().zip(r.as_slice()) {
            *s += len2 * x;
        }
        for (k, &(i, j)) in UPPER.iter().enumerate() {
            self.rtr[k] += len2 * r.column(i).dot(&r.column(j));
        }
        let o = products(v, w);
        for ((s, su), x) in self.outer.iter_mut().zip(&mut self.outer_u).zip(o) {
            *s += x;
            *su += x * inv;
        }
    }

    fn merge(&mut self, other: &Self) {
        self.len2 += other.len2;
        let pairs = self.r.iter_mut().zip(&other.r);
        let pairs = pairs.chain(self.rtr.iter_mut().zip(&other.rtr));
        let pairs = pairs.chain(self.outer.iter_mut().zip(&other.outer));
        let pairs = pairs.chain(self.outer_u.iter_mut().zip(&other.outer_u));
        for (a, b) in pairs {
            *a += b;
        }
    }

    /// `G`: `M_i = |v_i|^2 I - v_i v_i^T`.
    fn g(&self) -> BlockSums {
        let vw = Matrix3::from_column_slice(&self.outer[6..15]);
        BlockSums {
            m: Matrix3::identity() * self.len2 - symmetric(&self.outer[..6]),
            mr: Matrix3::from_column_slice(&self.r) - vw,
            rtmr: symmetric(&self.rtr) - symmetric(&self.outer[15..]),
        }
    }

    /// `K`: `M_i = v_i v_i^T / |v_i|^2`.
    fn k(&self) -> BlockSums {
        BlockSums {
            m: symmetric(&self.outer_u[..6]),
            mr: Matrix3::from_column_slice(&self.outer_u[6..15]),
            rtmr: symmetric(&self.outer_u[15..]),
        }
    }
}

/// The noise levels and the honest covariance of a least-squares solution.
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseFit {
    /// Estimated noise levels.
    pub model: NoiseModel,
    /// Covariance of `[pivot; tip]` under the fitted model (squared input units).
    pub covariance: Matrix6<f64>,
    /// Poses in the fit.
    pub poses: u64,
    /// Sum of squared residual lengths.
    pub sum_squares: f64,
}

/// Streaming estimate of `s_t` and `s_r` from the residuals of a least-squares
/// solution, and the covariance of that solution under the estimated model.
///
/// Feed it exactly the poses of the solve (the CLI's second pass). Memory is O(1).
///
/// The moment equations are exact for the linearised model: with the residual vector
/// `e = (I - H) eps`, `E[sum |e_i|^2] = s_t^2 (3n - 6) + s_r^2 (sum tr(B_i B_i^T) -
/// tr(P G))` and, for the component along `u_i = R_i tip / |tip|` (where the rotation
/// noise does not act), `E[sum (u_i . e_i)^2] = s_t^2 (n - tr(P K)) + s_r^2 tr(P K P G)`,
/// with `G = sum J_i^T B_i B_i^T J_i`, `K = sum J_i^T u_i u_i^T J_i`.
#[derive(Clone, Debug)]
pub struct NoiseEstimator<W: Frame> {
    tip: Vector3<f64>,
    pivot: Vector3<f64>,
    p: Matrix6<f64>,
    n: u64,
    s_tot: f64,
    s_par: f64,
    trace_b: f64,
    sums: Moments,
    frame: PhantomData<W>,
}

impl<W: Frame> NoiseEstimator<W> {
    /// Starts the residual pass for `solution`.
    pub fn new(solution: &Solution<W>) -> Self {
        Self::from_parts(
            solution.tip.coords,
            solution.pivot.coords,
            solution.unscaled_covariance,
        )
    }

    /// Starts from a tip, pivot and `P = (A^T A)^{-1}` (unknowns `[pivot; tip]`).
    pub fn from_parts(tip: Vector3<f64>, pivot: Vector3<f64>, p: Matrix6<f64>) -> Self {
        NoiseEstimator {
            tip,
            pivot,
            p,
            n: 0,
            s_tot: 0.0,
            s_par: 0.0,
            trace_b: 0.0,
            sums: Moments::zeros(),
            frame: PhantomData,
        }
    }

    /// Adds one pose of the solve; returns its residual vector.
    #[inline]
    pub fn add(&mut self, pose: &Pose<Tool, W>) -> Vector3<f64> {
        let r = pose.rotation();
        let v = r * self.tip;
        let res = v + pose.translation() - self.pivot;
        self.n += 1;
        self.s_tot += res.norm_squared();
        let len2 = v.norm_squared();
        if len2 > 0.0 {
            let u = v / len2.sqrt();
            self.s_par += u.dot(&res).powi(2);
            // B B^T = |v|^2 I - v v^T (cross_outer) and u u^T = v v^T / |v|^2.
            self.trace_b += 2.0 * len2;
            let w = r.tr_mul(&v);
            self.sums.add(r, &v, &w, len2);
        }
        res
    }

    /// Combines the passes over two parts of the same solve.
    pub fn merge(&mut self, other: &Self) {
        self.n += other.n;
        self.s_tot += other.s_tot;
        self.s_par += other.s_par;
        self.trace_b += other.trace_b;
        self.sums.merge(&other.sums);
    }

    /// Poses seen.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// True when no pose was added.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Solves the moment equations (clamped to non-negative variances) and returns the
    /// model with the covariance of the solution under it.
    pub fn finish(&self) -> NoiseFit {
        let n = self.n as f64;
        let p = &self.p;
        let dof = (3.0 * n - 6.0).max(1.0);
        let g = self.sums.g().matrix();
        let pg = p * g;
        let pk = p * self.sums.k().matrix();
        let a11 = dof;
        let a12 = self.trace_b - pg.trace();
        let a21 = n - pk.trace();
        let a22 = (pk * pg).trace();
        let det = a11 * a22 - a12 * a21;
        let mut st2 = self.s_tot / dof;
        let mut sr2 = 0.0;
        if self.trace_b > 0.0 && det.abs() > 1e-12 * (a11 * a22).abs().max(1e-300) {
            let x = (self.s_tot * a22 - a12 * self.s_par) / det;
            let y = (a11 * self.s_par - a21 * self.s_tot) / det;
            if x >= 0.0 && y >= 0.0 {
                st2 = x;
                sr2 = y;
            } else if y < 0.0 {
                st2 = self.s_tot / dof;
                sr2 = 0.0;
            } else if a12 > 0.0 {
                st2 = 0.0;
                sr2 = self.s_tot / a12;
            }
        }
        let cov = p * st2 + p * g * p * sr2;
        NoiseFit {
            model: NoiseModel {
                trans_sd: st2.sqrt(),
                rot_sd: sr2.sqrt(),
            },
            covariance: (cov + cov.transpose()) * 0.5,
            poses: self.n,
            sum_squares: self.s_tot,
        }
    }
}

/// Fits the noise model to the residuals of `solution` over `poses` (in memory).
pub fn fit_noise<W: Frame>(solution: &Solution<W>, poses: &[Pose<Tool, W>]) -> NoiseFit {
    let mut est = NoiseEstimator::new(solution);
    for p in poses {
        est.add(p);
    }
    est.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Accumulator, Simulation, Tracker};

    fn fit(sim: &Simulation) -> NoiseFit {
        let rec = sim.generate::<Tracker>();
        let mut acc = Accumulator::new();
        for p in &rec.poses {
            acc.add(p);
        }
        let sol = Solution::from_accumulator(&acc).unwrap();
        fit_noise(&sol, &rec.poses)
    }

    #[test]
    fn recovers_the_simulated_noise_levels() {
        // Truth: 0.2 mm and 0.1 deg (0.35 mm at the 200 mm tip).
        let mut st = 0.0;
        let mut sr = 0.0;
        let trials = 20;
        for seed in 0..trials {
            let f = fit(&Simulation {
                poses: 400,
                rot_noise_deg: 0.1,
                seed,
                ..Simulation::default()
            });
            st += f.model.trans_sd / trials as f64;
            sr += f.model.rot_sd_deg() / trials as f64;
        }
        assert!((st - 0.2).abs() < 0.01, "s_t {st}");
        assert!((sr - 0.1).abs() < 0.006, "s_r {sr}");
    }

    #[test]
    fn without_rotation_noise_it_is_the_plain_estimate() {
        let f = fit(&Simulation {
            poses: 1000,
            rot_noise_deg: 0.0,
            seed: 3,
            ..Simulation::default()
        });
        assert!((f.model.trans_sd - 0.2).abs() < 0.01, "{:?}", f.model);
        assert!(f.model.rot_sd_deg() < 0.02, "{:?}", f.model);
    }
}

#[cfg(test)]
mod block_sum_tests {
    use super::*;
    use nalgebra::Rotation3;

    /// The moment sums give the direct `sum J^T M J` (the algebraic identity they rest
    /// on), for matrices as read (not exactly orthonormal) too, split across a merge.
    #[test]
    fn block_sums_equal_the_direct_products() {
        let tip = Vector3::new(3.0, -2.0, 150.0);
        let mut sums = [Moments::zeros(), Moments::zeros()];
        let mut g_direct = Matrix6::zeros();
        let mut k_direct = Matrix6::zeros();
        for i in 0..20 {
            let a = i as f64 * 0.37;
            let mut r = *Rotation3::from_euler_angles(a, 0.5 - a * 0.1, 0.2 * a).matrix();
            r[(0, 1)] += 1e-4 * (i % 3) as f64;
            let v = r * tip;
            let len2 = v.norm_squared();
            let u = v / len2.sqrt();
            g_direct += jt_m_j(&r, &cross_outer(&v));
            k_direct += jt_m_j(&r, &(u * u.transpose()));
            let w = r.transpose() * v;
            sums[i % 2].add(&r, &v, &w, len2);
        }
        let [mut all, odd] = sums;
        all.merge(&odd);
        assert!((all.g().matrix() - g_direct).amax() < 1e-9 * g_direct.amax());
        assert!((all.k().matrix() - k_direct).amax() < 1e-12 * k_direct.amax().max(1.0));
    }
}
