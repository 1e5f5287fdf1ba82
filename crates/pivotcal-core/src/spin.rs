//! Spin calibration: the shaft direction in the tool frame, and the tip frame.
//!
//! Spinning the tool about its own shaft (tip in the divot, shaft held still) leaves the
//! shaft's tracker-frame direction `R_i a` constant, so `(R_i - Rbar) a = 0`: the shaft
//! `a` is the eigenvector of `S_RR = sum (R_i - Rbar)^T (R_i - Rbar)` with the smallest
//! eigenvalue (the direction [`crate::motion::Motion`] calls unobservable when refusing a
//! pivot recording). With rotation noise, that eigenvalue is the noise energy; by
//! first-order perturbation of the eigenvector the covariance of `a` is
//! `sigma^2 sum_k v_k v_k^T / lambda_k` over the two other eigenpairs, with
//! `sigma^2 = lambda_min / (2 (n - 2))`: noise moves `R_i a` in two directions, and
//! of the `2n` components the mean takes two and the fitted direction two more.
//!
//! The tip frame follows PLUS (`vtkIGSIOPivotCalibrationAlgo::DoPivotCalibration`):
//! origin at the tip, Z along the shaft pointing from the tool towards the tip, Y = Z x
//! (tool X) (or Z x (tool Y) when X is within 20 degrees of the shaft), X = Y x Z.

use crate::accumulator::Accumulator;
use crate::error::CalibrationError;
use crate::frame::{Frame, Tool};
use crate::pose::Pose;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// The frame at the tool's tip with Z along the shaft.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct Tip;
impl Frame for Tip {
    const NAME: &'static str = "Tip";
}

/// The shaft direction and how well it is known.
#[derive(Clone, Debug, PartialEq)]
pub struct Shaft {
    /// Unit shaft direction in the tool frame (sign: towards the tip when a tip is
    /// given, else largest component positive).
    pub direction: Vector3<f64>,
    /// Covariance of `direction` (unitless, radians squared across the shaft).
    pub covariance: Matrix3<f64>,
    /// RMS angular uncertainty of the direction (degrees).
    pub sd_deg: f64,
    /// RMS spin seen about the shaft (degrees): small values mean a poor estimate.
    pub spin_deg: f64,
}

/// The shaft from poses of a spin about it. Refuses when the poses barely rotate.
pub fn shaft<W: Frame>(
    poses: &[Pose<Tool, W>],
    tip: Option<&Vector3<f64>>,
) -> Result<Shaft, CalibrationError> {
    let n = poses.len();
    if n < 3 {
        return Err(CalibrationError::TooFewPoses {
            found: n,
            needed: 3,
        });
    }
    let mut acc = Accumulator::<W>::new();
    for p in poses {
        acc.add(p);
    }
    let eig = SymmetricEigen::new(acc.s_rr());
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let lmin = eig.eigenvalues[order[0]].max(0.0);
    let spin = (eig.eigenvalues[order[1]].max(0.0) / n as f64).sqrt();
    if spin.to_degrees() < 1.0 {
        return Err(CalibrationError::SameOrientation {
            poses: n,
            spread_deg: spin.to_degrees(),
            limit_deg: 1.0,
        });
    }
    let mut a: Vector3<f64> = eig.eigenvectors.column(order[0]).into_owned();
    let flip = match tip {
        Some(t) => a.dot(t) < 0.0,
        None => a[a.iamax()] < 0.0,
    };
    if flip {
        a = -a;
    }
    let sigma2 = lmin / (2.0 * (n as f64 - 2.0));
    let mut cov = Matrix3::zeros();
    for &k in &order[1..] {
        let v = eig.eigenvectors.column(k);
        cov += v * v.transpose() * (sigma2 / eig.eigenvalues[k]);
    }
    Ok(Shaft {
        direction: a,
        sd_deg: cov.trace().max(0.0).sqrt().to_degrees(),
        covariance: cov,
        spin_deg: spin.to_degrees(),
    })
}

/// The tip frame: a pose mapping tip-frame coordinates to tool coordinates (PLUS's
/// `StylusTipToStylus`), origin at `tip`, Z along `shaft` (or along `tip` when no shaft
/// is known, as PLUS does). Compose it with a tracker pose to get the tip's pose.
pub fn tip_transform(tip: &Vector3<f64>, shaft: Option<&Vector3<f64>>) -> Option<Pose<Tip, Tool>> {
    let z = match shaft {
        Some(s) => *s,
        None => *tip,
    };
    let z = z.try_normalize(1e-12)?;
    let z = if z.dot(tip) < 0.0 { -z } else { z };
    let x_axis = Vector3::x();
    let y = if z.dot(&x_axis).abs() < 20f64.to_radians().cos() {
        z.cross(&x_axis)
    } else {
        z.cross(&Vector3::y())
    }
    .normalize();
    let x = y.cross(&z).normalize();
    let r = Matrix3::from_columns(&[x, y, z]);
    Pose::new(r, *tip).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Simulation, Tracker};

    #[test]
    fn shaft_of_a_pure_spin_with_honest_error() {
        // Spin only (cone 0): the shaft is the tip direction of the simulation.
        let trials = 100;
        let mut sq = 0.0;
        let mut predicted = 0.0;
        for seed in 0..trials {
            let rec = Simulation {
                poses: 100,
                cone_deg: 0.0,
                rot_noise_deg: 0.1,
                seed,
                ..Default::default()
            }
            .generate::<Tracker>();
            let truth = rec.tip.coords.normalize();
            let s = shaft(&rec.poses, Some(&rec.tip.coords)).unwrap();
            sq += (s.direction - truth).norm_squared();
            predicted += s.covariance.trace();
        }
        let ratio = (sq / predicted).sqrt();
        assert!(
            (0.8..1.25).contains(&ratio),
            "actual/predicted error {ratio}"
        );
    }

    /// With a handful of poses the noise estimate's degrees of freedom matter: of the
    /// `2n` components of the directions `R_i a` the mean takes two and the fitted shaft
    /// two more, so the smallest eigenvalue holds `2 (n - 2) s_r^2`. Five poses a
    /// recording (4 degrees of freedom, where `n - 1` would claim 8 and `n` 10), 4000
    /// recordings: the predicted scatter's sum has a relative sd of about 1%, the
    /// observed one's about 1.6% (each squared error is chi-square(2)/2), so 0.9-1.1 is
    /// over 5 sd, and a divisor off by a pose (ratio 4/3 or 5/3) is far outside.
    #[test]
    fn shaft_error_of_five_poses_is_honest() {
        let trials = 4000;
        let mut sq = 0.0;
        let mut predicted = 0.0;
        for seed in 0..trials {
            let rec = Simulation {
                poses: 5,
                cone_deg: 0.0,
                rot_noise_deg: 0.1,
                seed: 10_000 + seed,
                ..Default::default()
            }
            .generate::<Tracker>();
            let truth = rec.tip.coords.normalize();
            let s = shaft(&rec.poses, Some(&rec.tip.coords)).unwrap();
            sq += (s.direction - truth).norm_squared();
            predicted += s.covariance.trace();
        }
        let ratio = sq / predicted;
        assert!(
            (0.9..1.1).contains(&ratio),
            "actual/predicted squared error {ratio}"
        );
    }

    #[test]
    fn tip_frame_puts_z_on_the_shaft_and_the_origin_on_the_tip() {
        let tip = Vector3::new(12.5, -7.25, 198.0);
        let t = tip_transform(&tip, None).unwrap();
        let origin = t.transform_point(&crate::Point::origin());
        assert!((origin.coords - tip).norm() < 1e-12);
        let z = t.rotation().column(2);
        assert!((z - tip.normalize()).norm() < 1e-12);
        assert!((t.rotation().determinant() - 1.0).abs() < 1e-12);
    }

    /// The spin reported is the RMS of the rotation matrices about their mean,
    /// `sqrt(mean((cos a - mean cos)^2 + (sin a - mean sin)^2))` for a pure spin by the
    /// angles `a` about the shaft (here 41 angles evenly in +-20 degrees, noise-free):
    /// the eigenvalue of `S_RR` across the shaft, per pose.
    #[test]
    fn spin_is_the_rms_of_the_turn_about_the_shaft() {
        let base = nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 1.1);
        let angles: Vec<f64> = (0..41).map(|i| (-20.0 + i as f64).to_radians()).collect();
        let poses: Vec<Pose<Tool, Tracker>> = angles
            .iter()
            .map(|&a| {
                let r = base * nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), a);
                Pose::from_rotation(&r, Vector3::new(5.0, 6.0, 7.0)).unwrap()
            })
            .collect();
        let n = angles.len() as f64;
        let mc = angles.iter().map(|a| a.cos()).sum::<f64>() / n;
        let ms = angles.iter().map(|a| a.sin()).sum::<f64>() / n;
        let var = angles
            .iter()
            .map(|a| (a.cos() - mc).powi(2) + (a.sin() - ms).powi(2))
            .sum::<f64>()
            / n;
        let s = shaft(&poses, None).unwrap();
        let expect = var.sqrt().to_degrees();
        assert!(
            (s.spin_deg - expect).abs() < 1e-9 * expect,
            "{} vs {expect}",
            s.spin_deg
        );
        assert!(
            (s.direction - Vector3::z()).norm() < 1e-9,
            "{:?}",
            s.direction
        );
    }
}
