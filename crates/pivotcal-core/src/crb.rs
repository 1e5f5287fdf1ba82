//! The Cramér–Rao bound on the tip: no unbiased estimator can do better.
//!
//! Under the noise model of [`crate::NoiseModel`] (translation noise `s_t`, rotation noise
//! `s_r` in the tracker frame), each pose's residual `R_i tip + t_i - pivot` is Gaussian
//! with covariance `Sigma_i = s_t^2 I + s_r^2 [R_i tip]x [R_i tip]x^T`. Treating each
//! pose's true rotation as a nuisance parameter observed with noise `s_r` and
//! marginalising it (the Gaussian Schur complement) leaves the Fisher information of
//! `[pivot; tip]`
//!
//! ```text
//! F = sum_i J_i^T Sigma_i^{-1} J_i,   J_i = [-I | R_i],
//! ```
//!
//! and the bound on the tip is the tip block of `F^{-1}` (the pivot is a nuisance too).
//! This is the yardstick of the validation table (`docs/accuracy.md`) and of
//! `pivotcal plan`. Kay, *Fundamentals of Statistical Signal Processing: Estimation
//! Theory* (1993), ch. 3 (CRB of the general Gaussian linear model).

use crate::frame::{Frame, Tool};
use crate::noise::{jt_m_j, NoiseModel};
use crate::pose::Pose;
use nalgebra::{Matrix3, Matrix6, Rotation3, Unit, Vector3};

/// Fisher information of `[pivot; tip]` from a set of rotations, the tip and the noise.
pub fn fisher_information<'a>(
    rotations: impl IntoIterator<Item = &'a Matrix3<f64>>,
    tip: &Vector3<f64>,
    noise: &NoiseModel,
) -> Matrix6<f64> {
    let mut f = Matrix6::zeros();
    for r in rotations {
        let sigma = noise.residual_covariance(r, tip);
        if let Some(w) = sigma.try_inverse() {
            f += jt_m_j(r, &w);
        }
    }
    (f + f.transpose()) * 0.5
}

/// The Cramér–Rao bound of the tip (3x3 covariance, tool frame) for these poses, with
/// the true tip and noise. `None` when the poses do not determine the tip.
pub fn tip_bound<W: Frame>(
    poses: &[Pose<Tool, W>],
    tip: &Vector3<f64>,
    noise: &NoiseModel,
) -> Option<Matrix3<f64>> {
    let f = fisher_information(poses.iter().map(|p| p.rotation()), tip, noise);
    let inv = f.try_inverse()?;
    Some(inv.fixed_view::<3, 3>(3, 3).into_owned())
}

/// A planned recording: what `pivotcal plan` asks before anyone records.
///
/// The motion is the one [`crate::Simulation`] makes and users are told to make: the
/// shaft tilted uniformly over a cone of half-angle `cone_deg` about the vertical and
/// spun about itself uniformly within `±spin_deg`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Design {
    /// Number of poses.
    pub poses: usize,
    /// Cone half-angle (degrees).
    pub cone_deg: f64,
    /// Spin about the shaft (degrees, each side).
    pub spin_deg: f64,
    /// Distance from the tool origin to the tip (input units).
    pub tool_length: f64,
    /// The tracker's noise.
    pub noise: NoiseModel,
}

/// Golden-angle increment for the deterministic quadrature of the cone.
const GOLDEN_ANGLE: f64 = 2.399_963_229_728_653;

impl Design {
    /// The expected Fisher information of one pose, averaged over the motion by a
    /// deterministic quadrature (a Fibonacci lattice on the spherical cap times a
    /// uniform grid of spin angles). Deterministic, so `plan` always says the same.
    pub fn information_per_pose(&self) -> Matrix6<f64> {
        let rotations = self.rotations();
        fisher_information(rotations.iter(), &self.tip(), &self.noise) / rotations.len() as f64
    }

    /// The tip of the design in the tool frame: along the shaft, `tool_length` from
    /// the origin.
    pub fn tip(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, self.tool_length)
    }

    /// The quadrature's rotations of the motion (a Fibonacci lattice on the spherical
    /// cap times a uniform grid of spin angles), each standing for an equal share of
    /// the poses.
    pub fn rotations(&self) -> Vec<Matrix3<f64>> {
        let directions = 600;
        let spins = 12;
        let shaft = Unit::new_normalize(Vector3::z());
        let base = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let cos_max = self.cone_deg.to_radians().cos();
        let mut rotations = Vec::with_capacity(directions * spins);
        for k in 0..directions {
            let cos_theta = 1.0 - (k as f64 + 0.5) / directions as f64 * (1.0 - cos_max);
            let theta = cos_theta.clamp(-1.0, 1.0).acos();
            let phi = k as f64 * GOLDEN_ANGLE;
            let axis = Unit::new_normalize(Vector3::new(phi.cos(), phi.sin(), 0.0));
            let tilt = Rotation3::from_axis_angle(&axis, theta);
            for j in 0..spins {
                let frac = if spins > 1 {
                    (j as f64 + 0.5) / spins as f64 * 2.0 - 1.0
                } else {
                    0.0
                };
                let spin = Rotation3::from_axis_angle(&shaft, frac * self.spin_deg.to_radians());
                rotations.push((tilt * base * spin).into_inner());
            }
        }
        rotations
    }

    /// The tip's covariance from a tracker of accuracy `accuracy` alone
    /// ([`crate::accuracy`]): the same for any number of poses of this motion.
    pub fn accuracy_tip_covariance(
        &self,
        accuracy: crate::accuracy::Accuracy,
    ) -> Option<Matrix3<f64>> {
        crate::accuracy::tip_covariance(&self.rotations(), self.tip(), accuracy)
    }

    /// The bound on the tip covariance for `poses` poses (expected information).
    pub fn tip_bound(&self) -> Option<Matrix3<f64>> {
        let f = self.information_per_pose() * self.poses as f64;
        let inv = f.try_inverse()?;
        Some(inv.fixed_view::<3, 3>(3, 3).into_owned())
    }

    /// `sqrt(trace(CRB))`: the smallest achievable RMS 3D tip error (input units).
    pub fn tip_rms_bound(&self) -> Option<f64> {
        self.tip_bound().map(|c| c.trace().max(0.0).sqrt())
    }

    /// The smallest number of poses whose bound reaches `target_rms` (the bound falls as
    /// `1/sqrt(n)`, so this is exact for the expected information).
    pub fn poses_for(&self, target_rms: f64) -> Option<usize> {
        let one = Design { poses: 1, ..*self }.tip_rms_bound()?;
        if target_rms.is_nan() || target_rms <= 0.0 {
            return None;
        }
        let n = (one / target_rms).powi(2).ceil();
        if n.is_finite() && n < 1e12 {
            Some((n as usize).max(3))
        } else {
            None
        }
    }

    /// The smallest cone half-angle (degrees, up to 80) whose bound with this design's
    /// number of poses reaches `target_rms`; `None` when even 80 degrees does not.
    pub fn cone_for(&self, target_rms: f64) -> Option<f64> {
        let at = |cone: f64| {
            Design {
                cone_deg: cone,
                ..*self
            }
            .tip_rms_bound()
            .unwrap_or(f64::INFINITY)
        };
        let (mut lo, mut hi) = (0.5, 80.0);
        if at(hi) > target_rms {
            return None;
        }
        if at(lo) <= target_rms {
            return Some(lo);
        }
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if at(mid) <= target_rms {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn design(n: usize, cone: f64, rot_deg: f64) -> Design {
        Design {
            poses: n,
            cone_deg: cone,
            spin_deg: 180.0,
            tool_length: 200.0,
            noise: NoiseModel::from_degrees(0.2, rot_deg),
        }
    }

    #[test]
    fn bound_with_translation_noise_is_the_least_squares_covariance() {
        // Independent computation: with Sigma = s^2 I the bound is s^2 (A^T A)^{-1},
        // which the QR of the stacked system gives without forming any information.
        let rec = crate::Simulation {
            poses: 60,
            rot_noise_deg: 0.0,
            ..Default::default()
        }
        .generate::<crate::Tracker>();
        let tip = rec.tip.coords;
        let qr = crate::one_step_stacked(&rec.poses).unwrap();
        let expected = qr.unscaled_covariance.fixed_view::<3, 3>(3, 3) * 0.04;
        let got = tip_bound(&rec.poses, &tip, &NoiseModel::from_degrees(0.2, 0.0)).unwrap();
        assert!(
            (got - expected).amax() < 1e-9 * expected.amax(),
            "{got} vs {expected}"
        );
        // Scaling laws of the expected bound: 1/sqrt(n) in poses, linear in s_t.
        let a = design(100, 30.0, 0.0).tip_rms_bound().unwrap();
        let b = design(400, 30.0, 0.0).tip_rms_bound().unwrap();
        assert!((a / b - 2.0).abs() < 1e-9);
        let mut d = design(100, 30.0, 0.0);
        d.noise.trans_sd = 0.4;
        assert!((d.tip_rms_bound().unwrap() / a - 2.0).abs() < 1e-9);
    }

    #[test]
    fn expected_bound_matches_simulated_recordings() {
        // The quadrature of the motion against the bound of actual simulated motions.
        let d = Design {
            tool_length: (12.5f64.powi(2) + 7.25f64.powi(2) + 198.0f64.powi(2)).sqrt(),
            ..design(2000, 30.0, 0.05)
        };
        let rec = crate::Simulation {
            poses: 2000,
            rot_noise_deg: 0.0,
            ..Default::default()
        }
        .generate::<crate::Tracker>();
        let sim = tip_bound(&rec.poses, &rec.tip.coords, &d.noise)
            .unwrap()
            .trace()
            .sqrt();
        let planned = d.tip_rms_bound().unwrap();
        assert!((sim / planned - 1.0).abs() < 0.05, "{sim} vs {planned}");
    }

    #[test]
    fn rotation_noise_and_small_cones_raise_the_bound() {
        let base = design(100, 30.0, 0.0).tip_rms_bound().unwrap();
        assert!(design(100, 30.0, 0.1).tip_rms_bound().unwrap() > 1.2 * base);
        assert!(design(100, 10.0, 0.0).tip_rms_bound().unwrap() > 2.0 * base);
    }

    #[test]
    fn plan_inverts_the_bound() {
        let d = design(100, 30.0, 0.03);
        let target = 0.05;
        let n = d.poses_for(target).unwrap();
        assert!(Design { poses: n, ..d }.tip_rms_bound().unwrap() <= target);
        assert!(Design { poses: n - 1, ..d }.tip_rms_bound().unwrap() > target);
        let cone = d.cone_for(0.1).unwrap();
        let at = Design {
            cone_deg: cone,
            ..d
        }
        .tip_rms_bound()
        .unwrap();
        assert!((at - 0.1).abs() < 1e-3, "{cone} {at}");
    }
}
