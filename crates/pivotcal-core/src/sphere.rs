//! The published comparison methods that fit a sphere to the tool's positions
//! (`--method two-step`, `--method sphere`).
//!
//! While the tip rests in the divot, the tool origin `t_i` stays at distance `|tip|`
//! from the pivot, so the translations lie on a sphere about it. Both methods find the
//! pivot from the translations alone, then the tip as the mean of
//! `R_i^T (pivot - t_i)`:
//!
//! - **algebraic two-step** (Yaniv, *Which pivot calibration?*, Proc. SPIE 9415,
//!   941527, 2015, "ATS"): the sphere by linear least squares,
//!   `2 t_i . p + (rho^2 - |p|^2) = |t_i|^2`;
//! - **sphere fitting** (Yaniv 2015 "SF"; scikit-surgerycalibration's
//!   `pivot_calibration_sphere_fit`): the geometric fit `min sum (|t_i - p| - rho)^2`,
//!   here by Gauss–Newton from the algebraic fit (scikit-surgerycalibration starts
//!   scipy's `least_squares` from the mean translation and radius 0).
//!
//! They ignore the rotations while finding the pivot, so on a small cap of the sphere
//! (a small cone) the centre is poorly determined and the algebraic fit is biased; the
//! validation table (`docs/accuracy.md`) shows it. The covariance they report is the
//! one-step formula applied to their residuals (neither method defines its own).

use crate::error::CalibrationError;
use crate::figures::ResidualStats;
use crate::frame::{Frame, Tool};
use crate::motion::Motion;
use crate::point::Point;
use crate::pose::Pose;
use crate::solution::{check_motion, Calibration, Solution};
use crate::Accumulator;
use nalgebra::{Matrix4, Vector3, Vector4};

/// Which sphere method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SphereMethod {
    /// Algebraic (linear) sphere fit, Yaniv's ATS.
    TwoStep,
    /// Geometric sphere fit, Yaniv's SF.
    Geometric,
}

/// Algebraic sphere fit of points: centre and radius. Points are centred first.
fn algebraic_sphere(
    points: &[Vector3<f64>],
    centre0: &Vector3<f64>,
) -> Option<(Vector3<f64>, f64)> {
    let mut ata = Matrix4::zeros();
    let mut atb = Vector4::zeros();
    for p in points {
        let q = p - centre0;
        let a = Vector4::new(2.0 * q.x, 2.0 * q.y, 2.0 * q.z, 1.0);
        ata += a * a.transpose();
        atb += a * q.norm_squared();
    }
    let x = ata.cholesky()?.solve(&atb);
    let c = Vector3::new(x[0], x[1], x[2]);
    let rho2 = x[3] + c.norm_squared();
    Some((c + centre0, rho2.max(0.0).sqrt()))
}

/// Gauss–Newton refinement of the geometric sphere fit.
fn geometric_sphere(
    points: &[Vector3<f64>],
    mut c: Vector3<f64>,
    mut rho: f64,
) -> (Vector3<f64>, f64) {
    for _ in 0..50 {
        let mut jtj = Matrix4::zeros();
        let mut jtr = Vector4::zeros();
        for p in points {
            let d = p - c;
            let len = d.norm();
            if len == 0.0 {
                continue;
            }
            let r = len - rho;
            let u = d / len;
            let j = Vector4::new(-u.x, -u.y, -u.z, -1.0);
            jtj += j * j.transpose();
            jtr += j * r;
        }
        let Some(ch) = jtj.cholesky() else { break };
        let step = ch.solve(&(-jtr));
        c += Vector3::new(step[0], step[1], step[2]);
        rho += step[3];
        if step.norm() <= 1e-12 * rho.abs().max(1.0) {
            break;
        }
    }
    (c, rho)
}

/// Calibrates by a sphere fit to the translations (see the module documentation).
pub fn sphere_fit<W: Frame>(
    poses: &[Pose<Tool, W>],
    method: SphereMethod,
) -> Result<Calibration<W>, CalibrationError> {
    let mut acc = Accumulator::<W>::new();
    for p in poses {
        acc.add(p);
    }
    let motion = Motion::from_s_rr(&acc.s_rr(), acc.len());
    check_motion(&motion, poses.len())?;
    let points: Vec<Vector3<f64>> = poses.iter().map(|p| *p.translation()).collect();
    let mean = *acc.mean_translation();
    let (mut c, mut rho) = algebraic_sphere(&points, &mean).ok_or_else(|| {
        CalibrationError::Singular("the translations do not determine a sphere".into())
    })?;
    if method == SphereMethod::Geometric {
        (c, rho) = geometric_sphere(&points, c, rho);
    }
    let _ = rho;
    let mut tip = Vector3::zeros();
    for p in poses {
        tip += p.rotation().transpose() * (c - p.translation());
    }
    tip /= poses.len() as f64;
    // Report with the one-step covariance formula at this tip and pivot.
    let ls = Solution::from_accumulator(&acc)?;
    let sol = Solution {
        tip: Point::from_vector(tip),
        pivot: Point::from_vector(c),
        ..ls
    };
    let mut stats = ResidualStats::new();
    for p in poses {
        stats.add(&sol.residual(p));
    }
    Ok(Calibration::new(sol, &stats))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Simulation, Tracker};

    #[test]
    fn both_find_the_simulated_tip_with_a_wide_cone() {
        let rec = Simulation {
            poses: 1000,
            cone_deg: 45.0,
            rot_noise_deg: 0.0,
            ..Default::default()
        }
        .generate::<Tracker>();
        for m in [SphereMethod::TwoStep, SphereMethod::Geometric] {
            let cal = sphere_fit(&rec.poses, m).unwrap();
            let err = (cal.tip.coords - rec.tip.coords).norm();
            assert!(err < 0.5, "{m:?}: {err}");
            assert!((cal.pivot.coords - rec.pivot.coords).norm() < 0.5);
        }
    }

    #[test]
    fn noise_free_sphere_is_exact() {
        let rec = Simulation {
            poses: 50,
            noise: 0.0,
            rot_noise_deg: 0.0,
            ..Default::default()
        }
        .generate::<Tracker>();
        for m in [SphereMethod::TwoStep, SphereMethod::Geometric] {
            let cal = sphere_fit(&rec.poses, m).unwrap();
            assert!((cal.tip.coords - rec.tip.coords).norm() < 1e-6, "{m:?}");
        }
    }
    /// The geometric fit is the minimum of `sum (|t_i - p| - rho)^2`: at its pivot,
    /// with `rho` the mean distance (the best radius for that centre), the gradient
    /// `sum (d_i - rho) u_i` over the unit vectors `u_i` from the pivot vanishes, to
    /// rounding (1e-6 of `sum |d_i - rho|`). On a 15 degree cap with 1 mm noise the
    /// algebraic fit weights each residual by `d_i + rho`, so it is off that minimum by
    /// the order of noise / radius (5e-3 at 200 mm; asked: over 1e-4).
    #[test]
    fn the_geometric_pivot_is_where_the_distance_residuals_balance() {
        let rec = Simulation {
            poses: 300,
            cone_deg: 15.0,
            noise: 1.0,
            rot_noise_deg: 0.0,
            seed: 4,
            ..Default::default()
        }
        .generate::<Tracker>();
        let imbalance = |m: SphereMethod| {
            let c = sphere_fit(&rec.poses, m).unwrap().pivot.coords;
            let d: Vec<f64> = rec
                .poses
                .iter()
                .map(|p| (p.translation() - c).norm())
                .collect();
            let rho = d.iter().sum::<f64>() / d.len() as f64;
            let mut g = Vector3::zeros();
            let mut total = 0.0;
            for (p, &di) in rec.poses.iter().zip(&d) {
                g += (p.translation() - c) / di * (di - rho);
                total += (di - rho).abs();
            }
            g.norm() / total
        };
        let geometric = imbalance(SphereMethod::Geometric);
        assert!(geometric < 1e-6, "geometric: {geometric}");
        let algebraic = imbalance(SphereMethod::TwoStep);
        assert!(algebraic > 1e-4, "algebraic: {algebraic}");
    }

    /// The algebraic fit is exact for exact points, also on a small cap far from the
    /// centre (where the points' mean, the working origin, is 48 from the centre): 200
    /// points within 30 degrees of +z on the sphere of radius 50 about (10, -20, 30).
    #[test]
    fn algebraic_fit_of_a_cap_is_exact() {
        let centre = Vector3::new(10.0, -20.0, 30.0);
        let points: Vec<Vector3<f64>> = (0..200)
            .map(|k| {
                let f = k as f64;
                let theta = 30f64.to_radians() * ((f + 0.5) / 200.0).sqrt();
                let phi = 2.399_963 * f;
                centre
                    + Vector3::new(
                        theta.sin() * phi.cos(),
                        theta.sin() * phi.sin(),
                        theta.cos(),
                    ) * 50.0
            })
            .collect();
        let mean = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
        let (c, rho) = algebraic_sphere(&points, &mean).unwrap();
        assert!((c - centre).norm() < 1e-8, "{c:?}");
        assert!((rho - 50.0).abs() < 1e-8, "{rho}");
    }
}
