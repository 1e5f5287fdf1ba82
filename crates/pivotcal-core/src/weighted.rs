//! Generalised least squares with the real noise of each pose (`--method weighted`).
//!
//! Each pose's residual has covariance `Sigma_i = s_t^2 I + s_r^2 [R_i tip]x [R_i
//! tip]x^T` ([`crate::NoiseModel`]). Weighting pose `i` by `Sigma_i^{-1}` gives the
//! minimum-variance linear estimate, whose covariance `(sum J_i^T Sigma_i^{-1}
//! J_i)^{-1}` is the Cramér–Rao bound ([`crate::crb`]) at the solution. Because
//! `Sigma_i` depends on the tip, the solve is iterated (iteratively reweighted
//! generalised least squares): start from one-step least squares, estimate `s_t`, `s_r`
//! from its residuals (or take them from the user), re-weight, re-solve.

use crate::accumulator::Accumulator;
use crate::error::CalibrationError;
use crate::figures::ResidualStats;
use crate::frame::{Frame, Tool};
use crate::motion::Motion;
use crate::noise::{fit_noise, jt_m_j, NoiseModel};
use crate::point::Point;
use crate::pose::Pose;
use crate::solution::{check_motion, Calibration, Solution};
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use std::ops::AddAssign;

/// Solves `min sum r_i^T W_i r_i` over `[pivot; tip]` for the poses with a weight;
/// `weight(i, pose)` returns `None` to leave a pose out. Returns the solution (with
/// `unscaled_covariance = (sum J^T W J)^{-1}`) and the weighted sum of squares.
///
/// Translations are centred on their mean first so that a pivot far from the tracker's
/// origin costs no digits in the 6x6 normal equations.
pub(crate) fn weighted_solve<W: Frame>(
    poses: &[Pose<Tool, W>],
    mut weight: impl FnMut(usize, &Pose<Tool, W>) -> Option<Matrix3<f64>>,
) -> Result<(Solution<W>, f64), CalibrationError> {
    let mut centre = Vector3::zeros();
    let mut acc = Accumulator::<W>::new();
    let mut weights = Vec::with_capacity(poses.len());
    for (i, p) in poses.iter().enumerate() {
        let w = weight(i, p);
        if w.is_some() {
            acc.add(p);
            centre += p.translation();
        }
        weights.push(w);
    }
    let used = acc.len() as usize;
    let motion = Motion::from_s_rr(&acc.s_rr(), acc.len());
    check_motion(&motion, used)?;
    centre /= used as f64;
    let mut normal = Matrix6::zeros();
    let mut rhs = Vector6::zeros();
    for (p, w) in poses.iter().zip(&weights) {
        let Some(w) = w else { continue };
        let r = p.rotation();
        let t = p.translation() - centre;
        normal += jt_m_j(r, w);
        // -J^T W t with J = [-I | R].
        let wt = w * t;
        rhs.fixed_rows_mut::<3>(0).add_assign(&wt);
        rhs.fixed_rows_mut::<3>(3)
            .add_assign(&(-(r.transpose() * wt)));
    }
    let normal = (normal + normal.transpose()) * 0.5;
    let chol = normal.cholesky().ok_or_else(|| {
        CalibrationError::Singular("the weighted normal equations are not positive definite".into())
    })?;
    let x = chol.solve(&rhs);
    let inv = chol.inverse();
    let pivot = Vector3::new(x[0], x[1], x[2]) + centre;
    let tip = Vector3::new(x[3], x[4], x[5]);
    let mut wss = 0.0;
    let mut ss = 0.0;
    for (p, w) in poses.iter().zip(&weights) {
        let Some(w) = w else { continue };
        let res = p.rotation() * tip + p.translation() - pivot;
        wss += res.dot(&(w * res));
        ss += res.norm_squared();
    }
    Ok((
        Solution {
            tip: Point::from_vector(tip),
            pivot: Point::from_vector(pivot),
            unscaled_covariance: (inv + inv.transpose()) * 0.5,
            poses: used,
            sum_squares: ss,
            motion,
        },
        wss,
    ))
}

/// The result of the weighted method: the calibration and the noise it weighted by.
#[derive(Clone, Debug)]
pub struct WeightedFit<W: Frame> {
    /// Tip, pivot, figures; covariance `c (sum J^T Sigma^{-1} J)^{-1}` where `c` is the
    /// weighted residual variance factor (1 when the model is exact).
    pub calibration: Calibration<W>,
    /// The noise model used for the weights.
    pub noise: NoiseModel,
    /// Reweighting iterations done.
    pub iterations: usize,
}

/// Weighted (generalised) least squares with per-pose covariance
/// `s_t^2 I + s_r^2 R_i [tip]x [tip]x^T R_i^T`.
///
/// `noise`: the tracker's noise if known (`--trans-noise`, `--rot-noise`); otherwise it is
/// estimated from the one-step residuals by [`crate::noise::NoiseEstimator`] and
/// re-estimated once after the first weighted solve. Iterates until the tip moves by less
/// than `1e-9` of the tool length (at most 20 times).
pub fn weighted<W: Frame>(
    poses: &[Pose<Tool, W>],
    noise: Option<NoiseModel>,
) -> Result<WeightedFit<W>, CalibrationError> {
    let mut acc = Accumulator::new();
    for p in poses {
        acc.add(p);
    }
    let start = Solution::from_accumulator(&acc)?;
    let mut model = match noise {
        Some(m) => m,
        None => fit_noise(&start, poses).model,
    };
    let mut tip = start.tip.coords;
    let scale = tip.norm().max(1e-300);
    let mut iterations = 0;
    let mut result = None;
    for it in 0..20 {
        iterations = it + 1;
        // A stated noise model is the tracker's; only a fitted split is bounded.
        let share = if noise.is_some() {
            0.0
        } else {
            min_share(poses.len())
        };
        let m = conditioned(&model, &tip, scale, share);
        let (sol, wss) = weighted_solve(poses, |_, p| {
            m.residual_covariance(p.rotation(), &tip).try_inverse()
        })?;
        let moved = (sol.tip.coords - tip).norm();
        tip = sol.tip.coords;
        if it == 0 && noise.is_none() {
            model = fit_noise(&sol_as_ls(&sol, poses)?, poses).model;
        }
        let converged = moved <= 1e-9 * scale && it > 0;
        result = Some((sol, wss));
        if converged {
            break;
        }
    }
    let (sol, wss) = result.expect("at least one iteration");
    let n = sol.poses;
    let dof = (3 * n).saturating_sub(6).max(1) as f64;
    // With a user-given model, trust it (c = 1 when the data agree); with an estimated
    // model the overall scale is re-estimated from the weighted residuals.
    let factor = if noise.is_some() { 1.0 } else { wss / dof };
    let cov = sol.unscaled_covariance * factor;
    let mut stats = ResidualStats::new();
    for p in poses {
        stats.add(&sol.residual(p));
    }
    let mut cal = Calibration::new(sol, &stats);
    set_covariance(&mut cal, &cov);
    Ok(WeightedFit {
        calibration: cal,
        noise: model,
        iterations,
    })
}

/// The share of the residual variance below which neither the translation part nor
/// the rotation part of the weights may fall, at 12 poses or fewer: so few poses
/// cannot split the noise between the two (12 poses often fit all of it to one), and
/// a part fitted as zero would make every weight singular along the other. The bound
/// shrinks as `12 / n` of this beyond 12 poses, where the split is measured (at 200
/// poses a rotation noise of 1 degree on a 200 mm tool is 99.7% of the variance, and
/// weighting by it brings the error from 2.7 to 1.1 times the Cramer-Rao bound).
const MIN_SHARE: f64 = 0.01;

/// The bound on a fitted part's share of the variance at `n` poses ([`MIN_SHARE`]).
fn min_share(n: usize) -> f64 {
    MIN_SHARE * (12.0 / n.max(1) as f64).min(1.0)
}

/// `model` with each part raised to at least `share` of the residual variance it
/// gives at the tip `tip`, and the translation part above a vanishing floor, for
/// noise-free poses.
fn conditioned(model: &NoiseModel, tip: &Vector3<f64>, scale: f64, share: f64) -> NoiseModel {
    let trans = model.trans_sd.powi(2);
    let lever = tip.norm_squared().max(1e-300);
    let rot = model.rot_sd.powi(2) * lever;
    let total = (trans + rot).max(1e-24 * scale * scale);
    let trans = trans.max(share * total);
    let rot = rot.max(share * total);
    NoiseModel {
        trans_sd: trans.sqrt(),
        rot_sd: (rot / lever).sqrt(),
    }
}

/// A one-step least-squares solution carrying `(A^T A)^{-1}` at the given tip's poses;
/// the noise estimator's moment equations need the unweighted `P`.
fn sol_as_ls<W: Frame>(
    sol: &Solution<W>,
    poses: &[Pose<Tool, W>],
) -> Result<Solution<W>, CalibrationError> {
    let (ls, _) = weighted_solve(poses, |_, _| Some(Matrix3::identity()))?;
    Ok(Solution {
        tip: sol.tip,
        pivot: sol.pivot,
        ..ls
    })
}

/// Replaces the covariance blocks of a calibration with a 6x6 covariance of
/// `[pivot; tip]`.
/// Least squares corrected for rotation noise in the regressors (`--method
/// corrected`): the errors-in-variables bias of the one-step method removed.
///
/// The measured rotations are `N_i R_i` with small random rotations `N_i` (`s_r` per
/// axis), so in the eliminated system `tip = -S_RR^-1 S_Rt` the centred rotation sums
/// grow on average by `E[(N - I)^T (N - I)] = 2 s_r^2 I` per pose:
/// `E[S_RR] = S_RR(true) + 2 (n - 1) s_r^2 I`. Against the small `S_RR` of a narrow
/// cone this shrinks the tip towards the origin (0.08 mm at 10 deg, 0.1 deg noise and
/// a 200 mm tool, as large as the noise of 1000 poses); the corrected estimate
/// subtracts the expectation (Fuller, *Measurement Error Models*, 1987, sec. 2.2), with
/// `s_r` from `noise` or else fitted to the residuals ([`crate::NoiseModel`]). The
/// covariance is that of the fitted noise model. The correction is second order in
/// `s_r`, so it changes nothing when rotation noise is negligible.
pub fn corrected<W: Frame>(
    poses: &[Pose<Tool, W>],
    noise: Option<NoiseModel>,
) -> Result<Calibration<W>, CalibrationError> {
    let mut acc = Accumulator::new();
    for p in poses {
        acc.add(p);
    }
    let sol = Solution::from_accumulator(&acc)?;
    let fit = fit_noise(&sol, poses);
    let s_r = noise.map_or(fit.model.rot_sd, |m| m.rot_sd);
    let n = acc.len() as f64;
    let s_rr = acc.s_rr() - Matrix3::identity() * (2.0 * (n - 1.0) * s_r * s_r);
    let chol = s_rr.cholesky().ok_or_else(|| {
        CalibrationError::Singular(
            "the rotation noise is as large as the motion: tilt the tool over a wider cone".into(),
        )
    })?;
    let tip = -chol.solve(acc.s_rt());
    let pivot = acc.mean_rotation() * tip + acc.mean_translation();
    let fixed = Solution {
        tip: Point::from_vector(tip),
        pivot: Point::from_vector(pivot),
        ..sol
    };
    let mut cal = Calibration::with_residuals(fixed, poses);
    set_covariance(&mut cal, &fit.covariance);
    Ok(cal)
}

pub(crate) fn set_covariance<W: Frame>(cal: &mut Calibration<W>, cov: &Matrix6<f64>) {
    cal.tip_covariance = cov.fixed_view::<3, 3>(3, 3).into_owned();
    cal.pivot_covariance = cov.fixed_view::<3, 3>(0, 0).into_owned();
    cal.pivot_tip_covariance = cov.fixed_view::<3, 3>(0, 3).into_owned();
}

/// Draws of [`weighted_bias`], in antithetic pairs: each pair's noise is `+e` and `-e`,
/// so the error that is linear in the noise (the estimate's own scatter) cancels
/// within the pair and the mean holds the bias, which is of second order, with little
/// scatter of its own.
pub const BIAS_DRAWS: usize = 24;

/// The expected errors-in-variables bias of the weighted estimate `calibration` of
/// `poses` under the noise `model` it weighted by, as `[pivot; tip]`, by a parametric
/// bootstrap around the fit: noise-free poses are made from the fitted tip and pivot
/// at the recording's rotations, [`BIAS_DRAWS`] noisy copies are drawn with the fitted
/// noise (seeded, so the same poses give the same figure), and each is solved with that
/// noise. Least squares' closed form ([`crate::robust::rotation_noise_bias`]) does not
/// hold for the weighted solve, whose weights turn with each pose and shrink the bias
/// where they trust the rotation less. `None` without rotation noise or when a copy
/// cannot solve.
pub fn weighted_bias<W: Frame>(
    poses: &[Pose<Tool, W>],
    calibration: &Calibration<W>,
    model: &NoiseModel,
) -> Option<nalgebra::Vector6<f64>> {
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    if model.rot_sd.is_nan() || model.rot_sd <= 0.0 || poses.len() < 3 {
        return None;
    }
    let tip = calibration.tip.coords;
    let pivot = calibration.pivot.coords;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x00B1_A5ED ^ poses.len() as u64);
    let mut normal3 = |sd: f64| {
        Vector3::from_fn(|_, _| {
            let z: f64 = StandardNormal.sample(&mut rng);
            sd * z
        })
    };
    let solve = |copy: &[Pose<Tool, W>]| {
        weighted_solve(copy, |_, p| {
            model.residual_covariance(p.rotation(), &tip).try_inverse()
        })
        .ok()
        .map(|(sol, _)| {
            let mut d = nalgebra::Vector6::zeros();
            d.fixed_rows_mut::<3>(0)
                .copy_from(&(sol.pivot.coords - pivot));
            d.fixed_rows_mut::<3>(3).copy_from(&(sol.tip.coords - tip));
            d
        })
    };
    let mut mean = nalgebra::Vector6::zeros();
    let (mut plus, mut minus) = (
        Vec::with_capacity(poses.len()),
        Vec::with_capacity(poses.len()),
    );
    for _ in 0..BIAS_DRAWS / 2 {
        plus.clear();
        minus.clear();
        for p in poses {
            let r = p.rotation();
            let (turn, shift) = (normal3(model.rot_sd), normal3(model.trans_sd));
            let exact = pivot - r * tip;
            let noisy = |sign: f64| {
                let n = nalgebra::Rotation3::new(turn * sign).into_inner();
                Pose::<Tool, W>::new(n * r, exact + shift * sign).ok()
            };
            plus.push(noisy(1.0)?);
            minus.push(noisy(-1.0)?);
        }
        mean += (solve(&plus)? + solve(&minus)?) / BIAS_DRAWS as f64;
    }
    Some(mean)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Simulation, Tracker};

    #[test]
    fn identity_weights_give_the_one_step_answer() {
        let rec = Simulation {
            poses: 200,
            ..Default::default()
        }
        .generate::<Tracker>();
        let qr = crate::one_step_stacked(&rec.poses).unwrap();
        let (sol, _) = weighted_solve(&rec.poses, |_, _| Some(Matrix3::identity())).unwrap();
        assert!((sol.tip.coords - qr.tip.coords).norm() < 1e-9 * qr.tip.coords.norm());
        assert!(
            (sol.unscaled_covariance - qr.unscaled_covariance).amax()
                < 1e-9 * qr.unscaled_covariance.amax()
        );
    }

    #[test]
    fn weighted_reaches_the_bound_under_rotation_noise() {
        // 0.2 mm and 0.1 deg: the rotation noise dominates at the 200 mm tip.
        let trials = 60;
        let mut sq = 0.0;
        let mut bound = 0.0;
        for seed in 0..trials {
            let rec = Simulation {
                poses: 200,
                rot_noise_deg: 0.1,
                seed: 100 + seed,
                ..Default::default()
            }
            .generate::<Tracker>();
            let fit = weighted(&rec.poses, None).unwrap();
            sq += (fit.calibration.tip.coords - rec.tip.coords).norm_squared();
            bound += crate::crb::tip_bound(
                &rec.poses,
                &rec.tip.coords,
                &NoiseModel::from_degrees(0.2, 0.1),
            )
            .unwrap()
            .trace();
        }
        let ratio = (sq / bound).sqrt();
        // 60 trials: the RMS of a 3D error is known to about +-10%.
        assert!(ratio < 1.15, "RMS / sqrt(trace CRB) = {ratio}");
    }
    /// Under strong rotation noise (1 deg, 3.5 mm at the 200 mm tip, against 0.2 mm of
    /// translation noise) plain least squares is far from the bound: the exact
    /// covariance of its estimate under this model, `P (sum J^T Sigma_i J) P`, puts its
    /// RMS tip error at 1.57 sqrt(trace CRB) on one of these recordings (and the
    /// recordings' own errors higher still, 2.7 over all of them). The weighted
    /// estimate, on the same recordings, must come within 25% of the bound (at this
    /// noise its weights are estimated from residuals that are no longer small, so it
    /// does not quite reach it) and beat plain least squares by at least a fifth: a
    /// weighting that did nothing would give the plain answer, a ratio of exactly 1.
    /// Over 120 recordings each RMS is known to about 4% (3 sd: 11%).
    #[test]
    fn weighted_beats_plain_least_squares_under_strong_rotation_noise() {
        let trials = 120;
        let (mut weighted_sq, mut plain_sq, mut bound) = (0.0, 0.0, 0.0);
        for seed in 0..trials {
            let rec = Simulation {
                poses: 200,
                rot_noise_deg: 1.0,
                seed: 700 + seed,
                ..Default::default()
            }
            .generate::<Tracker>();
            let fit = weighted(&rec.poses, None).unwrap();
            weighted_sq += (fit.calibration.tip.coords - rec.tip.coords).norm_squared();
            let plain = crate::one_step_stacked(&rec.poses).unwrap();
            plain_sq += (plain.tip.coords - rec.tip.coords).norm_squared();
            bound += crate::crb::tip_bound(
                &rec.poses,
                &rec.tip.coords,
                &NoiseModel::from_degrees(0.2, 1.0),
            )
            .unwrap()
            .trace();
        }
        let weighted_ratio = (weighted_sq / bound).sqrt();
        let gain = (plain_sq / weighted_sq).sqrt();
        eprintln!(
            "weighted {weighted_ratio} plain {}",
            (plain_sq / bound).sqrt()
        );
        assert!(
            weighted_ratio < 1.25,
            "weighted RMS / sqrt(trace CRB) = {weighted_ratio}"
        );
        assert!(gain > 1.2, "plain RMS / weighted RMS = {gain}");
    }

    /// With the noise given and translation noise only, the weights are `I / s_t^2`
    /// and the reported covariance is the exact one of least squares, `s_t^2 (A^T
    /// A)^-1` (factor 1): the tip's squared Mahalanobis error is chi-square(3). Over 300
    /// recordings its mean is 3 within three standard deviations (`3 sqrt(6 / 300)`).
    #[test]
    fn a_given_noise_model_gives_the_exact_covariance() {
        let trials = 300;
        let model = NoiseModel::from_degrees(0.2, 0.0);
        let mut sum = 0.0;
        for seed in 0..trials {
            let rec = Simulation {
                poses: 100,
                rot_noise_deg: 0.0,
                seed: 500 + seed,
                ..Default::default()
            }
            .generate::<Tracker>();
            let fit = weighted(&rec.poses, Some(model)).unwrap();
            let e = fit.calibration.tip.coords - rec.tip.coords;
            sum += e.dot(&(fit.calibration.tip_covariance.try_inverse().unwrap() * e));
        }
        let mean = sum / trials as f64;
        let band = 3.0 * (6.0 / trials as f64).sqrt();
        assert!(
            (mean - 3.0).abs() < band,
            "mean m2 {mean}, want 3 +- {band:.2}"
        );
    }

    /// The corrected estimate written plainly: `tip = -(S_RR - 2 (n - 1) s_r^2 I)^-1
    /// S_Rt` from the centred sums, `pivot = Rbar tip + tbar`, on eight noise-free poses
    /// with a (given) rotation noise of 3 degrees, large enough that the correction,
    /// and any error in its count of degrees of freedom, moves the tip by millimetres.
    #[test]
    fn corrected_is_the_plain_formula() {
        let rec = Simulation {
            poses: 8,
            noise: 0.0,
            rot_noise_deg: 0.0,
            seed: 21,
            ..Default::default()
        }
        .generate::<Tracker>();
        let s_r = 3f64.to_radians();
        let c = corrected(&rec.poses, Some(NoiseModel::from_degrees(0.2, 3.0))).unwrap();
        let n = rec.poses.len() as f64;
        let rbar = rec
            .poses
            .iter()
            .map(|p| *p.rotation())
            .sum::<Matrix3<f64>>()
            / n;
        let tbar = rec
            .poses
            .iter()
            .map(|p| *p.translation())
            .sum::<Vector3<f64>>()
            / n;
        let mut s_rr = Matrix3::zeros();
        let mut s_rt = Vector3::zeros();
        for p in &rec.poses {
            let d = p.rotation() - rbar;
            s_rr += d.transpose() * d;
            s_rt += d.transpose() * (p.translation() - tbar);
        }
        let m = s_rr - Matrix3::identity() * (2.0 * (n - 1.0) * s_r * s_r);
        let tip = -(m.try_inverse().unwrap() * s_rt);
        let pivot = rbar * tip + tbar;
        assert!(
            (c.tip.coords - tip).norm() < 1e-9 * tip.norm(),
            "{:?} vs {tip:?}",
            c.tip
        );
        assert!((c.pivot.coords - pivot).norm() < 1e-9 * pivot.norm());
        // The correction matters here: it moves the tip by millimetres from the plain
        // answer, which on noise-free poses is the truth.
        assert!((tip - rec.tip.coords).norm() > 1.0);
    }
}
