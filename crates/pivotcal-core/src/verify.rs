//! Is a stored calibration still good? A short recording in a divot (a few seconds of
//! pivoting, or a hold) against the stored tip: how far the tip has moved, with its
//! confidence interval, and a verdict against a tolerance.
//!
//! With the stored tip `t0`, each pose's measured point is `p_i = R_i t0 + t_i`. If the
//! tip is now `t0 + d` and the divot at `c`, then `p_i = c - R_i d` up to the tracker's
//! noise. Two ways to read `d` off a recording:
//!
//! - **By rotation** (any recording): centring removes the unknown divot,
//!   `p_i - mean(p) = -(R_i - mean(R)) d`, the one-step system with the stored tip as
//!   origin. Its information about `d` is `S_RR / sigma^2`: a direction of the tool frame
//!   is *observed* when the poses turned it (by at least [`OBSERVED_DEG`] RMS), and `d`
//!   is estimated in the span of the observed directions only. A pivoting recording
//!   observes all three; a hold with the hand wobbling about one axis observes the two
//!   across it; a still hold observes none (a moved tip and a moved divot look alike).
//! - **Against the stored divot** ([`Stored::pivot`], when the recording is made in the
//!   divot the calibration was made in and that divot has not moved in the pivot's
//!   frame): `p_i - c = -R_i d` observes every direction from a single pose, so a still
//!   hold tells the whole change.
//!
//! The covariance of the estimate is the recording's, `sigma^2 (S_RR)^+` (sigma from
//! its residuals) or `sigma^2 / n I`, plus the stored calibration's, where it is known.
//! The confidence region of `d` at `level` is the ellipsoid `(x - d)^T C^+ (x - d) <=
//! k F(k, dof)` in the `k` observed directions; the interval of `|d|` is the nearest and
//! farthest point of that ellipsoid from the origin, so it covers the true change at
//! least `level` of the time, and "changed" (the nearest point beyond the tolerance)
//! is said of an unchanged tip at most `1 - level` of the time.

use crate::accumulator::Accumulator;
use crate::frame::Frame;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use statrs::distribution::{ContinuousCDF, FisherSnedecor};

/// A tool-frame direction counts as observed by a recording's rotation when the poses
/// turned it by at least this RMS angle (degrees): the angle below which a calibration
/// is refused as rotation about a single axis.
pub const OBSERVED_DEG: f64 = crate::motion::REFUSE_AXIS_DEG;

/// The stored calibration, as far as it is known.
#[derive(Clone, Debug, PartialEq)]
pub struct Stored {
    /// The stored tip, tool frame.
    pub tip: Vector3<f64>,
    /// Its covariance, when the stored file holds one (`None`: taken as exact).
    pub tip_covariance: Option<Matrix3<f64>>,
    /// The stored divot and its covariance, for a check against the same divot.
    pub pivot: Option<(Vector3<f64>, Option<Matrix3<f64>>)>,
}

/// What the check is asked.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    /// The largest change that still counts as unchanged (input units), if any.
    pub tolerance: Option<f64>,
    /// Confidence level of the interval and the verdict (0.95).
    pub level: f64,
    /// Read the change against the stored divot ([`Stored::pivot`]).
    pub same_divot: bool,
    /// The tracker's stated accuracy, to include its systematic error in the change's
    /// uncertainty ([`Systematic`]); `None` leaves it out.
    pub tracker_accuracy: Option<crate::accuracy::Accuracy>,
    /// Whether the stored calibration's covariance already includes the tracker's
    /// accuracy (its file says so), so its part is not added again.
    pub stored_includes_accuracy: bool,
}

impl Default for Request {
    fn default() -> Self {
        Request {
            tolerance: None,
            level: 0.95,
            same_divot: false,
            tracker_accuracy: None,
            stored_includes_accuracy: false,
        }
    }
}

/// How the change was read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Mode {
    /// From the rotation of the poses (the divot unknown).
    Rotation,
    /// Against the stored divot.
    SameDivot,
}

/// The verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Verdict {
    /// The whole confidence interval is within the tolerance, every direction observed.
    Unchanged,
    /// The nearest point of the confidence region is beyond the tolerance (or, with no
    /// tolerance, away from zero): the tip has moved, with confidence.
    Changed,
    /// No tolerance was given and the region includes no change.
    NoChangeDetected,
    /// Neither can be said; [`Check::reasons`] says why.
    CannotTell,
}

/// Why a verdict cannot be given.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Reason {
    /// The recording did not turn these tool-frame directions: a change along them
    /// moves the measured point as a moved divot would.
    Unobserved {
        /// Unit tool-frame directions.
        directions: Vec<[f64; 3]>,
        /// The RMS rotation each saw (degrees).
        rotation_deg: Vec<f64>,
    },
    /// The confidence interval reaches across the tolerance.
    Straddles {
        /// Lower end of the interval.
        lower: f64,
        /// Upper end.
        upper: f64,
        /// The tolerance.
        tolerance: f64,
    },
}

/// A direction the recording observes, with the change's standard deviation along it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observed {
    /// Unit tool-frame direction.
    pub direction: [f64; 3],
    /// The RMS rotation it saw (degrees; for the same-divot check, that of the
    /// rotation estimate).
    pub rotation_deg: f64,
    /// Standard deviation of the change along it (input units).
    pub sd: f64,
}

/// The answer.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    /// How the change was read.
    pub mode: Mode,
    /// The estimated change of the tip, tool frame (its component in the observed
    /// directions).
    pub change: Vector3<f64>,
    /// `|change|`.
    pub distance: f64,
    /// The confidence interval of the true change's length (in the observed
    /// directions), at [`Request::level`].
    pub interval: (f64, f64),
    /// Covariance of `change` (observed directions only; zero across the others).
    pub covariance: Matrix3<f64>,
    /// The observed directions.
    pub observed: Vec<Observed>,
    /// The verdict.
    pub verdict: Verdict,
    /// Why a verdict could not be given, or what limits it (an unobserved direction
    /// under a "changed" verdict).
    pub reasons: Vec<Reason>,
    /// The tracker's noise from the residuals: standard deviation per coordinate.
    pub noise_sd: f64,
    /// Degrees of freedom of that noise estimate.
    pub dof: usize,
    /// Poses used.
    pub poses: usize,
    /// Whether the stored tip's covariance was known (and included).
    pub stored_covariance: bool,
    /// The tracker's accuracy included in the covariance, if any.
    pub tracker_accuracy: Option<crate::accuracy::Accuracy>,
    /// The tolerance and level asked for.
    pub tolerance: Option<f64>,
    /// The confidence level.
    pub level: f64,
}

/// The tracker's systematic error, for a check that includes it: the stated accuracy,
/// the sums over the check's poses that carry it to the change (those of
/// [`crate::accuracy`], about the stored tip), and whether the stored calibration's
/// covariance already holds its own part.
///
/// Two recordings of one tool each absorb the tracker's error over the part of its
/// volume they sweep into their answer, so an unchanged tip measured twice differs by
/// both errors. The check's part comes from its own poses through the check's own
/// estimator; the stored calibration's recording is not at hand, so its part is that
/// of a typical pivot recording of the stored tip
/// ([`crate::accuracy::typical_covariance`]), unless the stored covariance includes it
/// already. The two are added as if independent, which is the larger sum when the
/// recordings sweep different parts of the volume and an upper bound when they share one.
#[derive(Clone, Debug)]
pub struct Systematic {
    /// The tracker's stated accuracy.
    pub accuracy: crate::accuracy::Accuracy,
    /// The check's poses' sums, started at the stored tip, in the check's frame.
    pub sums: crate::accuracy::AccuracySums,
    /// Whether the stored tip's (and pivot's) covariance already includes the
    /// tracker's accuracy (the file says so): then it is not added again.
    pub stored_included: bool,
}

impl Systematic {
    /// The covariance of the change the tracker's accuracy adds, for a check read in
    /// `mode` with the unscaled covariance `unscaled` of its estimator.
    fn covariance(
        &self,
        mode: Mode,
        unscaled: &Matrix3<f64>,
        rbar: &Matrix3<f64>,
        t0: &Vector3<f64>,
        stored_pivot: bool,
    ) -> Matrix3<f64> {
        let n = self.sums.len() as f64;
        let sd = self.accuracy.gradient_sd();
        let vbar = self.sums.sum_v() / n.max(1.0);
        // The check's estimate of the change moves with the gradient's symmetric part S
        // by `unscaled * sum (R_i - c Rbar)^T S (v_i - c vbar)` (c = 1 when the divot is
        // centred away, 0 against the stored divot); one term per entry of S.
        let centred = mode == Mode::Rotation;
        let effect = |j: usize, l: usize| -> Vector3<f64> {
            let mut u = self.sums.column(j, l);
            if centred {
                u -= rbar.transpose().column(j) * vbar[l] * n;
            }
            u
        };
        let mut cov = Matrix3::zeros();
        for j in 0..3 {
            for l in j..3 {
                let (u, var) = if j == l {
                    (effect(j, l), sd * sd)
                } else {
                    (effect(j, l) + effect(l, j), sd * sd / 2.0)
                };
                let dx = unscaled * u;
                cov += dx * dx.transpose() * var;
            }
        }
        // Against the stored divot the constant part of the error moves the measured
        // point from it too.
        if !centred {
            cov += rbar.transpose() * rbar * self.accuracy.constant_variance();
        }
        if !self.stored_included {
            if let Some(c) = crate::accuracy::typical_covariance(*t0, self.accuracy) {
                // The change is `x - t0`, and against the stored divot `x` moves with
                // the stored pivot by `Rbar^T`.
                let mut j = nalgebra::Matrix3x6::zeros();
                j.fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&(-Matrix3::identity()));
                if !centred && stored_pivot {
                    j.fixed_view_mut::<3, 3>(0, 0).copy_from(&rbar.transpose());
                }
                cov += j * c * j.transpose();
            }
        }
        cov
    }
}

/// Why the check cannot run.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum VerifyError {
    /// Too few poses for a noise estimate.
    #[error("{poses} pose(s): at least 3 are needed to tell a change from the noise")]
    TooFewPoses {
        /// Poses found.
        poses: usize,
    },
    /// The same-divot check needs the stored divot.
    #[error("the stored calibration holds no pivot, so the divot cannot be compared")]
    NoStoredPivot,
    /// No residual degrees of freedom, or no noise at all.
    #[error("the residuals leave no degrees of freedom to estimate the noise")]
    NoNoiseEstimate,
}

/// `k F(k, dof)` at `level`: the squared radius of a `k`-dimensional confidence
/// ellipsoid with an estimated variance.
fn radius_squared(k: usize, dof: usize, level: f64) -> f64 {
    match FisherSnedecor::new(k as f64, dof as f64) {
        Ok(f) => k as f64 * f.inverse_cdf(level),
        Err(_) => f64::INFINITY,
    }
}

/// The nearest and farthest distance from the origin of the ellipsoid
/// `sum_j (x_j - c_j)^2 / s_j <= r2` (coordinates along its axes, `s_j` the variances).
pub fn interval_of_length(c: &[f64], s: &[f64], r2: f64) -> (f64, f64) {
    let g = |mu: f64| -> f64 {
        c.iter()
            .zip(s)
            .map(|(c, s)| s * c * c / ((s + mu) * (s + mu)))
            .sum()
    };
    let point = |mu: f64| -> f64 {
        c.iter()
            .zip(s)
            .map(|(c, s)| (mu * c / (s + mu)).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let centre_q: f64 = c.iter().zip(s).map(|(c, s)| c * c / s).sum();
    let norm_c = c.iter().map(|c| c * c).sum::<f64>().sqrt();
    let s_max = s.iter().cloned().fold(0.0, f64::max);
    if !(r2.is_finite() && s_max > 0.0) {
        return (0.0, f64::INFINITY);
    }
    let bisect = |mut lo: f64, mut hi: f64, increasing: bool| -> f64 {
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if (g(mid) > r2) == increasing {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        0.5 * (lo + hi)
    };
    // Nearest: 0 inside, else mu > 0 with g(mu) = r2 (g falls from centre_q to 0).
    let lower = if centre_q <= r2 {
        0.0
    } else {
        let mut hi = s_max;
        while g(hi) > r2 {
            hi *= 2.0;
        }
        point(bisect(0.0, hi, false))
    };
    // Farthest: mu < -s_max with g(mu) = r2 (g rises from 0 at -inf towards the pole
    // at -s_max). When the centre has no component along the longest axis there is no
    // pole: if g stays below r2 up to -s_max, the farthest point has mu = -s_max and
    // leaves the centre along that axis by what the constraint allows.
    let longest = |s: f64| s >= s_max * (1.0 - 1e-12);
    let along_longest: f64 = c
        .iter()
        .zip(s)
        .filter(|(_, s)| longest(**s))
        .map(|(c, _)| c * c)
        .sum();
    let bound = norm_c + (r2 * s_max).sqrt();
    let at_pole: f64 = c
        .iter()
        .zip(s)
        .filter(|(_, s)| !longest(**s))
        .map(|(c, s)| s * c * c / ((s_max - s) * (s_max - s)))
        .sum();
    let upper = if along_longest <= 1e-24 * (1.0 + norm_c * norm_c) && at_pole <= r2 {
        let others: f64 = c
            .iter()
            .zip(s)
            .filter(|(_, s)| !longest(**s))
            .map(|(c, s)| (c * s_max / (s_max - s)).powi(2))
            .sum();
        (others + s_max * (r2 - at_pole)).sqrt()
    } else {
        let mut lo = -2.0 * s_max - 1.0;
        while g(lo) > r2 {
            lo *= 2.0;
        }
        point(bisect(lo, -s_max * (1.0 + 1e-9), true)).min(bound)
    };
    (lower, upper.max(lower))
}

/// Checks the stored tip against the poses summed in `acc` (tool poses in the frame of
/// the stored pivot when `request.same_divot`).
pub fn check<W: Frame>(
    acc: &Accumulator<W>,
    stored: &Stored,
    request: &Request,
) -> Result<Check, VerifyError> {
    check_with(acc, stored, request, None, None)
}

/// [`check`] with, where given, the recording's own covariance of the change and the
/// degrees of freedom of its radius (the block jackknife of the recording, where its
/// poses are not independent) instead of `sigma^2 (S_RR)^-1`, and the tracker's
/// systematic error (`systematic`) included in the change's covariance.
pub fn check_with<W: Frame>(
    acc: &Accumulator<W>,
    stored: &Stored,
    request: &Request,
    recording: Option<(Matrix3<f64>, usize)>,
    systematic: Option<&Systematic>,
) -> Result<Check, VerifyError> {
    let n = acc.len() as usize;
    if n < 3 {
        return Err(VerifyError::TooFewPoses { poses: n });
    }
    let nf = n as f64;
    let s_rr = acc.s_rr();
    let s_rr = (s_rr + s_rr.transpose()) * 0.5;
    let rbar = *acc.mean_rotation();
    let turns = Turns::of(&s_rr, nf);
    let fit = if request.same_divot {
        same_divot_change(acc, stored, &turns, nf)?
    } else {
        rotation_change(acc, &s_rr, stored.tip, &turns)
    };
    if fit.dof == 0 || fit.ssr <= 0.0 {
        return Err(VerifyError::NoNoiseEstimate);
    }
    let sigma2 = fit.ssr / fit.dof as f64;
    // The observed subspace's projector.
    let projector: Matrix3<f64> = fit.dirs.iter().map(|(v, _)| v * v.transpose()).sum();
    let (cov, dof) = change_covariance(
        &fit, stored, &projector, &rbar, sigma2, recording, systematic,
    );
    let k = fit.dirs.len();
    let (c_axes, s_axes, observed) = observed_region(&cov, &fit);
    let r2 = radius_squared(k.max(1), dof, request.level);
    let interval = if k == 0 {
        (0.0, f64::INFINITY)
    } else {
        interval_of_length(&c_axes, &s_axes, r2)
    };
    let mut reasons = Vec::new();
    if k < 3 {
        if let Some(reason) = unobserved_reason(fit.mode, &turns, nf) {
            reasons.push(reason);
        }
    }
    let verdict = verdict_of(k, interval, request.tolerance, &mut reasons);
    Ok(Check {
        mode: fit.mode,
        distance: fit.change.norm(),
        change: fit.change,
        interval,
        covariance: cov,
        observed,
        verdict,
        reasons,
        noise_sd: sigma2.sqrt(),
        dof,
        poses: n,
        stored_covariance: stored.tip_covariance.is_some(),
        tracker_accuracy: systematic.map(|s| s.accuracy),
        tolerance: request.tolerance,
        level: request.level,
    })
}

/// How the recording turned: the axes of its rotation scatter `S_RR`, largest first,
/// and which of them turned enough to observe the tip along — the two modes and the
/// reasons all read them.
struct Turns {
    eig: SymmetricEigen<f64, nalgebra::U3>,
    order: [usize; 3],
    rotation_deg: Vec<f64>,
    observed_idx: Vec<usize>,
}

impl Turns {
    /// Decomposes the symmetrised `S_RR` of `nf` poses.
    fn of(s_rr: &Matrix3<f64>, nf: f64) -> Turns {
        let eig = SymmetricEigen::new(*s_rr);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let rotation_deg: Vec<f64> = order
            .iter()
            .map(|&i| (eig.eigenvalues[i].max(0.0) / nf).sqrt().to_degrees())
            .collect();
        let min_lambda = nf * OBSERVED_DEG.to_radians().powi(2);
        let observed_idx: Vec<usize> = order
            .iter()
            .copied()
            .filter(|&i| eig.eigenvalues[i] >= min_lambda)
            .collect();
        Turns {
            eig,
            order,
            rotation_deg,
            observed_idx,
        }
    }
}

/// The change of the tip one mode measures, before its covariance: the mode, the
/// change, its covariance per unit noise variance, the residual sum of squares with
/// its degrees of freedom, and the directions observed with their rotation.
struct ChangeFit {
    mode: Mode,
    change: Vector3<f64>,
    unscaled: Matrix3<f64>,
    ssr: f64,
    dof: usize,
    dirs: Vec<(Vector3<f64>, f64)>,
}

/// Against the stored divot (`same_divot`): the point the tip rests at, compared with
/// the stored pivot, so every direction is observed even by a still hold.
fn same_divot_change<W: Frame>(
    acc: &Accumulator<W>,
    stored: &Stored,
    turns: &Turns,
    nf: f64,
) -> Result<ChangeFit, VerifyError> {
    let n = acc.len() as usize;
    let s_rt = *acc.s_rt();
    let s_tt = acc.s_tt();
    let rbar = *acc.mean_rotation();
    let tbar = *acc.mean_translation();
    let (c, _) = stored.pivot.as_ref().ok_or(VerifyError::NoStoredPivot)?;
    // Minimise sum |R_i x + t_i - c|^2 over x (= t0 + d): n x + sum R_i^T (t_i - c)
    // = 0, with sum R_i^T t_i = s_rt + n Rbar^T tbar.
    let sum_rt_t = s_rt + rbar.transpose() * tbar * nf;
    let x = -(sum_rt_t - rbar.transpose() * c * nf) / nf;
    let sum_tt = s_tt + nf * tbar.norm_squared();
    let ssr = nf * x.norm_squared() + 2.0 * x.dot(&sum_rt_t) + sum_tt
        - 2.0 * c.dot(&(rbar * x * nf + tbar * nf))
        + nf * c.norm_squared();
    let dirs: Vec<(Vector3<f64>, f64)> = turns
        .order
        .iter()
        .zip(&turns.rotation_deg)
        .map(|(&i, &deg)| (turns.eig.eigenvectors.column(i).into_owned(), deg))
        .collect();
    Ok(ChangeFit {
        mode: Mode::SameDivot,
        change: x - stored.tip,
        unscaled: Matrix3::identity() / nf,
        ssr: ssr.max(0.0),
        dof: (3 * n).saturating_sub(3),
        dirs,
    })
}

/// By rotation alone: the tip's change along the directions the recording turned
/// about, solving `S_RR d = g` there only (the others leave it unobserved).
fn rotation_change<W: Frame>(
    acc: &Accumulator<W>,
    s_rr: &Matrix3<f64>,
    t0: Vector3<f64>,
    turns: &Turns,
) -> ChangeFit {
    let n = acc.len() as usize;
    let s_rt = *acc.s_rt();
    let s_tt = acc.s_tt();
    // S_RR d = g with g = -s_rt - S_RR t0, solved in the observed directions.
    let g = -s_rt - s_rr * t0;
    let mut d = Vector3::zeros();
    let mut p = Matrix3::zeros();
    let mut dirs = Vec::new();
    for (&i, &deg) in turns.order.iter().zip(&turns.rotation_deg) {
        if !turns.observed_idx.contains(&i) {
            continue;
        }
        let v = turns.eig.eigenvectors.column(i).into_owned();
        let l = turns.eig.eigenvalues[i];
        d += v * (v.dot(&g) / l);
        p += v * v.transpose() / l;
        dirs.push((v, deg));
    }
    let x = t0 + d;
    let ssr = x.dot(&(s_rr * x)) + 2.0 * x.dot(&s_rt) + s_tt;
    ChangeFit {
        mode: Mode::Rotation,
        change: d,
        unscaled: p,
        ssr: ssr.max(0.0),
        dof: (3 * n).saturating_sub(3 + dirs.len()),
        dirs,
    }
}

/// The change's covariance in the observed directions, with its degrees of freedom:
/// the recording's own (or `sigma^2` times the unscaled one), plus the stored
/// calibration's and the tracker's systematic error where known.
fn change_covariance(
    fit: &ChangeFit,
    stored: &Stored,
    projector: &Matrix3<f64>,
    rbar: &Matrix3<f64>,
    sigma2: f64,
    recording: Option<(Matrix3<f64>, usize)>,
    systematic: Option<&Systematic>,
) -> (Matrix3<f64>, usize) {
    let mode = fit.mode;
    let (mut cov, dof) = match recording {
        Some((c, d)) if d > 0 => (projector * c * projector.transpose(), d),
        _ => (fit.unscaled * sigma2, fit.dof),
    };
    if let Some(c0) = stored.tip_covariance {
        let c0 = projector * c0 * projector.transpose();
        cov += match (mode, &stored.pivot) {
            // Against the stored divot: the stored tip's and divot's errors both enter,
            // correlated in a way the stored file does not hold; 2 (C_tip + Rbar^T C_pivot
            // Rbar) bounds their sum whatever the correlation.
            (Mode::SameDivot, Some((_, Some(cp)))) => (c0 + rbar.transpose() * cp * rbar) * 2.0,
            _ => c0,
        };
    } else if let (Mode::SameDivot, Some((_, Some(cp)))) = (mode, &stored.pivot) {
        cov += rbar.transpose() * cp * rbar;
    }
    if let Some(sys) = systematic {
        let c = sys.covariance(
            mode,
            &fit.unscaled,
            rbar,
            &stored.tip,
            stored.pivot.is_some(),
        );
        cov += projector * c * projector.transpose();
    }
    ((cov + cov.transpose()) * 0.5, dof)
}

/// The region in the observed directions, along the covariance's own axes there: the
/// change's component and the variance on each of its `k` largest axes, and the
/// standard deviation along each observed direction.
fn observed_region(cov: &Matrix3<f64>, fit: &ChangeFit) -> (Vec<f64>, Vec<f64>, Vec<Observed>) {
    let k = fit.dirs.len();
    let mut c_axes = Vec::with_capacity(k);
    let mut s_axes = Vec::with_capacity(k);
    let mut observed = Vec::with_capacity(k);
    if k > 0 {
        let ce = SymmetricEigen::new(*cov);
        let mut idx: Vec<usize> = (0..3).collect();
        idx.sort_by(|&a, &b| ce.eigenvalues[b].total_cmp(&ce.eigenvalues[a]));
        for &j in idx.iter().take(k) {
            let v = ce.eigenvectors.column(j).into_owned();
            c_axes.push(v.dot(&fit.change));
            s_axes.push(ce.eigenvalues[j].max(1e-300));
        }
    }
    for (v, deg) in &fit.dirs {
        observed.push(Observed {
            direction: [v.x, v.y, v.z],
            rotation_deg: *deg,
            sd: v.dot(&(cov * v)).max(0.0).sqrt(),
        });
    }
    (c_axes, s_axes, observed)
}

/// Why some directions cannot be checked: by rotation, the tool-frame axes the
/// recording did not turn about, with how far it turned about them.
fn unobserved_reason(mode: Mode, turns: &Turns, nf: f64) -> Option<Reason> {
    let unobserved: Vec<usize> = turns
        .order
        .iter()
        .copied()
        .filter(|i| !turns.observed_idx.contains(i))
        .collect();
    if mode != Mode::Rotation || unobserved.is_empty() {
        return None;
    }
    let eig = &turns.eig;
    Some(Reason::Unobserved {
        directions: unobserved
            .iter()
            .map(|&i| {
                let v = crate::motion::canonical_sign(eig.eigenvectors.column(i).into_owned());
                [v.x, v.y, v.z]
            })
            .collect(),
        rotation_deg: unobserved
            .iter()
            .map(|&i| (eig.eigenvalues[i].max(0.0) / nf).sqrt().to_degrees())
            .collect(),
    })
}

/// The verdict from the interval of the change's length against the tolerance, with
/// `k` directions observed; a straddled tolerance adds its reason.
fn verdict_of(
    k: usize,
    interval: (f64, f64),
    tolerance: Option<f64>,
    reasons: &mut Vec<Reason>,
) -> Verdict {
    let all_observed = k == 3;
    match tolerance {
        _ if k == 0 => Verdict::CannotTell,
        Some(tol) if interval.0 > tol => Verdict::Changed,
        Some(tol) if all_observed && interval.1 <= tol => Verdict::Unchanged,
        Some(tol) => {
            if interval.1 > tol {
                reasons.push(Reason::Straddles {
                    lower: interval.0,
                    upper: interval.1,
                    tolerance: tol,
                });
            }
            Verdict::CannotTell
        }
        None if interval.0 > 0.0 => Verdict::Changed,
        None if all_observed => Verdict::NoChangeDetected,
        None => Verdict::CannotTell,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The interval against brute force: the distances of many points of the
    /// ellipsoid's surface.
    #[test]
    fn interval_is_the_nearest_and_farthest_point() {
        let cases: [(&[f64], &[f64], f64); 5] = [
            (&[3.0, 0.5, -0.2], &[0.04, 0.01, 0.0025], 7.8),
            (&[0.1, 0.0, 0.0], &[0.04, 0.01, 0.0025], 7.8),
            (&[0.0, 2.0, 0.0], &[1.0, 0.25, 0.01], 3.0),
            (&[1.0, 1.0], &[0.5, 0.1], 6.0),
            (&[2.0], &[0.09], 3.84),
        ];
        for (c, s, r2) in cases {
            let (lo, hi) = interval_of_length(c, s, r2);
            let k = c.len();
            let mut best = (f64::INFINITY, 0.0f64);
            let steps = 400;
            for a in 0..=steps {
                for b in 0..(if k == 3 { 2 * steps } else { 1 }) {
                    let th = std::f64::consts::PI * a as f64 / steps as f64;
                    let ph = std::f64::consts::PI * b as f64 / steps as f64;
                    let u: Vec<f64> = match k {
                        3 => vec![th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()],
                        2 => vec![(2.0 * th).cos(), (2.0 * th).sin()],
                        _ => vec![if a % 2 == 0 { 1.0 } else { -1.0 }],
                    };
                    let x: Vec<f64> = (0..k).map(|j| c[j] + (r2 * s[j]).sqrt() * u[j]).collect();
                    let d = x.iter().map(|v| v * v).sum::<f64>().sqrt();
                    best = (best.0.min(d), best.1.max(d));
                }
            }
            let inside = c.iter().zip(s).map(|(c, s)| c * c / s).sum::<f64>() <= r2;
            let want_lo = if inside { 0.0 } else { best.0 };
            assert!(
                (lo - want_lo).abs() < 2e-3 * (1.0 + hi),
                "{c:?}: {lo} vs {want_lo}"
            );
            assert!(
                (hi - best.1).abs() < 2e-3 * (1.0 + hi),
                "{c:?}: {hi} vs {}",
                best.1
            );
        }
    }
}
