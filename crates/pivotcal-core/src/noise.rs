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

/// Median of the chi-square distribution with 3 degrees of freedom: the median squared
/// distance of a 3D standard normal residual, by which a median distance gives a scale.
pub(crate) const CHI2_3_MEDIAN: f64 = 2.365_973_884;

/// `chi2_3` quantile at 0.95: the squared Mahalanobis radius of a 95% ellipsoid.
pub(crate) const CHI2_3_95: f64 = 7.814_727_903_251_178;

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
/// `v = R tip`, `B B^T = |v|^2 I - v v^T` and `u u^T = v v^T / |v|^2`.
///
/// For a rotation, `|v| = |tip|` and `R^T v = tip`, so every block of `G` and `K` is
/// made of `sum R`, `sum v v^T` and constants of the tip:
///
/// ```text
/// G:  M = n L I - S,     M R = L sum R - (sum R) t t^T,     R^T M R = n (L I - t t^T)
/// K:  M = S / L,         M R = (sum R) t t^T / L,           R^T M R = n t t^T / L
/// ```
///
/// with `t = tip`, `L = |t|^2` and `S = sum v v^T`. So the residual pass adds 15 numbers a
/// pose (9 sums and 6 products) instead of the 57 of the general `sum J^T M J`. This pass
/// runs for every pose of every default calibration, which is why it is worth it.
///
/// A pose's matrix is accepted when `R^T R` is within [`crate::pose::ORTHONORMALITY_TOLERANCE`]
/// of `I`, not exactly; the identities then hold to that deviation, relative. It is
/// about 1e-16 for poses from quaternions and 1e-6 for matrices as trackers print them,
/// far below the statistical error of a noise estimate (a few percent for a thousand
/// poses); a test holds the two to 1e-3 relative for matrices 1e-4 off.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Moments {
    /// Poses added.
    n: f64,
    /// `sum R` (column-major).
    r: [f64; 9],
    /// `sum v v^T`, upper triangle (`00 01 02 11 12 22`).
    vv: [f64; 6],
}

/// Index pairs of a symmetric 3x3 matrix's upper triangle, in [`Moments`]' order.
const UPPER: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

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
            n: 0.0,
            r: [0.0; 9],
            vv: [0.0; 6],
        }
    }

    /// Adds one pose with rotation `r` and `v = r tip`.
    #[inline(always)]
    fn add(&mut self, r: &Matrix3<f64>, v: &Vector3<f64>) {
        self.n += 1.0;
        for (s, x) in self.r.iter_mut().zip(r.as_slice()) {
            *s += x;
        }
        for (s, &(i, j)) in self.vv.iter_mut().zip(&UPPER) {
            *s += v[i] * v[j];
        }
    }

    fn merge(&mut self, other: &Self) {
        self.n += other.n;
        let pairs = self.r.iter_mut().zip(&other.r);
        for (a, b) in pairs.chain(self.vv.iter_mut().zip(&other.vv)) {
            *a += b;
        }
    }

    /// `G`: `M_i = |v_i|^2 I - v_i v_i^T`, for the tip `t`.
    fn g(&self, t: &Vector3<f64>) -> BlockSums {
        let l = t.norm_squared();
        let sum_r = Matrix3::from_column_slice(&self.r);
        let tt = t * t.transpose();
        BlockSums {
            m: Matrix3::identity() * (self.n * l) - symmetric(&self.vv),
            mr: sum_r * l - sum_r * tt,
            rtmr: (Matrix3::identity() * l - tt) * self.n,
        }
    }

    /// `K`: `M_i = u_i u_i^T` (zero for a tip at the origin, where `u` is undefined).
    fn k(&self, t: &Vector3<f64>) -> BlockSums {
        let l = t.norm_squared();
        if l <= 0.0 {
            return BlockSums {
                m: Matrix3::zeros(),
                mr: Matrix3::zeros(),
                rtmr: Matrix3::zeros(),
            };
        }
        let sum_r = Matrix3::from_column_slice(&self.r);
        let tt = t * t.transpose();
        BlockSums {
            m: symmetric(&self.vv) / l,
            mr: sum_r * tt / l,
            rtmr: tt * (self.n / l),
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
    /// `sum (v . e)^2`; divided by `|tip|^2` it is `sum (u . e)^2`.
    s_par: f64,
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
        self.s_par += v.dot(&res).powi(2);
        self.sums.add(r, &v);
        res
    }

    /// Combines the passes over two parts of the same solve.
    pub fn merge(&mut self, other: &Self) {
        self.n += other.n;
        self.s_tot += other.s_tot;
        self.s_par += other.s_par;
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
        let l = self.tip.norm_squared();
        // `sum tr(B_i B_i^T) = sum 2 |v_i|^2 = 2 n |tip|^2`.
        let trace_b = 2.0 * n * l;
        let s_par = if l > 0.0 { self.s_par / l } else { 0.0 };
        let g = self.sums.g(&self.tip).matrix();
        let pg = p * g;
        let pk = p * self.sums.k(&self.tip).matrix();
        let a11 = dof;
        let a12 = trace_b - pg.trace();
        let a21 = n - pk.trace();
        let a22 = (pk * pg).trace();
        let det = a11 * a22 - a12 * a21;
        let mut st2 = self.s_tot / dof;
        let mut sr2 = 0.0;
        if trace_b > 0.0 && det.abs() > 1e-12 * (a11 * a22).abs().max(1e-300) {
            let x = (self.s_tot * a22 - a12 * s_par) / det;
            let y = (a11 * s_par - a21 * self.s_tot) / det;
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
    use statrs::distribution::{ChiSquared, ContinuousCDF};

    #[test]
    fn chi2_3_median_is_the_distributions() {
        let median = ChiSquared::new(3.0).unwrap().inverse_cdf(0.5);
        assert!((CHI2_3_MEDIAN - median).abs() < 1e-8, "{median}");
    }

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

    /// The direct `G = sum J^T B B^T J` and `K = sum J^T u u^T J` of the poses `rs`,
    /// and the moment sums of the same poses split across a merge.
    fn both(rs: &[Matrix3<f64>], tip: &Vector3<f64>) -> (Matrix6<f64>, Matrix6<f64>, Moments) {
        let mut sums = [Moments::zeros(), Moments::zeros()];
        let mut g = Matrix6::zeros();
        let mut k = Matrix6::zeros();
        for (i, r) in rs.iter().enumerate() {
            let v = r * tip;
            let u = v / v.norm();
            g += jt_m_j(r, &cross_outer(&v));
            k += jt_m_j(r, &(u * u.transpose()));
            sums[i % 2].add(r, &v);
        }
        let [mut all, odd] = sums;
        all.merge(&odd);
        (g, k, all)
    }

    fn rotations(n: usize) -> Vec<Matrix3<f64>> {
        (0..n)
            .map(|i| {
                let a = i as f64 * 0.37;
                *Rotation3::from_euler_angles(a, 0.5 - a * 0.1, 0.2 * a).matrix()
            })
            .collect()
    }

    /// For rotations the moment sums give the direct `sum J^T M J` (the identities they
    /// rest on) to rounding.
    #[test]
    fn block_sums_equal_the_direct_products_for_rotations() {
        let tip = Vector3::new(3.0, -2.0, 150.0);
        let (g, k, sums) = both(&rotations(20), &tip);
        assert!((sums.g(&tip).matrix() - g).amax() < 1e-12 * g.amax());
        assert!((sums.k(&tip).matrix() - k).amax() < 1e-12 * k.amax());
    }

    /// For matrices as read, off a rotation by `eps` (1e-4 here, a hundred times a
    /// tracker's printed precision), they are off by a few `eps` relative, no more.
    #[test]
    fn block_sums_of_matrices_near_rotations_are_off_by_their_deviation() {
        let tip = Vector3::new(3.0, -2.0, 150.0);
        let eps = 1e-4;
        let rs: Vec<_> = rotations(20)
            .into_iter()
            .enumerate()
            .map(|(i, mut r)| {
                r[(0, 1)] += eps * (i % 3) as f64;
                r[(2, 0)] -= eps * (i % 2) as f64;
                r
            })
            .collect();
        let (g, k, sums) = both(&rs, &tip);
        let dg = (sums.g(&tip).matrix() - g).amax() / g.amax();
        let dk = (sums.k(&tip).matrix() - k).amax() / k.amax();
        assert!(dg < 10.0 * eps && dk < 10.0 * eps, "{dg:e} {dk:e}");
        // And the test can tell: the deviation shows at that size, not at rounding.
        assert!(dg > 1e-3 * eps, "{dg:e}");
    }

    /// A tip at the tool origin has no direction along the tool: `K` is zero and the
    /// fit is the translation-only one, with no division by zero.
    #[test]
    fn a_tip_at_the_origin_gives_a_finite_translation_only_fit() {
        let tip = Vector3::zeros();
        let mut est = NoiseEstimator::<crate::Tracker>::from_parts(
            tip,
            Vector3::zeros(),
            Matrix6::identity(),
        );
        for (i, r) in rotations(30).into_iter().enumerate() {
            let t = Vector3::new(0.1 * (i % 3) as f64, -0.05 * (i % 2) as f64, 0.02);
            est.add(&Pose::new(r, t).unwrap());
        }
        let f = est.finish();
        assert_eq!(f.model.rot_sd, 0.0);
        assert!(f.model.trans_sd.is_finite() && f.model.trans_sd > 0.0);
        assert!(f.covariance.iter().all(|x| x.is_finite()));
    }
}
