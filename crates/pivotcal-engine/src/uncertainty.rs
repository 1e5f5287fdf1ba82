//! The reported covariance: what the recording shows of its own error (the block
//! jackknife of `pivotcal_core::jackknife`), plus, when the caller states it, the
//! tracker's systematic error that no recording shows (`pivotcal_core::accuracy`).

use crate::report::UncertaintyReport;
use nalgebra::{Matrix3, Matrix6, Vector3};
use pivotcal_core::accuracy::{Accuracy, AccuracySums};
use pivotcal_core::jackknife::{BlockCovariance, TimeBlocks, MIN_GROUPS};
use pivotcal_core::{Calibration, Frame, NoiseModel, Pose, Tool, Warning};

/// The sums one streaming pass adds for the uncertainty.
#[derive(Clone, Debug)]
pub(crate) struct UncertaintyPass {
    blocks: TimeBlocks,
    accuracy: Option<AccuracySums>,
}

impl UncertaintyPass {
    /// Starts the pass for a solve of inverse normal matrix `p` and tip `tip` over a
    /// source of `total` records.
    pub(crate) fn new(
        total: usize,
        p: &Matrix6<f64>,
        tip: &Vector3<f64>,
        accuracy: Option<Accuracy>,
    ) -> Self {
        UncertaintyPass {
            blocks: TimeBlocks::new(total, p),
            accuracy: accuracy.map(|_| AccuracySums::new(*tip)),
        }
    }

    /// Adds a pose of the solve (input index `i`) with its residual.
    #[inline]
    pub(crate) fn add(&mut self, i: usize, r: &Matrix3<f64>, e: &Vector3<f64>) {
        self.blocks.add(i, r, e);
        if let Some(a) = &mut self.accuracy {
            a.add(r);
        }
    }

    /// Poses added.
    pub(crate) fn len(&self) -> u64 {
        self.blocks.len()
    }

    /// Combines with the pass over the part that follows.
    pub(crate) fn merge(&mut self, other: &Self) {
        self.blocks.merge(&other.blocks);
        if let (Some(a), Some(b)) = (&mut self.accuracy, &other.accuracy) {
            a.merge(b);
        }
    }

    /// Replaces the calibration's covariance (inverse normal matrix `p`) by the honest
    /// one, with its description.
    ///
    /// `bias` is the expected errors-in-variables bias of the least-squares answer
    /// under the fitted rotation noise: a jackknife measures the answer's scatter, not
    /// its offset, so the bias's outer product is added (the mean squared error), as
    /// the noise model's covariance adds it.
    pub(crate) fn apply<W: Frame>(
        &self,
        cal: &mut Calibration<W>,
        p: &Matrix6<f64>,
        accuracy: Option<Accuracy>,
        bias: Option<nalgebra::Vector6<f64>>,
    ) -> UncertaintyReport {
        let jk = p.try_inverse().and_then(|n| self.blocks.finish(&n));
        let mut sys = match (&self.accuracy, accuracy) {
            (Some(a), Some(acc)) => Some(a.covariance(acc, p)),
            _ => None,
        };
        with_bias(&mut sys, bias, jk.as_ref());
        install(cal, jk, sys, accuracy)
    }
}

/// Adds the outer product of the expected bias to what is added to the jackknife,
/// where the bias is a noticeable part of the jackknife's scatter (a quarter of its
/// tip's RMS or more): below that it changes no ellipsoid that matters, and on the
/// few-group jackknife of strongly correlated poses it only widens an ellipsoid that
/// is already wide.
fn with_bias(
    sys: &mut Option<Matrix6<f64>>,
    bias: Option<nalgebra::Vector6<f64>>,
    jk: Option<&BlockCovariance>,
) {
    let (Some(b), Some(jk)) = (bias, jk) else {
        return;
    };
    let scatter = jk.covariance.fixed_view::<3, 3>(3, 3).trace().sqrt();
    if b.fixed_rows::<3>(3).norm() >= 0.25 * scatter {
        let bb = b * b.transpose();
        *sys = Some(sys.map_or(bb, |s| s + bb));
    }
}

/// The honest covariance of a solve held in memory: the poses in time order with their
/// input indices, those of the solve marked, weighted by `noise` for a weighted solve;
/// `bias` as for [`UncertaintyPass::apply`].
pub(crate) fn in_memory<W: Frame>(
    cal: &mut Calibration<W>,
    poses: &[(usize, Pose<Tool, W>)],
    total: usize,
    noise: Option<&NoiseModel>,
    accuracy: Option<Accuracy>,
    bias: Option<nalgebra::Vector6<f64>>,
) -> UncertaintyReport {
    let tip = cal.tip.coords;
    let pivot = cal.pivot.coords;
    let weight =
        |r: &Matrix3<f64>| noise.and_then(|m| m.residual_covariance(r, &tip).try_inverse());
    let rows = poses.iter().map(|(i, p)| {
        let r = *p.rotation();
        (*i, r, r * tip + p.translation() - pivot, weight(&r))
    });
    let jk = pivotcal_core::jackknife::block_covariance(rows, total.max(1));
    let mut sys = accuracy.and_then(|acc| {
        let mut normal = Matrix6::zeros();
        let mut sums = AccuracySums::new(tip);
        for (_, p) in poses {
            normal += jt_j(p.rotation());
            sums.add(p.rotation());
        }
        normal.try_inverse().map(|p| sums.covariance(acc, &p))
    });
    with_bias(&mut sys, bias, jk.as_ref());
    install(cal, jk, sys, accuracy)
}

/// `J^T J` of one pose, `J = [-I | R]`.
pub(crate) fn jt_j(r: &Matrix3<f64>) -> Matrix6<f64> {
    let mut m = Matrix6::identity();
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-r));
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-r.transpose()));
    m.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(r.transpose() * r));
    m
}

/// The description of a covariance that is the solve's own (least squares or a noise
/// model), with the tracker's accuracy added when given.
pub(crate) fn model<W: Frame>(
    cal: &mut Calibration<W>,
    method: &'static str,
    sys: Option<Matrix6<f64>>,
    accuracy: Option<Accuracy>,
) -> UncertaintyReport {
    if let Some(s) = sys {
        add(cal, &s);
    }
    UncertaintyReport {
        method,
        groups: None,
        correlation_poses: None,
        dof: cal.dof,
        tracker_accuracy: accuracy.map(|a| a.rms),
        tracker_kind: accuracy.map(|a| a.kind.name()),
        covers: covers(accuracy),
    }
}

fn install<W: Frame>(
    cal: &mut Calibration<W>,
    jk: Option<BlockCovariance>,
    sys: Option<Matrix6<f64>>,
    accuracy: Option<Accuracy>,
) -> UncertaintyReport {
    let Some(jk) = jk else {
        return model(cal, "noise-model", sys, accuracy);
    };
    let c = &jk.covariance;
    cal.pivot_covariance = c.fixed_view::<3, 3>(0, 0).into_owned();
    cal.pivot_tip_covariance = c.fixed_view::<3, 3>(0, 3).into_owned();
    cal.tip_covariance = c.fixed_view::<3, 3>(3, 3).into_owned();
    cal.dof = jk.dof;
    if let Some(s) = sys {
        add(cal, &s);
    }
    if jk.stretches < MIN_GROUPS as f64 {
        cal.warnings.push(Warning::CorrelatedPoses {
            poses: cal.poses_used,
            correlation_poses: jk.correlation_poses,
        });
    }
    UncertaintyReport {
        method: "block-jackknife",
        groups: Some(jk.groups),
        correlation_poses: Some(jk.correlation_poses),
        dof: cal.dof,
        tracker_accuracy: accuracy.map(|a| a.rms),
        tracker_kind: accuracy.map(|a| a.kind.name()),
        covers: covers(accuracy),
    }
}

fn add<W: Frame>(cal: &mut Calibration<W>, s: &Matrix6<f64>) {
    cal.pivot_covariance += s.fixed_view::<3, 3>(0, 0);
    cal.pivot_tip_covariance += s.fixed_view::<3, 3>(0, 3);
    cal.tip_covariance += s.fixed_view::<3, 3>(3, 3);
}

fn covers(accuracy: Option<Accuracy>) -> &'static str {
    match accuracy {
        Some(_) => "this recording's noise and the tracker's stated accuracy",
        None => "this recording's noise only, not the tracker's systematic error (give the tracker's accuracy to include it)",
    }
}

/// The honest covariance of a several-divot solve, from the jackknife of the joint
/// solve (`pivotcal_core::jackknife::multi_pivot_covariance`), with the tracker's
/// accuracy when given. Returns the description and the covariance of `[tip; pivot_0;
/// ...]` (the least-squares one when the jackknife cannot be formed).
pub(crate) fn multi_pivot<W: Frame>(
    cal: &mut Calibration<W>,
    mp: &pivotcal_core::segment::MultiPivot<W>,
    poses: &[Pose<Tool, W>],
    accuracy: Option<Accuracy>,
) -> (UncertaintyReport, nalgebra::DMatrix<f64>) {
    let k = mp.pivots.len();
    let visits: Vec<pivotcal_core::jackknife::Visit> = mp
        .segments
        .iter()
        .map(|seg| {
            let rows = poses[seg.first..=seg.last]
                .iter()
                .map(|p| {
                    let r = *p.rotation();
                    (r, r * mp.tip + p.translation() - mp.pivots[seg.pivot])
                })
                .collect();
            (seg.pivot, rows)
        })
        .collect();
    let least_squares = || {
        let mut c = nalgebra::DMatrix::zeros(3 + 3 * k, 3 + 3 * k);
        c.view_mut((0, 0), (3, 3)).copy_from(&mp.tip_covariance());
        for i in 0..k {
            let t = mp.pivot_tip_covariance(i);
            c.view_mut((3 + 3 * i, 0), (3, 3)).copy_from(&t);
            c.view_mut((0, 3 + 3 * i), (3, 3)).copy_from(&t.transpose());
            for j in 0..k {
                c.view_mut((3 + 3 * i, 3 + 3 * j), (3, 3))
                    .copy_from(&mp.pivot_covariance(i, j));
            }
        }
        c
    };
    let jk = pivotcal_core::jackknife::multi_pivot_covariance(&visits, k);
    let (mut cov, report) = match jk {
        Some(jk) => {
            cal.dof = jk.dof;
            (
                jk.covariance,
                UncertaintyReport {
                    method: "block-jackknife",
                    groups: Some(jk.groups),
                    correlation_poses: Some(jk.correlation_poses),
                    dof: jk.dof,
                    tracker_accuracy: accuracy.map(|a| a.rms),
                    tracker_kind: accuracy.map(|a| a.kind.name()),
                    covers: covers(accuracy),
                },
            )
        }
        None => (
            least_squares(),
            UncertaintyReport {
                method: "joint-least-squares",
                groups: None,
                correlation_poses: None,
                dof: cal.dof,
                tracker_accuracy: accuracy.map(|a| a.rms),
                tracker_kind: accuracy.map(|a| a.kind.name()),
                covers: covers(accuracy),
            },
        ),
    };
    if let Some(acc) = accuracy {
        let tip = profiled_accuracy(mp, poses, acc);
        let mut t = cov.view((0, 0), (3, 3)).into_owned();
        t += tip;
        cov.view_mut((0, 0), (3, 3)).copy_from(&t);
        // A constant error moves every pivot alike.
        for i in 0..3 * k {
            for j in 0..3 * k {
                if i % 3 == j % 3 {
                    cov[(3 + i, 3 + j)] += acc.constant_variance();
                }
            }
        }
    }
    cal.tip_covariance = cov.fixed_view::<3, 3>(0, 0).into_owned();
    cal.pivot_covariance = cov.fixed_view::<3, 3>(3, 3).into_owned();
    cal.pivot_tip_covariance = cov.fixed_view::<3, 3>(3, 0).into_owned();
    (report, cov)
}

/// The tip covariance a tracker of accuracy `accuracy` adds to a several-divot
/// solve (the model of `pivotcal_core::accuracy`, for the profiled tip solve).
fn profiled_accuracy<W: Frame>(
    mp: &pivotcal_core::segment::MultiPivot<W>,
    poses: &[Pose<Tool, W>],
    accuracy: Accuracy,
) -> Matrix3<f64> {
    let sd = accuracy.gradient_sd();
    let mut cov = Matrix3::zeros();
    for j in 0..3 {
        for l in j..3 {
            let mut e = Matrix3::zeros();
            e[(j, l)] = 1.0;
            e[(l, j)] = 1.0;
            let var = if j == l { sd * sd } else { sd * sd / 2.0 };
            let mut u = Vector3::zeros();
            for seg in &mp.segments {
                let rbar = mp.mean_rotations[seg.pivot];
                for p in &poses[seg.first..=seg.last] {
                    let r = p.rotation();
                    u -= (r - rbar).transpose() * (e * (r * mp.tip));
                }
            }
            let d = mp.tip_unscaled * u;
            cov += d * d.transpose() * var;
        }
    }
    cov
}
