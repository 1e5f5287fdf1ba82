//! [`sigma3`] (`--robust sigma3`): PLUS / IGSIO's rule of dropping equation rows beyond
//! three standard deviations.

use super::shared::{outlier_list, RobustFit};
use crate::accumulator::Accumulator;
use crate::error::CalibrationError;
use crate::figures::ResidualStats;
use crate::frame::{Frame, Tool};
use crate::motion::Motion;
use crate::noise::NoiseModel;
use crate::point::Point;
use crate::pose::Pose;
use crate::solution::{check_motion, Calibration, Solution};
use crate::warning::{RejectionRule, Warning};
use crate::weighted::set_covariance;
use nalgebra::{DMatrix, DVector, Matrix6, Vector3};

/// PLUS / IGSIO's iterative 3-sigma rejection of equation rows (`--robust sigma3`),
/// reproduced for users who compare with PLUS. Each pose gives three rows of
/// `[R_i | -I] [tip; pivot] = -t_i`; after each solve, rows with `|d - mean(d)| >= 3 *
/// stdev(d)` (population standard deviation over the remaining rows) are removed, until
/// none is or at most 8 rows remain (then PLUS fails, and so do we). PLUS solves by
/// LSQR; we solve the same least-squares problem by QR. A pose with any row removed is
/// reported as an outlier; the tip and pivot are PLUS's (from the remaining rows).
pub fn sigma3<W: Frame>(poses: &[Pose<Tool, W>]) -> Result<RobustFit<W>, CalibrationError> {
    let n = poses.len();
    let (rows, x, p_inv, iterations) = reject_rows(poses)?;
    let mut used = vec![0u8; n];
    for &k in &rows {
        used[k / 3] += 1;
    }
    let inliers: Vec<bool> = used.iter().map(|&c| c == 3).collect();
    let tip = Vector3::new(x[0], x[1], x[2]);
    let pivot = Vector3::new(x[3], x[4], x[5]);
    // Reorder PLUS's [tip; pivot] covariance to ours, [pivot; tip].
    let mut p6 = Matrix6::zeros();
    for i in 0..6 {
        for j in 0..6 {
            p6[((i + 3) % 6, (j + 3) % 6)] = p_inv[(i, j)];
        }
    }
    let mut acc = Accumulator::new();
    let mut stats = ResidualStats::new();
    let mut rss_rows = 0.0;
    for &k in &rows {
        let (a, b) = equation_row(poses, k);
        let v: f64 = (0..6).map(|c| a[c] * x[c]).sum::<f64>() - b;
        rss_rows += v * v;
    }
    for (p, &u) in poses.iter().zip(&inliers) {
        if u {
            acc.add(p);
            stats.add(&(p.rotation() * tip + p.translation() - pivot));
        }
    }
    let motion = Motion::from_s_rr(&acc.s_rr(), acc.len());
    check_motion(&motion, acc.len() as usize)?;
    let variance = rss_rows / (rows.len() as f64 - 6.0);
    let sol = Solution {
        tip: Point::from_vector(tip),
        pivot: Point::from_vector(pivot),
        unscaled_covariance: p6,
        poses: acc.len() as usize,
        sum_squares: stats.sum_squares(),
        motion,
    };
    let mut cal = Calibration::new(sol, &stats);
    set_covariance(&mut cal, &(p6 * variance));
    let outliers = outlier_list(&inliers);
    let rule = (!outliers.is_empty()).then_some(RejectionRule::Sigma3);
    if let Some(rule) = &rule {
        cal.warnings.push(Warning::Rejected {
            rejected: outliers.len(),
            total: n,
            rule: rule.clone(),
        });
    }
    Ok(RobustFit {
        calibration: cal,
        outliers,
        rule,
        threshold: None,
        noise: NoiseModel {
            trans_sd: variance.sqrt(),
            rot_sd: 0.0,
        },
        iterations,
    })
}

/// Equation row `k` (pose `k / 3`, coordinate `k % 3`) of `[R_i | -I] [tip; pivot] =
/// -t_i`: its six coefficients and its right-hand side.
fn equation_row<W: Frame>(poses: &[Pose<Tool, W>], k: usize) -> ([f64; 6], f64) {
    let p = &poses[k / 3];
    let c = k % 3;
    let r = p.rotation();
    let mut a = [0.0; 6];
    a[0] = r[(c, 0)];
    a[1] = r[(c, 1)];
    a[2] = r[(c, 2)];
    a[3 + c] = -1.0;
    (a, -p.translation()[c])
}

/// PLUS's rejection loop: solve on the remaining rows, drop those beyond three
/// standard deviations, until none is dropped. Returns the rows kept, the solution
/// `[tip; pivot]`, its unscaled covariance `(R^T R)^-1` and the solves made.
#[allow(clippy::type_complexity)]
fn reject_rows<W: Frame>(
    poses: &[Pose<Tool, W>],
) -> Result<(Vec<usize>, DVector<f64>, DMatrix<f64>, usize), CalibrationError> {
    const MIN_ROWS: usize = 8;
    const MULTIPLIER: f64 = 3.0;
    let n = poses.len();
    let mut rows: Vec<usize> = (0..3 * n).collect();
    let mut iterations = 0;
    loop {
        iterations += 1;
        if rows.len() <= MIN_ROWS {
            return Err(CalibrationError::NoConsensus(format!(
                "PLUS's 3-sigma rejection left only {} equations (it needs more than {MIN_ROWS})",
                rows.len()
            )));
        }
        let (a, b, x, r6) = solve_rows(poses, &rows)?;
        let d = &a * &x - &b;
        let m = d.len() as f64;
        let mean = d.sum() / m;
        let sd = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / m).sqrt();
        let keep: Vec<usize> = rows
            .iter()
            .zip(d.iter())
            .filter(|(_, &v)| (v - mean).abs() < MULTIPLIER * sd)
            .map(|(&k, _)| k)
            .collect();
        if keep.len() == rows.len() {
            let rinv = r6
                .solve_upper_triangular(&DMatrix::identity(6, 6))
                .ok_or_else(|| CalibrationError::Singular("triangular inverse failed".into()))?;
            let p_inv = &rinv * rinv.transpose();
            return Ok((rows, x, p_inv, iterations));
        }
        rows = keep;
    }
}

/// One least-squares solve of the given rows by QR (where PLUS uses LSQR): the system
/// `a`, `b`, its solution and the triangular factor; refused when rank-deficient.
#[allow(clippy::type_complexity)]
fn solve_rows<W: Frame>(
    poses: &[Pose<Tool, W>],
    rows: &[usize],
) -> Result<(DMatrix<f64>, DVector<f64>, DVector<f64>, DMatrix<f64>), CalibrationError> {
    let mut a = DMatrix::zeros(rows.len(), 6);
    let mut b = DVector::zeros(rows.len());
    for (i, &k) in rows.iter().enumerate() {
        let (ar, br) = equation_row(poses, k);
        for c in 0..6 {
            a[(i, c)] = ar[c];
        }
        b[i] = br;
    }
    let qr = a.clone().qr();
    let r6 = qr.r();
    if r6
        .diagonal()
        .iter()
        .any(|d| d.abs() < 1e-12 * r6.diagonal().amax())
    {
        return Err(CalibrationError::Singular(
            "PLUS's rows left a rank-deficient system".into(),
        ));
    }
    let qtb = qr.q().transpose() * &b;
    let x = r6
        .solve_upper_triangular(&qtb)
        .ok_or_else(|| CalibrationError::Singular("triangular solve failed".into()))?;
    Ok((a, b, x, r6))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Simulation, Tracker};

    #[test]
    fn sigma3_rejects_rows_like_plus() {
        let mut rec = Simulation {
            poses: 100,
            seed: 2,
            ..Default::default()
        }
        .generate::<Tracker>();
        // One gross outlier in x only: PLUS drops that row (and so that pose).
        let p = rec.poses[10];
        rec.poses[10] = Pose::new(
            *p.rotation(),
            p.translation() + Vector3::new(25.0, 0.0, 0.0),
        )
        .unwrap();
        let fit = sigma3(&rec.poses).unwrap();
        assert!(fit.outliers.contains(&10));
        assert!((fit.calibration.tip.coords - rec.tip.coords).norm() < 0.5);
    }
}
