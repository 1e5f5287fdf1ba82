//! Messy real recordings: motion before and after the pivoting, and several divots.
//!
//! The tip is the same all along a recording; what changes is where it rests. With a
//! tip estimate, each pose gives a position `p_i = R_i tip + t_i` of the tip in the
//! frame the divots are fixed in. A stretch rests in a divot when `p_i` stays put (within
//! the noise) **while the tool rotates**: a tool held still also keeps `p_i` put, for
//! any tip, and tells nothing about the tip, so such a stretch is motion, not a divot.
//!
//! 1. A first tip, robustly: pairs of nearby poses `(i, j)` whose orientations differ
//!    satisfy `(R_i - R_j) tip = t_j - t_i` when both rest in one divot, and pairs
//!    across a transit do not. Candidate tips come from short windows of consecutive
//!    poses; the one with the smallest median pair residual is refined by least
//!    trimmed squares over the pairs (concentration steps keeping the better half).
//!    The median pair residual also gives the noise scale.
//! 2. With that tip, walk the poses in time and cut wherever `p_i` leaves the running
//!    centre of the current stretch by more than the 99.9% limit of the noise. Stretches
//!    whose centres agree are the same divot; a divot the tool did not rotate in (its
//!    orientation spread below [`REST_SPREAD_DEG`]) or with fewer than
//!    [`MIN_DIVOT_POSES`] poses is motion.
//! 3. Solve one tip with one pivot per divot (the centred sums of each divot's poses
//!    add up: `tip = -(sum_k S_RR^k)^{-1} sum_k S_Rt^k`, `pivot_k = Rbar_k tip +
//!    tbar_k`), take the noise scale from its residuals, and repeat 2-3 until the
//!    stretches are stable.
//!
//! The joint solve's covariance gives each pivot's and each divot-to-divot distance's
//! uncertainty (the pivots are correlated through the common tip), to check the result
//! against a phantom with known divot spacing.

use crate::accumulator::Accumulator;
use crate::error::CalibrationError;
use crate::frame::{Frame, Tool};
use crate::motion::Motion;
use crate::noise::CHI2_3_MEDIAN;
use crate::pose::Pose;
use crate::solution::{check_motion, Solution};
use crate::warning::Warning;
use nalgebra::{Matrix3, Vector3};

/// Below this orientation spread (RMS degrees from the mean orientation) a stretch where
/// the tip stays put is the tool held still, not pivoting in a divot.
pub const REST_SPREAD_DEG: f64 = 2.0;

/// Fewest poses that make a divot.
pub const MIN_DIVOT_POSES: usize = 10;

/// Shortest stretch kept (shorter ones are motion, or a pose off by noise).
const MIN_RUN: usize = 5;

/// Cut limit on `|p_i - centre|` in noise standard deviations (per coordinate): the
/// chi-square(3) 99.97% point.
const CUT_SIGMAS: f64 = 4.5;

/// Ends of a stretch farther than this from its centre (noise standard deviations per
/// coordinate) are cut too: a pose at rest is that far in one case in ten.
const EDGE_SIGMAS: f64 = 2.5;

/// A slope within the stretches at rest explaining more than this many times the noise
/// per degree of freedom is a divot moving (measured: 7-110 for a divot drifting 10-100
/// units over 300-2000 poses, at most about 2 for still divots).
const DRIFT_FACTOR: f64 = 4.0;

/// Pairs of poses this many apart are compared for the first tip.
const LAGS: [usize; 5] = [1, 2, 4, 8, 16];

/// Pairs of poses closer in orientation than this (degrees) tell nothing about the tip.
const PAIR_MIN_ANGLE_DEG: f64 = 2.0;

/// At most this many pairs are scored (evenly spread over a long recording).
const MAX_PAIRS: usize = 20_000;

/// Candidate tips are ranked on at most this many pairs.
const SCORE_PAIRS: usize = 600;

/// At most this many candidate windows are tried.
const MAX_CANDIDATES: usize = 200;

/// A run of consecutive poses with the tip in one divot.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Index of the first pose.
    pub first: usize,
    /// Index of the last pose (inclusive).
    pub last: usize,
    /// The divot (index into [`MultiPivot::pivots`]).
    pub pivot: usize,
}

/// The distance between two divots' pivots, with its standard deviation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DivotDistance {
    /// First pivot's index.
    pub from: usize,
    /// Second pivot's index (`from < to`).
    pub to: usize,
    /// Distance (input units).
    pub distance: f64,
    /// Its standard deviation from the joint covariance of the pivots (input units;
    /// not finite without residual degrees of freedom).
    pub sd: f64,
}

/// One tip, one pivot per divot.
#[derive(Clone, Debug, PartialEq)]
pub struct MultiPivot<W: Frame> {
    /// The tip (tool frame).
    pub tip: Vector3<f64>,
    /// The pivots (frame `W`), in order of first visit.
    pub pivots: Vec<Vector3<f64>>,
    /// Poses per pivot.
    pub pivot_poses: Vec<usize>,
    /// The pivoting segments in time order.
    pub segments: Vec<Segment>,
    /// Indices of the poses not in any segment (motion between or around divots).
    pub trimmed: Vec<usize>,
    /// Distances between every two pivots `i < j`, in the order (0,1), (0,2), ...,
    /// (1,2), ...
    pub distances: Vec<DivotDistance>,
    /// RMS tip-to-pivot distance of the poses used.
    pub rms_distance: f64,
    /// Residual variance per coordinate, `sum |r|^2 / (3n - 3 - 3k)`.
    pub residual_variance: f64,
    /// Its degrees of freedom, `3n - 3 - 3k`.
    pub dof: usize,
    /// `(sum_k S_RR^k)^-1`: the tip's covariance per unit residual variance.
    pub tip_unscaled: Matrix3<f64>,
    /// Each divot's mean rotation `Rbar_k`.
    pub mean_rotations: Vec<Matrix3<f64>>,
    /// The motion of the poses used.
    pub motion: Motion,
    frame: std::marker::PhantomData<W>,
}

impl<W: Frame> MultiPivot<W> {
    /// Covariance of the tip (squared input units).
    pub fn tip_covariance(&self) -> Matrix3<f64> {
        self.tip_unscaled * self.residual_variance
    }

    /// Covariance of pivots `k` and `l`: `sigma^2 (delta_kl I / n_k + Rbar_k P Rbar_l^T)`
    /// with `P` the tip's unscaled covariance (the pivots share the tip's error; their
    /// means are independent of it and of each other).
    pub fn pivot_covariance(&self, k: usize, l: usize) -> Matrix3<f64> {
        let mut c = self.mean_rotations[k] * self.tip_unscaled * self.mean_rotations[l].transpose();
        if k == l {
            c += Matrix3::identity() / self.pivot_poses[k] as f64;
        }
        c * self.residual_variance
    }

    /// Cross-covariance of pivot `k` and the tip: `sigma^2 Rbar_k P`.
    pub fn pivot_tip_covariance(&self, k: usize) -> Matrix3<f64> {
        self.mean_rotations[k] * self.tip_unscaled * self.residual_variance
    }
}

/// What trimming kept of a single-divot recording.
#[derive(Clone, Debug, PartialEq)]
pub struct Trim {
    /// First pose kept.
    pub first: usize,
    /// Last pose kept (inclusive).
    pub last: usize,
    /// Poses dropped before `first`.
    pub before: usize,
    /// Poses dropped after `last`.
    pub after: usize,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

#[inline]
fn tip_at<W: Frame>(p: &Pose<Tool, W>, tip: &Vector3<f64>) -> Vector3<f64> {
    p.rotation() * tip + p.translation()
}

/// Nearby pairs of poses whose orientations differ by at least [`PAIR_MIN_ANGLE_DEG`],
/// at most [`MAX_PAIRS`] of them.
fn pairs<W: Frame>(poses: &[Pose<Tool, W>]) -> Vec<(usize, usize)> {
    let n = poses.len();
    let cos_min = PAIR_MIN_ANGLE_DEG.to_radians().cos();
    let total: usize = LAGS.iter().map(|&h| n.saturating_sub(h)).sum();
    let step = total.div_ceil(MAX_PAIRS).max(1);
    let mut out = Vec::new();
    let mut k = 0usize;
    for &h in &LAGS {
        for i in 0..n.saturating_sub(h) {
            k += 1;
            if !k.is_multiple_of(step) {
                continue;
            }
            let (a, b) = (poses[i].rotation(), poses[i + h].rotation());
            // cos of the angle between them: (trace(A^T B) - 1) / 2.
            let cos = (a.component_mul(b).sum() - 1.0) * 0.5;
            if cos <= cos_min {
                out.push((i, i + h));
            }
        }
    }
    out
}

#[inline]
fn pair_residual<W: Frame>(
    poses: &[Pose<Tool, W>],
    (i, j): (usize, usize),
    tip: &Vector3<f64>,
) -> f64 {
    (tip_at(&poses[i], tip) - tip_at(&poses[j], tip)).norm()
}

/// Candidate tips from windows of consecutive poses of a few lengths.
fn candidates<W: Frame>(poses: &[Pose<Tool, W>]) -> Vec<Vector3<f64>> {
    let n = poses.len();
    let mut sizes = vec![16, 32, (n / 20).clamp(16, 120)];
    sizes.sort_unstable();
    sizes.dedup();
    let windows: usize = sizes.iter().map(|&w| 2 * n / w.max(1)).sum();
    let thin = windows.div_ceil(MAX_CANDIDATES).max(1);
    let mut out = Vec::new();
    for &w in &sizes {
        if w > n {
            continue;
        }
        let stride = (w / 2).max(1) * thin;
        let mut i = 0;
        while i + w <= n {
            let mut acc = Accumulator::new();
            for p in &poses[i..i + w] {
                acc.add(p);
            }
            if let Ok(s) = Solution::from_accumulator(&acc) {
                out.push(s.tip.coords);
            }
            i += stride;
        }
    }
    out
}

/// Least-squares tip over pairs: `min sum |(R_i - R_j) tip + t_i - t_j|^2`.
fn solve_pairs<W: Frame>(
    poses: &[Pose<Tool, W>],
    pairs: &[(usize, usize)],
) -> Option<Vector3<f64>> {
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for &(i, j) in pairs {
        let a = poses[i].rotation() - poses[j].rotation();
        let b = poses[i].translation() - poses[j].translation();
        ata += a.transpose() * a;
        atb += a.transpose() * b;
    }
    ata.cholesky().map(|c| -c.solve(&atb))
}

/// The first tip and the noise scale (per coordinate) from nearby pairs of poses.
fn first_tip<W: Frame>(poses: &[Pose<Tool, W>]) -> Option<(Vector3<f64>, f64)> {
    let pairs = pairs(poses);
    if pairs.len() < 6 {
        return None;
    }
    let score_on = |pairs: &[(usize, usize)], tip: &Vector3<f64>| {
        median(
            pairs
                .iter()
                .map(|&p| pair_residual(poses, p, tip))
                .collect(),
        )
    };
    let score = |tip: &Vector3<f64>| score_on(&pairs, tip);
    // The candidates are ranked on an even subsample of the pairs.
    let step = pairs.len().div_ceil(SCORE_PAIRS).max(1);
    let sample: Vec<(usize, usize)> = pairs.iter().step_by(step).copied().collect();
    let mut best: Option<(Vector3<f64>, f64)> = None;
    for c in candidates(poses) {
        let s = score_on(&sample, &c);
        if s.is_finite() && best.is_none_or(|(_, b)| s < b) {
            best = Some((c, s));
        }
    }
    if let Some(all) = solve_pairs(poses, &pairs) {
        let s = score_on(&sample, &all);
        if s.is_finite() && best.is_none_or(|(_, b)| s < b) {
            best = Some((all, s));
        }
    }
    let (mut tip, _) = best?;
    let mut s = score(&tip);
    // Concentration steps of least trimmed squares: refit on the better half.
    for _ in 0..10 {
        let mut r: Vec<(f64, (usize, usize))> = pairs
            .iter()
            .map(|&p| (pair_residual(poses, p, &tip), p))
            .collect();
        let h = r.len() / 2 + 1;
        r.select_nth_unstable_by(h - 1, |a, b| a.0.total_cmp(&b.0));
        let kept: Vec<(usize, usize)> = r[..h].iter().map(|x| x.1).collect();
        let Some(next) = solve_pairs(poses, &kept) else {
            break;
        };
        let s_next = score(&next);
        if s_next.partial_cmp(&s) != Some(std::cmp::Ordering::Less) {
            break;
        }
        let moved = (next - tip).norm();
        tip = next;
        s = s_next;
        if moved <= 1e-9 * (1.0 + tip.norm()) {
            break;
        }
    }
    // |p_i - p_j|^2 / (2 sigma^2) is chi-square(3) for a pair at rest.
    let sigma = s / (2.0 * CHI2_3_MEDIAN).sqrt();
    Some((tip, sigma.max(f64::MIN_POSITIVE)))
}

/// The stretches resting in a divot for a given tip and noise scale: the segments (in
/// time order) and the accumulators of each divot.
fn cut<W: Frame>(
    poses: &[Pose<Tool, W>],
    tip: &Vector3<f64>,
    sigma: f64,
) -> (Vec<Segment>, Vec<Accumulator<W>>) {
    let limit = CUT_SIGMAS * sigma;
    let mut runs: Vec<(usize, usize, Vector3<f64>)> = Vec::new();
    let mut start = 0;
    let mut sum = Vector3::zeros();
    let mut count = 0usize;
    for (i, p) in poses.iter().enumerate() {
        let q = tip_at(p, tip);
        if count > 0 {
            let m = count as f64;
            // The centre is itself uncertain by sigma / sqrt(m).
            if (q - sum / m).norm() > limit * (1.0 + 1.0 / m).sqrt() {
                runs.push((start, i - 1, sum / m));
                start = i;
                sum = Vector3::zeros();
                count = 0;
            }
        }
        sum += q;
        count += 1;
    }
    if count > 0 {
        runs.push((start, poses.len() - 1, sum / count as f64));
    }
    // The tip lifting off or settling in stays within the cut limit for a frame or two,
    // a few noise scales off the divot: trim ends beyond EDGE_SIGMAS from the centre.
    let edge = EDGE_SIGMAS * sigma;
    for run in runs.iter_mut() {
        let (mut first, mut last, c) = *run;
        while first < last && (tip_at(&poses[first], tip) - c).norm() > edge {
            first += 1;
        }
        while last > first && (tip_at(&poses[last], tip) - c).norm() > edge {
            last -= 1;
        }
        *run = (first, last, c);
    }
    // Runs whose centres agree are one divot.
    let mut groups: Vec<(Vector3<f64>, usize, Accumulator<W>)> = Vec::new();
    let mut assigned: Vec<(usize, usize, usize)> = Vec::new();
    for (first, last, c) in runs {
        let len = last - first + 1;
        if len < MIN_RUN {
            continue;
        }
        let k = match groups.iter().position(|(x, _, _)| (x - c).norm() <= limit) {
            Some(k) => {
                let (x, m, _) = &mut groups[k];
                *x = (*x * *m as f64 + c * len as f64) / (*m + len) as f64;
                *m += len;
                k
            }
            None => {
                groups.push((c, len, Accumulator::new()));
                groups.len() - 1
            }
        };
        for p in &poses[first..=last] {
            groups[k].2.add(p);
        }
        assigned.push((first, last, k));
    }
    // A divot is where the tool rotated with the tip put.
    let mut index = vec![None; groups.len()];
    let mut accs = Vec::new();
    for (k, (_, m, acc)) in groups.into_iter().enumerate() {
        let motion = Motion::from_s_rr(&acc.s_rr(), acc.len());
        if m >= MIN_DIVOT_POSES && motion.spread_deg >= REST_SPREAD_DEG {
            index[k] = Some(accs.len());
            accs.push(acc);
        }
    }
    let segments = assigned
        .into_iter()
        .filter_map(|(first, last, k)| index[k].map(|pivot| Segment { first, last, pivot }))
        .collect();
    (segments, accs)
}

/// The joint solve of one tip and one pivot per divot from the divots' accumulators.
struct Joint {
    tip: Vector3<f64>,
    pivots: Vec<Vector3<f64>>,
    tip_unscaled: Matrix3<f64>,
    motion: Motion,
    used: usize,
}

fn joint<W: Frame>(accs: &[Accumulator<W>]) -> Result<Joint, CalibrationError> {
    let mut s_rr = Matrix3::zeros();
    let mut s_rt = Vector3::zeros();
    let mut used = 0;
    for a in accs {
        s_rr += a.s_rr();
        s_rt += a.s_rt();
        used += a.len();
    }
    let motion = Motion::from_s_rr(&s_rr, used);
    check_motion(&motion, used as usize)?;
    let singular = || CalibrationError::Singular("the rotation sums have no inverse".into());
    let chol = s_rr.cholesky().ok_or_else(singular)?;
    let tip = -chol.solve(&s_rt);
    let tip_unscaled = chol.inverse();
    let pivots = accs
        .iter()
        .map(|a| a.mean_rotation() * tip + a.mean_translation())
        .collect();
    Ok(Joint {
        tip,
        pivots,
        tip_unscaled,
        motion,
        used: used as usize,
    })
}

/// Multi-pivot calibration: segments, one tip, one pivot per divot, distances between
/// pivots with their uncertainty. Also serves single-divot recordings with motion before
/// and after ([`trim`]).
pub fn multi_pivot<W: Frame>(poses: &[Pose<Tool, W>]) -> Result<MultiPivot<W>, CalibrationError> {
    let n = poses.len();
    let too_few = CalibrationError::TooFewPoses {
        found: n,
        needed: 2 * MIN_DIVOT_POSES,
    };
    if n < 2 * MIN_DIVOT_POSES {
        return Err(too_few);
    }
    let (mut tip, mut sigma) = first_tip(poses).ok_or(too_few)?;
    let mut last_segments: Vec<Segment> = Vec::new();
    let mut result = None;
    for _ in 0..20 {
        let (segments, accs) = cut(poses, &tip, sigma);
        if segments.is_empty() {
            return Err(CalibrationError::NoConsensus(
                "no stretch of the recording holds the tip still in a divot while the tool rotates"
                    .into(),
            ));
        }
        let j = joint(&accs)?;
        let mut ss = 0.0;
        for s in &segments {
            for p in &poses[s.first..=s.last] {
                ss += (tip_at(p, &j.tip) - j.pivots[s.pivot]).norm_squared();
            }
        }
        let dof = (3 * j.used).saturating_sub(3 + 3 * accs.len());
        let stable = segments == last_segments;
        tip = j.tip;
        if dof > 0 {
            sigma = (ss / dof as f64).sqrt().max(f64::MIN_POSITIVE);
        }
        last_segments = segments.clone();
        result = Some((segments, accs, j, ss, dof));
        if stable {
            break;
        }
    }
    let (segments, accs, j, ss, dof) = result.expect("one round");
    let mut in_segment = vec![false; n];
    for s in &segments {
        in_segment[s.first..=s.last]
            .iter_mut()
            .for_each(|x| *x = true);
    }
    let residual_variance = if dof > 0 { ss / dof as f64 } else { f64::NAN };
    let mut mp = MultiPivot {
        tip: j.tip,
        pivot_poses: accs.iter().map(|a| a.len() as usize).collect(),
        mean_rotations: accs.iter().map(|a| *a.mean_rotation()).collect(),
        pivots: j.pivots,
        segments,
        trimmed: (0..n).filter(|&i| !in_segment[i]).collect(),
        distances: Vec::new(),
        rms_distance: (ss / j.used.max(1) as f64).sqrt(),
        residual_variance,
        dof,
        tip_unscaled: j.tip_unscaled,
        motion: j.motion,
        frame: std::marker::PhantomData,
    };
    for a in 0..mp.pivots.len() {
        for b in a + 1..mp.pivots.len() {
            let d = mp.pivots[a] - mp.pivots[b];
            let distance = d.norm();
            let u = d / distance;
            // Var(|p_a - p_b|) = u^T (C_aa + C_bb - C_ab - C_ba) u to first order.
            let c = mp.pivot_covariance(a, a) + mp.pivot_covariance(b, b)
                - mp.pivot_covariance(a, b)
                - mp.pivot_covariance(b, a);
            mp.distances.push(DivotDistance {
                from: a,
                to: b,
                distance,
                sd: u.dot(&(c * u)).max(0.0).sqrt(),
            });
        }
    }
    Ok(mp)
}

/// Whether the tip drifts within the stretches at rest: the slope of `p_i` over time in
/// each segment, tested jointly against the residual noise (chi-square with 3 degrees of
/// freedom per segment, beyond its 99.9% point and [`DRIFT_FACTOR`] times its mean: the
/// tip lifting off and settling in at the ends of a stretch gives a little slope too). A
/// divot that moves (a phantom drifting in the tracker's frame) is cut into a chain of
/// short "divots", each drifting: a slope explaining several times the noise.
pub(crate) fn drifts<W: Frame>(poses: &[Pose<Tool, W>], mp: &MultiPivot<W>) -> bool {
    let mut t = 0.0;
    let mut df = 0usize;
    for s in &mp.segments {
        let m = s.last - s.first + 1;
        if m < 3 {
            continue;
        }
        let centre = (s.first + s.last) as f64 / 2.0;
        let mut sxx = 0.0;
        let mut sxq = Vector3::zeros();
        for (i, p) in poses.iter().enumerate().take(s.last + 1).skip(s.first) {
            let x = i as f64 - centre;
            sxx += x * x;
            sxq += tip_at(p, &mp.tip) * x;
        }
        // |b|^2 sxx with b = sxq / sxx: the squared length the slope explains.
        t += sxq.norm_squared() / sxx;
        df += 3;
    }
    if df == 0 || mp.residual_variance.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return false;
    }
    let limit = statrs::distribution::ChiSquared::new(df as f64)
        .map(|c| statrs::distribution::ContinuousCDF::inverse_cdf(&c, 0.999))
        .unwrap_or(f64::INFINITY);
    let t = t / mp.residual_variance;
    t > limit && t > DRIFT_FACTOR * df as f64
}

/// The warning for a recording calibrated with one pivot that rests in several divots
/// in turn: `None` when [`multi_pivot`] finds fewer than two divots (or none), or when
/// the tip drifts within them (a moving divot, not several).
pub fn several_divots<W: Frame>(poses: &[Pose<Tool, W>]) -> Option<Warning> {
    let mp = multi_pivot(poses).ok()?;
    several(poses, &mp)
}

/// [`several_divots`] for an answer `tip` with covariance `tip_covariance`: `None` too
/// when the divots' one tip agrees with it (within the 99.9% region of the two
/// covariances together), as when the robust search kept one divot's poses: that
/// answer is the tip, whatever else the recording holds.
///
/// An answer far less certain than the divots' tip ([`AGREE_SD_RATIO`]) does not agree
/// with it whatever the distance: a robust search that mixed the divots' poses answers
/// tens of millimetres off with an ellipsoid as wide, inside which any tip "agrees".
pub fn several_divots_against<W: Frame>(
    poses: &[Pose<Tool, W>],
    tip: &Vector3<f64>,
    tip_covariance: &Matrix3<f64>,
) -> Option<Warning> {
    let mp = multi_pivot(poses).ok()?;
    let d = mp.tip - tip;
    let divots_covariance = mp.tip_covariance();
    let certain = tip_covariance.trace() <= AGREE_SD_RATIO.powi(2) * divots_covariance.trace();
    let agrees = certain
        && (tip_covariance + divots_covariance)
            .try_inverse()
            .is_some_and(|inv| d.dot(&(inv * d)) <= CHI2_3_999);
    if agrees {
        return None;
    }
    several(poses, &mp)
}

/// The chi-square(3) 99.9% point.
const CHI2_3_999: f64 = 16.266_236_196;

/// How many times the divots' tip's scatter (RMS over the axes) an answer's may be and
/// still be taken as agreeing with it: one divot's poses alone give a few times the
/// scatter of every divot's together; an answer mixing the divots' poses, thousands.
pub const AGREE_SD_RATIO: f64 = 100.0;

fn several<W: Frame>(poses: &[Pose<Tool, W>], mp: &MultiPivot<W>) -> Option<Warning> {
    if mp.pivots.len() < 2 || drifts(poses, mp) {
        return None;
    }
    let (nearest, farthest) = mp
        .distances
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), d| {
            (lo.min(d.distance), hi.max(d.distance))
        });
    Some(Warning::SeveralDivots {
        divots: mp.pivots.len(),
        resting: mp.pivot_poses.iter().sum(),
        poses: poses.len(),
        nearest,
        farthest,
    })
}

/// Trims the motion before and after the pivoting of a single-divot recording: keeps
/// the span from the first to the last pose resting in the divot most poses rest in.
pub fn trim<W: Frame>(poses: &[Pose<Tool, W>]) -> Result<Trim, CalibrationError> {
    let mp = multi_pivot(poses)?;
    let main = (0..mp.pivots.len())
        .max_by_key(|&k| mp.pivot_poses[k])
        .expect("a pivot");
    let segs: Vec<&Segment> = mp.segments.iter().filter(|s| s.pivot == main).collect();
    let first = segs.first().expect("a segment").first;
    let last = segs.last().expect("a segment").last;
    Ok(Trim {
        first,
        last,
        before: first,
        after: poses.len() - 1 - last,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Simulation, Tracker};

    /// Poses carried along a straight path (no pivoting): the tool being moved.
    fn transit(from: [f64; 3], to: [f64; 3], n: usize, seed: u64) -> Vec<Pose<Tool, Tracker>> {
        let sim = Simulation {
            poses: n,
            seed,
            ..Default::default()
        }
        .generate::<Tracker>();
        let (a, b) = (Vector3::from(from), Vector3::from(to));
        sim.poses
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let f = i as f64 / n as f64;
                Pose::new(
                    *p.rotation(),
                    p.translation() + (b - a) * f + Vector3::new(0.0, 0.0, 40.0),
                )
                .unwrap()
            })
            .collect()
    }

    #[test]
    fn two_divots_with_motion_around_them() {
        let tip = [10.0, -5.0, 180.0];
        let p1 = [400.0, -150.0, 1000.0];
        let p2 = [430.0, -110.0, 1000.0]; // 50 mm away
        let a = Simulation {
            poses: 300,
            tip,
            pivot: p1,
            seed: 1,
            ..Default::default()
        }
        .generate::<Tracker>();
        let b = Simulation {
            poses: 300,
            tip,
            pivot: p2,
            seed: 2,
            ..Default::default()
        }
        .generate::<Tracker>();
        let mut poses = transit([300.0, 0.0, 900.0], p1, 40, 3);
        poses.extend(&a.poses);
        poses.extend(transit(p1, p2, 40, 4));
        poses.extend(&b.poses);
        poses.extend(transit(p2, [0.0, 0.0, 800.0], 40, 5));
        let mp = multi_pivot(&poses).unwrap();
        assert_eq!(mp.pivots.len(), 2, "{:?}", mp.segments);
        assert!(
            (mp.tip - Vector3::from(tip)).norm() < 0.2,
            "tip {:?}",
            mp.tip
        );
        assert!(
            (mp.distances[0].distance - 50.0).abs() < 0.1,
            "{:?}",
            mp.distances
        );
        // Most transit poses are trimmed, few pivoting ones are.
        let pivoting = |i: usize| (40..340).contains(&i) || (380..680).contains(&i);
        let wrong_trim = mp.trimmed.iter().filter(|&&i| pivoting(i)).count();
        assert!(wrong_trim <= 6, "{wrong_trim} pivoting poses trimmed");
        assert!(mp.trimmed.len() >= 100, "only {} trimmed", mp.trimmed.len());
    }

    #[test]
    fn trim_reports_what_was_cut() {
        let tip = [10.0, -5.0, 180.0];
        let p1 = [400.0, -150.0, 1000.0];
        let a = Simulation {
            poses: 400,
            tip,
            pivot: p1,
            seed: 9,
            ..Default::default()
        }
        .generate::<Tracker>();
        let mut poses = transit([300.0, 0.0, 900.0], p1, 50, 3);
        poses.extend(&a.poses);
        poses.extend(transit(p1, [0.0, 0.0, 800.0], 30, 4));
        let t = trim(&poses).unwrap();
        assert!((45..=55).contains(&t.before), "{t:?}");
        assert!((25..=35).contains(&t.after), "{t:?}");
    }

    #[test]
    fn a_tool_held_still_is_not_a_divot() {
        let tip = [10.0, -5.0, 180.0];
        let p1 = [400.0, -150.0, 1000.0];
        let a = Simulation {
            poses: 300,
            tip,
            pivot: p1,
            seed: 5,
            ..Default::default()
        }
        .generate::<Tracker>();
        // 200 poses of the tool held still 80 mm away (tracker noise only): its tip
        // stays put too, for any tip.
        let still = Simulation {
            poses: 200,
            cone_deg: 0.0,
            spin_deg: 0.0,
            tip,
            pivot: [480.0, -150.0, 1000.0],
            seed: 7,
            ..Default::default()
        }
        .generate::<Tracker>();
        let mut poses = still.poses.clone();
        poses.extend(&a.poses);
        let mp = multi_pivot(&poses).unwrap();
        assert_eq!(mp.pivots.len(), 1, "{:?}", mp.segments);
        assert!((0..200).all(|i| mp.trimmed.contains(&i)));
        assert!((mp.tip - Vector3::from(tip)).norm() < 0.2);
        assert!(several_divots(&poses).is_none());
    }

    #[test]
    fn a_phantom_registration_is_several_divots() {
        let rec = crate::PhantomRegistration::default().generate(None);
        let mp = multi_pivot(&rec.tool).unwrap();
        assert_eq!(mp.pivots.len(), 8);
        for d in &mp.distances {
            let truth = (rec.pivots[d.from] - rec.pivots[d.to]).norm();
            assert!(
                (d.distance - truth).abs() < 5.0 * d.sd + 1e-3,
                "{d:?} vs {truth}"
            );
        }
        match several_divots(&rec.tool) {
            Some(Warning::SeveralDivots { divots, .. }) => assert_eq!(divots, 8),
            other => panic!("{other:?}"),
        }
    }
    /// A window as long as the recording is a candidate: in these 32 noise-free poses
    /// (8 turning about x, 16 still, 8 turning about y) every half-length window turns
    /// about one axis at most and is refused, so the whole recording is the only window
    /// that determines the tip, and its candidate is the true tip.
    #[test]
    fn a_window_of_the_whole_recording_is_a_candidate() {
        let tip = Vector3::new(10.0, -5.0, 180.0);
        let pivot = Vector3::new(400.0, -150.0, 1000.0);
        let turn = |axis: Vector3<f64>, deg: f64| {
            nalgebra::Rotation3::from_axis_angle(
                &nalgebra::Unit::new_normalize(axis),
                deg.to_radians(),
            )
        };
        let poses: Vec<Pose<Tool, Tracker>> = (0..32)
            .map(|i| {
                let r = match i {
                    0..8 => turn(Vector3::x(), 5.0 * (i + 1) as f64),
                    8..24 => nalgebra::Rotation3::identity(),
                    _ => turn(Vector3::y(), 5.0 * (i - 23) as f64),
                };
                Pose::from_rotation(&r, pivot - r * tip).unwrap()
            })
            .collect();
        let c = candidates(&poses);
        assert_eq!(c.len(), 1, "{c:?}");
        assert!((c[0] - tip).norm() < 1e-6, "{:?}", c[0]);
    }

    /// The first tip's concentration steps set slips aside: with a fifth of the poses
    /// slipped by 10-40 mm, the short windows and the fit to all pairs are mostly pulled
    /// off by the slips, while the least-trimmed-squares tip (the better half of the pairs,
    /// about two thirds of which join two clean poses) is within 0.5 mm of the truth, a
    /// generous bound (ten times the one-step tip's noise at 0.2 mm and 300 poses).
    #[test]
    fn the_first_tip_sets_slips_aside() {
        for seed in 0..10 {
            let rec = Simulation {
                poses: 300,
                outlier_fraction: 0.2,
                slip_range: (10.0, 40.0),
                seed,
                ..Default::default()
            }
            .generate::<Tracker>();
            let (tip, _) = first_tip(&rec.poses).unwrap();
            let err = (tip - rec.tip.coords).norm();
            assert!(err < 0.5, "seed {seed}: first tip off by {err}");
        }
    }

    /// The first tip is the one most pairs agree on, wherever in the recording its
    /// windows lie: 140 poses turned about a point 60 mm up the shaft (the hand's grip,
    /// held still in the air) before 170 poses pivoting on the tip. The first windows
    /// give the grip, and it keeps nearly half the pairs, so least trimmed squares
    /// started there stays there; the divot's windows have the lower median pair
    /// residual, and the first tip is within 0.5 mm of the true tip (several times its
    /// noise at 0.2 mm), where the grip is 60 mm off.
    #[test]
    fn the_first_tip_is_the_majority_after_a_stretch_about_another_point() {
        for seed in 0..20 {
            let tip = Vector3::new(10.0, -5.0, 180.0);
            let grip = tip - tip.normalize() * 60.0;
            let about = |point: Vector3<f64>, poses: usize, seed: u64| {
                Simulation {
                    poses,
                    tip: point.into(),
                    pivot: [400.0, -150.0, 1000.0],
                    seed,
                    ..Default::default()
                }
                .generate::<Tracker>()
                .poses
            };
            let mut poses = about(grip, 140, 2 * seed);
            poses.extend(about(tip, 170, 2 * seed + 1));
            let (first, _) = first_tip(&poses).unwrap();
            let err = (first - tip).norm();
            assert!(err < 0.5, "seed {seed}: first tip off by {err}");
        }
    }

    fn turn(axis: Vector3<f64>, deg: f64) -> nalgebra::Rotation3<f64> {
        nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), deg.to_radians())
    }

    /// The candidate windows reach the end of the recording: in these 64 noise-free
    /// poses only the last 16 turn (about x and y in turn; the 48 before are still), so
    /// only windows over the end determine the tip, and each candidate is the true tip.
    #[test]
    fn candidate_windows_reach_the_end_of_the_recording() {
        let tip = Vector3::new(10.0, -5.0, 180.0);
        let pivot = Vector3::new(400.0, -150.0, 1000.0);
        let poses: Vec<Pose<Tool, Tracker>> = (0..64)
            .map(|i| {
                let r = match i {
                    0..48 => nalgebra::Rotation3::identity(),
                    _ if i % 2 == 0 => turn(Vector3::x(), 2.0 * (i - 47) as f64),
                    _ => turn(Vector3::y(), -2.0 * (i - 47) as f64),
                };
                Pose::from_rotation(&r, pivot - r * tip).unwrap()
            })
            .collect();
        let c = candidates(&poses);
        assert!(!c.is_empty(), "no candidate from the turning end");
        for t in &c {
            assert!((t - tip).norm() < 1e-6, "{t:?}");
        }
    }

    /// At most [`MAX_PAIRS`] pairs are drawn, however long the recording: 5000 poses
    /// offer about 25 000 nearby pairs at the five lags, so they must be thinned.
    #[test]
    fn pairs_are_thinned_to_the_maximum() {
        let rec = Simulation {
            poses: 5000,
            seed: 3,
            ..Default::default()
        }
        .generate::<Tracker>();
        let p = pairs(&rec.poses);
        assert!(p.len() <= MAX_PAIRS, "{} pairs", p.len());
        // Thinning takes every other one of them, not none.
        assert!(p.len() >= MAX_PAIRS / 4, "{} pairs", p.len());
    }

    /// Stretches shorter than `MIN_RUN` poses are not part of a divot, even when their
    /// centre lies within the cut limit of one: here, with the noise scale 1, twenty
    /// poses rest at `a`, then two at 4.7 and 4.0 from it (the first beyond the cut
    /// limit of the twenty, the second joining it: a stretch of two centred 4.35 from
    /// `a`, inside the 4.5 limit that merges stretches), then a pose 2 to the other side
    /// (beyond the cut limit of the two) and twenty more at `a`.
    #[test]
    fn short_stretches_are_not_kept_as_divot_poses() {
        let tip = Vector3::new(0.0, 0.0, 150.0);
        let a = Vector3::new(100.0, 50.0, 900.0);
        let x = Vector3::x();
        let poses: Vec<Pose<Tool, Tracker>> = (0..43)
            .map(|i| {
                let q = match i {
                    20 => a + x * 4.7,
                    21 => a + x * 4.0,
                    22 => a - x * 2.0,
                    _ => a,
                };
                let f = i as f64;
                let r = turn(Vector3::new((0.7 * f).cos(), (0.7 * f).sin(), 0.2), 15.0);
                Pose::from_rotation(&r, q - r * tip).unwrap()
            })
            .collect();
        let (segments, accs) = cut(&poses, &tip, 1.0);
        assert_eq!(accs.len(), 1);
        for s in &segments {
            assert!(s.last - s.first + 1 >= MIN_RUN, "{segments:?}");
        }
        assert_eq!(accs[0].len(), 41, "{segments:?}");
    }

    /// Multi-pivot needs two divots' worth of poses and says so.
    #[test]
    fn multi_pivot_refuses_fewer_than_two_divots_of_poses() {
        let rec = Simulation {
            poses: 2 * MIN_DIVOT_POSES - 1,
            ..Default::default()
        }
        .generate::<Tracker>();
        match multi_pivot(&rec.poses) {
            Err(CalibrationError::TooFewPoses { found, needed }) => {
                assert_eq!(
                    (found, needed),
                    (2 * MIN_DIVOT_POSES - 1, 2 * MIN_DIVOT_POSES)
                );
            }
            other => panic!("{:?}", other.map(|m| m.pivots.len())),
        }
    }

    /// The first tip's concentration steps run until a step no longer lowers the median
    /// pair residual: one more step from the tip it returns (the better half of the
    /// pairs refitted, written plainly here) does not lower it beyond rounding.
    #[test]
    fn the_first_tip_is_where_concentration_stops_improving() {
        for seed in 0..10 {
            let rec = Simulation {
                poses: 300,
                outlier_fraction: 0.2,
                slip_range: (10.0, 40.0),
                seed: 500 + seed,
                ..Default::default()
            }
            .generate::<Tracker>();
            let poses = &rec.poses;
            let (tip, _) = first_tip(poses).unwrap();
            let p = pairs(poses);
            let residual = |&(i, j): &(usize, usize), t: &Vector3<f64>| {
                ((poses[i].rotation() - poses[j].rotation()) * t + poses[i].translation()
                    - poses[j].translation())
                .norm()
            };
            let median_at = |t: &Vector3<f64>| {
                let mut r: Vec<f64> = p.iter().map(|q| residual(q, t)).collect();
                r.sort_by(f64::total_cmp);
                r[r.len() / 2]
            };
            let mut ranked: Vec<(f64, (usize, usize))> =
                p.iter().map(|q| (residual(q, &tip), *q)).collect();
            ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut a = Matrix3::zeros();
            let mut b = Vector3::zeros();
            for (_, (i, j)) in &ranked[..p.len() / 2 + 1] {
                let d = poses[*i].rotation() - poses[*j].rotation();
                a += d.transpose() * d;
                b += d.transpose() * (poses[*i].translation() - poses[*j].translation());
            }
            let next = -a.try_inverse().unwrap() * b;
            let (s, s_next) = (median_at(&tip), median_at(&next));
            assert!(s_next >= s * (1.0 - 1e-9), "seed {seed}: {s_next} < {s}");
        }
    }

    /// A divot is called drifting only when the slope of the tip positions is both
    /// beyond chance (the chi-square 99.9% point, 16.27 for one stretch's 3 degrees of
    /// freedom) and [`DRIFT_FACTOR`] times its degrees of freedom (12): a slope between
    /// the two, computed plainly here from the fit, is not a drift. The 200 noise-free
    /// poses rest in one divot, their tip positions off it by a fixed pattern even in
    /// time (no slope of its own) plus a slope along x of 0.0033 per pose.
    #[test]
    fn a_slope_within_chance_is_not_a_drift() {
        let tip = Vector3::new(5.0, -8.0, 160.0);
        let a = Vector3::new(100.0, 50.0, 900.0);
        let n = 200;
        let poses: Vec<Pose<Tool, Tracker>> = (0..n)
            .map(|i| {
                let f = i as f64;
                let x = f - (n - 1) as f64 / 2.0;
                let e = Vector3::new((0.3 * x).cos(), (0.5 * x).cos(), (0.7 * x).cos());
                let q = a + e + Vector3::x() * (0.0033 * x);
                let r = turn(Vector3::new((1.3 * f).cos(), (1.3 * f).sin(), 0.3), 12.0);
                Pose::from_rotation(&r, q - r * tip).unwrap()
            })
            .collect();
        let mp = multi_pivot(&poses).unwrap();
        let mut t = 0.0;
        let mut df = 0;
        for s in &mp.segments {
            let centre = (s.first + s.last) as f64 / 2.0;
            let mut sxx = 0.0;
            let mut sxq = Vector3::zeros();
            for (i, p) in poses.iter().enumerate().take(s.last + 1).skip(s.first) {
                let x = i as f64 - centre;
                sxx += x * x;
                sxq += (p.rotation() * mp.tip + p.translation()) * x;
            }
            t += sxq.norm_squared() / sxx;
            df += 3;
        }
        let t = t / mp.residual_variance;
        assert_eq!(df, 3, "{:?}", mp.segments);
        assert!(
            t > 12.0 && t < 16.2,
            "slope statistic {t} outside the window"
        );
        assert!(!drifts(&poses, &mp));
    }

    /// The first tip's candidate windows are thinned to the documented cap,
    /// `MAX_CANDIDATES`, however long the recording: windows of each length step by
    /// half their length times the thinning, not pose by pose.
    #[test]
    fn candidate_windows_stay_within_the_cap() {
        for n in [200, 1000, 3000, 12_000] {
            let rec = Simulation {
                poses: n,
                seed: 21,
                ..Default::default()
            }
            .generate::<Tracker>();
            let c = candidates(&rec.poses);
            assert!(!c.is_empty(), "{n} poses");
            assert!(
                c.len() <= MAX_CANDIDATES,
                "{n} poses: {} candidates",
                c.len()
            );
        }
    }
}
