//! Least-squares solutions and the calibration report built from them.

use crate::accumulator::Accumulator;
use crate::error::CalibrationError;
use crate::figures::{ErrorFigures, ResidualStats};
use crate::frame::{Frame, Tool};
use crate::motion::{self, canonical_sign, Motion};
use crate::point::Point;
use crate::pose::Pose;
use crate::warning::Warning;
use nalgebra::{DMatrix, Matrix3, Matrix6, SymmetricEigen, Vector3, Vector6};
use statrs::distribution::{ContinuousCDF, FisherSnedecor};

/// Above this `rms_distance / |tip|`, a warning says the residuals are too large for
/// tracker noise (unit-free: a 200 mm tool warns above 3 mm). Typical optical and EM
/// trackers give 0.1-0.7%.
pub const LARGE_RESIDUAL_RATIO: f64 = 0.015;

/// A least-squares tip and pivot, before the residual pass.
#[derive(Clone, Debug)]
pub struct Solution<W: Frame> {
    /// The tip in the tool frame.
    pub tip: Point<Tool>,
    /// The pivot in frame `W`.
    pub pivot: Point<W>,
    /// `(A^T A)^{-1}` of the stacked system, unknowns ordered `[pivot; tip]`: the
    /// covariance of the estimate per unit residual variance.
    pub unscaled_covariance: Matrix6<f64>,
    /// Poses in the solve.
    pub poses: usize,
    /// Sum of squared residuals as the solver sees it.
    pub sum_squares: f64,
    /// The motion of the poses in the solve.
    pub motion: Motion,
}

/// Checks that the motion can determine a tip; the unit-free criterion of
/// [`crate::motion`].
pub fn check_motion(motion: &Motion, poses: usize) -> Result<(), CalibrationError> {
    if poses < 2 {
        return Err(CalibrationError::TooFewPoses {
            found: poses,
            needed: 3,
        });
    }
    if motion.direction_spread_deg[0] < motion::REFUSE_SPREAD_DEG {
        return Err(CalibrationError::SameOrientation {
            poses,
            spread_deg: motion.spread_deg,
            limit_deg: motion::REFUSE_SPREAD_DEG,
        });
    }
    if motion.direction_spread_deg[2] < motion::REFUSE_AXIS_DEG {
        let a = motion.weakest_direction();
        return Err(CalibrationError::SingleAxis {
            axis: [a.x, a.y, a.z],
            spread_deg: motion.direction_spread_deg[2],
            limit_deg: motion::REFUSE_AXIS_DEG,
        });
    }
    Ok(())
}

impl<W: Frame> Solution<W> {
    /// Solves the eliminated 3x3 system of an accumulator (the streaming estimator).
    /// Refuses degenerate motion with the reason.
    pub fn from_accumulator(acc: &Accumulator<W>) -> Result<Self, CalibrationError> {
        let n = acc.len() as usize;
        let s_rr = acc.s_rr();
        let motion = Motion::from_s_rr(&s_rr, acc.len());
        check_motion(&motion, n)?;
        // Cholesky, not the eigen-decomposition: with two nearly equal eigenvalues (a
        // symmetric cone) the eigenvectors are ill-determined and V D^-1 V^T loses
        // digits, while the Cholesky solve stays at machine precision.
        let eig_min = s_rr.symmetric_eigenvalues().min();
        if eig_min <= s_rr.amax() * 1e-14 {
            return Err(CalibrationError::Singular(
                "the rotation sums have no inverse".into(),
            ));
        }
        let chol = s_rr.cholesky().ok_or_else(|| {
            CalibrationError::Singular("the rotation sums are not positive definite".into())
        })?;
        let inv = chol.inverse();
        let inv = (inv + inv.transpose()) * 0.5;
        let tip = -chol.solve(acc.s_rt());
        let rbar = acc.mean_rotation();
        let pivot = rbar * tip + acc.mean_translation();
        let sum_squares = (acc.s_tt() + tip.dot(acc.s_rt())).max(0.0);
        let cross = rbar * inv;
        let pivot_block = Matrix3::identity() / n as f64 + cross * rbar.transpose();
        let mut cov = Matrix6::zeros();
        cov.fixed_view_mut::<3, 3>(0, 0).copy_from(&pivot_block);
        cov.fixed_view_mut::<3, 3>(0, 3).copy_from(&cross);
        cov.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&cross.transpose());
        cov.fixed_view_mut::<3, 3>(3, 3).copy_from(&inv);
        Ok(Solution {
            tip: Point::from_vector(tip),
            pivot: Point::from_vector(pivot),
            unscaled_covariance: cov,
            poses: n,
            sum_squares,
            motion,
        })
    }

    /// Residual `R_i tip + t_i - pivot` of one pose, in frame `W`.
    #[inline]
    pub fn residual(&self, pose: &Pose<Tool, W>) -> Vector3<f64> {
        pose.rotation() * self.tip.coords + pose.translation() - self.pivot.coords
    }
}

/// The report's one-step method exactly as written: stack `[I | -R_i] [pivot; tip] =
/// t_i` for all poses and solve in the least-squares sense, here by Householder QR of
/// the augmented matrix `[A | b]` (never the normal equations). Memory is O(n); this is
/// the reference the streaming estimator is tested against.
pub fn one_step_stacked<W: Frame>(
    poses: &[Pose<Tool, W>],
) -> Result<Solution<W>, CalibrationError> {
    let mut acc = Accumulator::<W>::new();
    for p in poses {
        acc.add(p);
    }
    let motion = Motion::from_s_rr(&acc.s_rr(), acc.len());
    check_motion(&motion, poses.len())?;
    let m = 3 * poses.len();
    let mut ab = DMatrix::<f64>::zeros(m, 7);
    for (i, p) in poses.iter().enumerate() {
        let r = p.rotation();
        let t = p.translation();
        for k in 0..3 {
            let row = 3 * i + k;
            ab[(row, k)] = 1.0;
            for c in 0..3 {
                ab[(row, 3 + c)] = -r[(k, c)];
            }
            ab[(row, 6)] = t[k];
        }
    }
    let r_full = ab.qr().r();
    let r6 = r_full.fixed_view::<6, 6>(0, 0).into_owned();
    let rhs: Vector6<f64> = r_full.fixed_view::<6, 1>(0, 6).into_owned();
    let diag_max = r6.diagonal().amax();
    if r6.diagonal().iter().any(|d| d.abs() <= diag_max * 1e-13) {
        return Err(CalibrationError::Singular(
            "the stacked system has rank below 6".into(),
        ));
    }
    let x = r6
        .solve_upper_triangular(&rhs)
        .ok_or_else(|| CalibrationError::Singular("triangular solve failed".into()))?;
    let r_inv = r6
        .solve_upper_triangular(&Matrix6::identity())
        .ok_or_else(|| CalibrationError::Singular("triangular inverse failed".into()))?;
    let cov = r_inv * r_inv.transpose();
    let rss = r_full[(6, 6)];
    Ok(Solution {
        pivot: Point::new(x[0], x[1], x[2]),
        tip: Point::new(x[3], x[4], x[5]),
        unscaled_covariance: (cov + cov.transpose()) * 0.5,
        poses: poses.len(),
        sum_squares: rss * rss,
        motion,
    })
}

/// A 95% (or other level) confidence ellipsoid of the tip, in the tool frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Ellipsoid {
    /// Confidence level, e.g. 0.95.
    pub level: f64,
    /// Semi-axis lengths in input units, largest first.
    pub semi_axes: [f64; 3],
    /// Unit tool-frame directions of the semi-axes (columns), in the same order.
    pub axes: Matrix3<f64>,
    /// The squared Mahalanobis radius used (`3 F(3, dof)` quantile, or chi-square(3) when
    /// the residual variance is known).
    pub radius_squared: f64,
}

/// The complete result of a calibration: estimate, uncertainty, figures, motion and
/// plain-words warnings.
#[derive(Clone, Debug)]
pub struct Calibration<W: Frame> {
    /// The tip in the tool frame.
    pub tip: Point<Tool>,
    /// The pivot in frame `W`.
    pub pivot: Point<W>,
    /// Covariance of the tip (squared input units).
    pub tip_covariance: Matrix3<f64>,
    /// Covariance of the pivot (squared input units).
    pub pivot_covariance: Matrix3<f64>,
    /// Cross-covariance `cov(pivot, tip)`.
    pub pivot_tip_covariance: Matrix3<f64>,
    /// Residual variance per coordinate, `sum |r|^2 / (3n - 6)` (NaN with no degrees of
    /// freedom).
    pub residual_variance: f64,
    /// Degrees of freedom of the residual variance, `3n - 6`.
    pub dof: usize,
    /// Poses in the final solve.
    pub poses_used: usize,
    /// The four error figures.
    pub figures: ErrorFigures,
    /// The motion of the poses used.
    pub motion: Motion,
    /// What the user should know about this answer.
    pub warnings: Vec<Warning>,
}

impl<W: Frame> Calibration<W> {
    /// Builds the report from a solution and the residual pass over the same poses.
    pub fn new(solution: Solution<W>, residuals: &ResidualStats) -> Self {
        let n = solution.poses;
        let dof = (3 * n).saturating_sub(6);
        let ssr = if residuals.is_empty() {
            solution.sum_squares
        } else {
            residuals.sum_squares()
        };
        let residual_variance = if dof > 0 { ssr / dof as f64 } else { f64::NAN };
        let cov = solution.unscaled_covariance * residual_variance;
        let mut cal = Calibration {
            tip: solution.tip,
            pivot: solution.pivot,
            tip_covariance: cov.fixed_view::<3, 3>(3, 3).into_owned(),
            pivot_covariance: cov.fixed_view::<3, 3>(0, 0).into_owned(),
            pivot_tip_covariance: cov.fixed_view::<3, 3>(0, 3).into_owned(),
            residual_variance,
            dof,
            poses_used: n,
            figures: residuals.figures(),
            motion: solution.motion,
            warnings: Vec::new(),
        };
        cal.warnings = cal.motion_warnings();
        cal
    }

    /// Solves in memory with the streaming estimator and computes the figures: the
    /// whole pipeline for callers that hold their poses.
    pub fn from_poses(poses: &[Pose<Tool, W>]) -> Result<Self, CalibrationError> {
        let mut acc = Accumulator::new();
        for p in poses {
            acc.add(p);
        }
        let solution = Solution::from_accumulator(&acc)?;
        Ok(Self::with_residuals(solution, poses))
    }

    /// Builds the report from a solution by running the residual pass over `poses`.
    pub fn with_residuals(solution: Solution<W>, poses: &[Pose<Tool, W>]) -> Self {
        let mut stats = ResidualStats::new();
        for p in poses {
            stats.add(&solution.residual(p));
        }
        Self::new(solution, &stats)
    }

    /// The confidence ellipsoid of the tip at `level` (e.g. 0.95). The radius uses the
    /// F distribution with `(3, 3n-6)` degrees of freedom, because the residual variance
    /// is itself estimated; for many poses it tends to the chi-square(3) quantile.
    pub fn tip_ellipsoid(&self, level: f64) -> Ellipsoid {
        ellipsoid(&self.tip_covariance, level, self.dof)
    }

    /// The tool-frame direction in which the tip is least certain, and the standard
    /// deviation along it (input units).
    pub fn weakest_direction(&self) -> (Vector3<f64>, f64) {
        let e = ellipsoid(&self.tip_covariance, 0.95, self.dof);
        let sd = e.semi_axes[0] / e.radius_squared.sqrt();
        (canonical_sign(e.axes.column(0).into_owned()), sd)
    }

    /// The tool-to-tip translation as a residual function for a pose.
    #[inline]
    pub fn residual(&self, pose: &Pose<Tool, W>) -> Vector3<f64> {
        pose.rotation() * self.tip.coords + pose.translation() - self.pivot.coords
    }

    fn motion_warnings(&self) -> Vec<Warning> {
        let mut w = Vec::new();
        let m = &self.motion;
        if m.spread_deg < motion::WARN_SPREAD_DEG {
            w.push(Warning::SmallSpread {
                spread_deg: m.spread_deg,
            });
        }
        if m.direction_spread_deg[2] < motion::WARN_AXIS_DEG
            || m.direction_spread_deg[2] < m.direction_spread_deg[0] / 10.0
        {
            let a = m.weakest_direction();
            let (_, sd) = self.weakest_direction();
            w.push(Warning::WeakDirection {
                axis: [a.x, a.y, a.z],
                spread_deg: m.direction_spread_deg[2],
                best_deg: m.direction_spread_deg[0],
                sd,
            });
        }
        let tip_length = self.tip.coords.norm();
        let ratio = self.figures.rms_distance / tip_length;
        if tip_length > 0.0 && ratio > LARGE_RESIDUAL_RATIO {
            w.push(Warning::LargeResiduals {
                rms_distance: self.figures.rms_distance,
                tip_length,
                in_reference: W::NAME == crate::frame::Reference::NAME,
            });
        }
        if self.dof < 24 {
            w.push(Warning::FewPoses {
                poses: self.poses_used,
            });
        }
        w
    }
}

/// The confidence ellipsoid of a 3x3 covariance.
pub fn ellipsoid(cov: &Matrix3<f64>, level: f64, dof: usize) -> Ellipsoid {
    let eig = SymmetricEigen::new((cov + cov.transpose()) * 0.5);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let radius_squared = confidence_radius_squared(level, dof);
    let mut axes = Matrix3::zeros();
    let mut semi_axes = [0.0; 3];
    for (k, &i) in order.iter().enumerate() {
        axes.set_column(k, &eig.eigenvectors.column(i));
        semi_axes[k] = (eig.eigenvalues[i].max(0.0) * radius_squared).sqrt();
    }
    Ellipsoid {
        level,
        semi_axes,
        axes,
        radius_squared,
    }
}

/// Squared Mahalanobis radius of a 3D confidence region at `level` with an estimated
/// variance of `dof` degrees of freedom: `3 * F^{-1}(level; 3, dof)`. With `dof == 0`
/// it is infinite; with `dof == usize::MAX` (known variance) it is the chi-square(3)
/// quantile.
pub fn confidence_radius_squared(level: f64, dof: usize) -> f64 {
    if dof == 0 {
        return f64::INFINITY;
    }
    if dof == usize::MAX || dof > 1_000_000 {
        let chi = statrs::distribution::ChiSquared::new(3.0).expect("valid dof");
        return chi.inverse_cdf(level);
    }
    match FisherSnedecor::new(3.0, dof as f64) {
        Ok(f) => 3.0 * f.inverse_cdf(level),
        Err(_) => f64::INFINITY,
    }
}
