//! Calibration that survives slips: the tip leaving the divot for a moment.
//!
//! A slipped pose satisfies `R_i tip + t_i = pivot + s_i` with an unknown slip `s_i`,
//! so it tells nothing about the tip and pulls a least-squares answer by `|s_i|/n`
//! times the leverage. Four ways to deal with it:
//!
//! - [`AutoPass`] (`--robust auto`, the CLI default): least squares, then a residual pass
//!   in O(1) memory that estimates the noise model ([`crate::NoiseModel`]) and a robust
//!   scale (the median residual distance, from a log-spaced histogram), and looks for
//!   any pose beyond [`DETECT_FACTOR`] times that median, a distance that clean Gaussian
//!   data exceed with probability below `1e-9` per pose (so essentially never, even at a
//!   million poses). Clean data: every pose kept, the plain one-step answer, with the
//!   covariance of the fitted noise model. Otherwise, and always for recordings of at
//!   most [`CHECK_BELOW`] poses (where a few slips pull least squares enough to hide
//!   themselves), [`AutoPass::refine`] runs [`ransac`] on the poses in memory and keeps
//!   its answer only if it rejected a pose beyond that same limit. Recordings shorter
//!   than [`SHORT_RECORDING`] poses are also tested pose by pose against the others by
//!   the exact deleted-residual F test, which needs no scale estimate: a pose beyond the
//!   noise of the others is rejected, or, with fewer than [`MIN_CONSENSUS`] poses, the
//!   recording refused.
//! - [`ransac`]: hypotheses from random minimal sets of three poses (two poses leave the
//!   tip along their relative rotation axis free), scored by the least quantile of
//!   squares (Rousseeuw 1984) unless the user gives a distance threshold (then by MSAC,
//!   Torr & Zisserman 2000), with enough iterations for a stated confidence at the
//!   observed inlier ratio (Fischler & Bolles 1981); deterministic for a seed. The
//!   winner is refitted by least squares on its inliers, and the inliers re-judged with
//!   the fitted noise model at its 99.9% limit until the set is stable.
//! - [`irls`]: an M-estimator (Tukey's biweight or Huber) by iteratively reweighted least
//!   squares (Holland & Welsch 1977), started from the least-quantile-of-squares fit
//!   because Tukey's estimator needs a good start.
//! - [`sigma3`]: PLUS / IGSIO's rule for users who need its numbers
//!   (`igsioMath::LSQRMinimize` and `RemoveOutliersFromLSQR`, called by
//!   `vtkIGSIOPivotCalibrationAlgo`): repeatedly solve, and drop every *equation row*
//!   (one coordinate of one pose) whose residual is at least 3 population standard
//!   deviations from the mean row residual, until none is dropped or no more than 8
//!   rows remain.

use crate::accumulator::Accumulator;
use crate::error::CalibrationError;
use crate::figures::ResidualStats;
use crate::frame::{Frame, Tool};
use crate::motion::Motion;
use crate::noise::{NoiseEstimator, NoiseFit, NoiseModel};
use crate::point::Point;
use crate::pose::Pose;
use crate::solution::{check_motion, Calibration, Solution};
use crate::warning::{RejectionRule, Warning};
use crate::weighted::{set_covariance, weighted_solve};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use statrs::distribution::{ChiSquared, ContinuousCDF, FisherSnedecor};

/// A pose whose distance exceeds this multiple of the median distance makes
/// [`AutoPass`] suspect slips. For isotropic Gaussian residuals the median distance is
/// `1.538 s` and `P(d > 6 * 1.538 s) = P(chi2_3 > 85) < 1e-17`; when rotation noise
/// makes the residuals nearly two-dimensional the median is `1.177 s'` and the tail
/// `exp(-(6 * 1.177)^2 / 2) < 1e-10`. Either way a clean million-pose recording
/// triggers it with probability below `1e-4`.
pub const DETECT_FACTOR: f64 = 6.0;

/// With slips in the majority the median is a slip's distance and the max test above
/// fails; the RMS distance over the 10th-percentile distance still tells. Clean
/// Gaussian residuals give `sqrt(3) / 0.764 = 2.27` (isotropic) or `sqrt(2) / 0.459 =
/// 3.08` (rotation noise dominating, two-dimensional), within a few percent for n >= 30;
/// slips of many noise levels give far more.
pub const RMS_FACTOR: f64 = 5.0;

/// Recordings of at most this many poses are always checked by a consensus fit in
/// memory (under 1 MB of poses): with few poses the slips pull the least-squares fit so
/// far that the streaming tests miss them (about one recording in ten at n = 30 with
/// 40% slips).
pub const CHECK_BELOW: usize = 5000;

/// Median of the chi-square distribution with 3 degrees of freedom.
const CHI2_3_MEDIAN: f64 = 2.365_973_884;

/// The inlier limit of the refined robust fits: a pose is an inlier when its squared
/// Mahalanobis distance under the fitted noise model is below the chi-square(3)
/// quantile at this level.
pub const INLIER_LEVEL: f64 = 0.999;

/// Fraction of poses whose distance the least-quantile-of-squares score takes (0.3: the
/// fit tolerates up to 70% slips, so a nominal 50% with its binomial spread is safe).
pub const LQS_QUANTILE: f64 = 0.3;

/// The fewest poses a consensus may hold (three minimal sets' worth of equations less
/// one: 18 equations for 6 unknowns).
pub const MIN_CONSENSUS: usize = 6;

/// Recordings of fewer poses than this are also checked pose by pose with the exact
/// deleted-residual test ([`AutoPass::refine`]): below it the consensus fit's median
/// scale, over a handful of poses, is too rough to reject a slip of a few noise levels.
pub const SHORT_RECORDING: usize = 12;

/// Settings shared by the robust estimators.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustConfig {
    /// Seed of the random minimal sets: the same seed gives the same answer.
    pub seed: u64,
    /// A tip-to-pivot distance (input units) beyond which a pose is an outlier; `None`
    /// derives the limit from the data.
    pub threshold: Option<f64>,
    /// Probability of drawing at least one all-inlier minimal set (RANSAC's stopping
    /// rule).
    pub confidence: f64,
    /// Upper bound on RANSAC hypotheses.
    pub max_iterations: usize,
    /// The consensus must hold at least this fraction of the poses, or the data are
    /// refused (no consensus).
    pub min_inlier_fraction: f64,
}

impl Default for RobustConfig {
    fn default() -> Self {
        RobustConfig {
            seed: 0,
            threshold: None,
            confidence: 0.999,
            max_iterations: 2000,
            min_inlier_fraction: 0.25,
        }
    }
}

/// The M-estimator of [`irls`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MEstimator {
    /// Tukey's biweight, `w = (1 - (u/c)^2)^2` for `u < c`, else 0, with `c = 5` noise
    /// standard deviations of distance: redescending, so slips get no weight at all.
    Tukey,
    /// Huber, `w = min(1, k/u)` with `k = 2.5`: monotone, so no start is needed, but
    /// slips keep a little weight.
    Huber,
}

/// A robust calibration: the calibration of the poses kept, and which were not.
#[derive(Clone, Debug)]
pub struct RobustFit<W: Frame> {
    /// The calibration of the poses used (covariance under the fitted noise model).
    pub calibration: Calibration<W>,
    /// 0-based indices of the poses not used, ascending.
    pub outliers: Vec<usize>,
    /// The rule by which those poses were rejected (`None` when none were).
    pub rule: Option<RejectionRule>,
    /// The distance limit used, when one applies to all poses (input units).
    pub threshold: Option<f64>,
    /// The noise model fitted to the poses used.
    pub noise: NoiseModel,
    /// Robust iterations (RANSAC hypotheses, IRLS or rejection rounds).
    pub iterations: usize,
}

/// Builds a calibration of `solution` over the poses it used, with the covariance of
/// the fitted noise model, in one pass.
fn calibrate_subset<W: Frame>(
    solution: Solution<W>,
    poses: &[Pose<Tool, W>],
    used: impl Fn(usize) -> bool,
) -> (Calibration<W>, NoiseFit) {
    let mut est = NoiseEstimator::new(&solution);
    let mut stats = ResidualStats::new();
    for (i, p) in poses.iter().enumerate() {
        if used(i) {
            let r = est.add(p);
            stats.add(&r);
        }
    }
    let fit = est.finish();
    let mut cal = Calibration::new(solution, &stats);
    set_covariance(&mut cal, &fit.covariance);
    (cal, fit)
}

/// Least squares over the poses where `mask` is true (streaming solver).
fn solve_mask<W: Frame>(
    poses: &[Pose<Tool, W>],
    mask: &[bool],
) -> Result<Solution<W>, CalibrationError> {
    let mut acc = Accumulator::new();
    for (p, &m) in poses.iter().zip(mask) {
        if m {
            acc.add(p);
        }
    }
    Solution::from_accumulator(&acc)
}

#[inline]
fn distance<W: Frame>(tip: &Vector3<f64>, pivot: &Vector3<f64>, p: &Pose<Tool, W>) -> f64 {
    (p.rotation() * tip + p.translation() - pivot).norm()
}

/// The expected errors-in-variables bias of a least-squares `[pivot; tip]` under rotation
/// noise `rot_sd` (radians), as [`crate::corrected`] removes it (Fuller 1987): the noise
/// inflates `S_RR` by about `2 (n - 1) s_r^2 I`, so the plain tip is `(S_RR)^-1 S_RR' tip'`
/// where the primes are the noise-free values. `None` when there is no rotation noise or
/// the correction is not positive definite.
pub fn rotation_noise_bias<W: Frame>(
    solution: &Solution<W>,
    n: u64,
    rot_sd: f64,
) -> Option<nalgebra::Vector6<f64>> {
    if rot_sd <= 0.0 || n < 3 {
        return None;
    }
    let p = &solution.unscaled_covariance;
    let p_tt = p.fixed_view::<3, 3>(3, 3).into_owned();
    let s_rr = p_tt.try_inverse()?;
    let s_rr = (s_rr + s_rr.transpose()) * 0.5;
    let c = 2.0 * (n as f64 - 1.0) * rot_sd * rot_sd;
    let reduced = (s_rr - Matrix3::identity() * c).cholesky()?;
    let tip = solution.tip.coords;
    let corrected = reduced.solve(&(s_rr * tip));
    let b = tip - corrected;
    // The pivot follows the tip through the mean rotation: pivot = Rbar tip + tbar, and
    // Rbar = cov(pivot, tip) S_RR in the unscaled covariance.
    let rbar = p.fixed_view::<3, 3>(0, 3).into_owned() * s_rr;
    let mut v = nalgebra::Vector6::zeros();
    v.fixed_rows_mut::<3>(0).copy_from(&(rbar * b));
    v.fixed_rows_mut::<3>(3).copy_from(&b);
    Some(v)
}

/// `ln(d)` for finite positive normal `d`, to about 1e-5 absolute: from the exponent
/// bits and a short series for the mantissa. The histogram's bins are 1% wide in `ln`,
/// so this is exact enough, and it runs once per pose in every default calibration
/// (libm's `ln` was 3% of a 1M-pose run). Subnormals and non-finite values take `ln`.
#[inline]
fn fast_ln(d: f64) -> f64 {
    let bits = d.to_bits();
    let exp = ((bits >> 52) & 0x7ff) as i64;
    if exp == 0 || exp == 0x7ff {
        return d.ln();
    }
    // d = m * 2^e with m in [1, 2); ln d = e ln 2 + ln m, and with t = (m-1)/(m+1),
    // ln m = 2 (t + t^3/3 + t^5/5 + t^7/7 + ...), |t| <= 1/3: the terms to t^9 leave
    // under 1e-6.
    let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    let t = (m - 1.0) / (m + 1.0);
    let t2 = t * t;
    let series = t * (2.0 + t2 * (2.0 / 3.0 + t2 * (0.4 + t2 * (2.0 / 7.0 + t2 * (2.0 / 9.0)))));
    (exp - 1023) as f64 * std::f64::consts::LN_2 + series
}

/// A log-spaced histogram of distances, for a streaming median (relative precision
/// 0.5%, any unit from 1e-17 to 1e17, 64 KiB).
#[derive(Clone, Debug)]
struct LogHistogram {
    counts: Vec<u64>,
    zeros: u64,
    n: u64,
}

const HIST_LN_MIN: f64 = -40.0;
const HIST_WIDTH: f64 = 0.01;
const HIST_BINS: usize = 8000;

impl LogHistogram {
    fn new() -> Self {
        LogHistogram {
            counts: vec![0; HIST_BINS],
            zeros: 0,
            n: 0,
        }
    }

    fn add(&mut self, d: f64) {
        self.n += 1;
        if d.is_nan() || d <= 0.0 {
            self.zeros += 1;
            return;
        }
        // Truncation is floor for the non-negative values that index a bin (and it
        // saturates); `f64::floor` is a libm call on baseline x86-64, once per pose.
        let b = (fast_ln(d) - HIST_LN_MIN) / HIST_WIDTH;
        let b = if b > 0.0 {
            (b as usize).min(HIST_BINS - 1)
        } else {
            0
        };
        self.counts[b] += 1;
    }

    fn merge(&mut self, other: &Self) {
        self.n += other.n;
        self.zeros += other.zeros;
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
    }

    /// The `q` quantile (bin centre).
    fn quantile(&self, q: f64) -> f64 {
        let target = (q * self.n as f64).ceil() as u64;
        let mut cum = self.zeros;
        if cum >= target.max(1) {
            return 0.0;
        }
        for (b, &c) in self.counts.iter().enumerate() {
            cum += c;
            if cum >= target {
                return (HIST_LN_MIN + (b as f64 + 0.5) * HIST_WIDTH).exp();
            }
        }
        f64::INFINITY
    }
}

/// The default robust method as a sequence of streaming steps, so that clean data need
/// only two passes and O(1) memory (`--robust auto`).
///
/// ```
/// use pivotcal_core::{Accumulator, Simulation, Solution, Tracker};
/// use pivotcal_core::robust::{AutoPass, RobustConfig};
/// let rec = Simulation::default().generate::<Tracker>();
/// let mut acc = Accumulator::new();
/// for p in &rec.poses { acc.add(p); }                  // pass 1
/// let mut pass = AutoPass::new(Solution::from_accumulator(&acc).unwrap());
/// for p in &rec.poses { pass.add(p); }                 // pass 2
/// let fit = if pass.needs_poses() {
///     // With slips suspected, or a small recording (this one has 500 poses).
///     pass.refine(&rec.poses, &RobustConfig::default()).unwrap()
/// } else {
///     pass.finish()
/// };
/// assert!(fit.outliers.is_empty());
/// ```
#[derive(Clone, Debug)]
pub struct AutoPass<W: Frame> {
    solution: Solution<W>,
    noise: NoiseEstimator<W>,
    stats: ResidualStats,
    hist: LogHistogram,
}

impl<W: Frame> AutoPass<W> {
    /// Starts the residual pass for the least-squares solution of all poses.
    pub fn new(solution: Solution<W>) -> Self {
        AutoPass {
            noise: NoiseEstimator::new(&solution),
            solution,
            stats: ResidualStats::new(),
            hist: LogHistogram::new(),
        }
    }

    /// Adds one pose (in the order of pass 1); returns its residual vector.
    pub fn add(&mut self, pose: &Pose<Tool, W>) -> Vector3<f64> {
        let r = self.noise.add(pose);
        let d = self.stats.add(&r);
        self.hist.add(d);
        r
    }

    /// Combines the passes over two parts of the recording.
    pub fn merge(&mut self, other: &Self) {
        self.noise.merge(&other.noise);
        self.stats.merge(&other.stats);
        self.hist.merge(&other.hist);
    }

    /// The robust scale: the median tip-to-pivot distance of the least-squares fit.
    pub fn median_distance(&self) -> f64 {
        self.hist.quantile(0.5)
    }

    /// The distance beyond which a pose is suspect: [`DETECT_FACTOR`] times the median.
    pub fn detection_limit(&self) -> f64 {
        DETECT_FACTOR * self.median_distance()
    }

    /// True when the poses are needed: then call [`AutoPass::refine`] with them;
    /// otherwise [`AutoPass::finish`] is the answer. Needed when slips are suspected
    /// ([`AutoPass::suspects_slips`]: some pose lies beyond
    /// [`AutoPass::detection_limit`], a few large slips; or the RMS distance exceeds
    /// [`RMS_FACTOR`] times the 10th-percentile distance, so many slips that they make up
    /// the median), and always for recordings of at most [`CHECK_BELOW`] poses, where
    /// the slips pull the least-squares fit so far that its residuals hide them.
    pub fn needs_poses(&self) -> bool {
        self.suspects_slips() || self.stats.len() <= CHECK_BELOW as u64
    }

    /// The streaming tests alone (without the small-recording check of
    /// [`AutoPass::needs_poses`]).
    pub fn suspects_slips(&self) -> bool {
        let f = self.stats.figures();
        f.max_distance > self.detection_limit()
            || f.rms_distance > RMS_FACTOR * self.hist.quantile(0.1)
    }

    /// The answer for clean data: every pose, the one-step solution, the covariance of
    /// the fitted noise model.
    pub fn finish(self) -> RobustFit<W> {
        let fit = self.noise.finish();
        let n = self.stats.len();
        let bias = rotation_noise_bias(&self.solution, n, fit.model.rot_sd);
        let mut cal = Calibration::new(self.solution, &self.stats);
        let mut cov = fit.covariance;
        if let Some(v) = bias {
            // Report the mean squared error of the plain answer, not only its scatter:
            // rotation noise biases least squares (errors in variables), and an
            // ellipsoid that ignores it covers the truth too rarely on narrow cones.
            cov += v * v.transpose();
            let b = v.fixed_rows::<3>(3).into_owned();
            let sd = fit.covariance.fixed_view::<3, 3>(3, 3).trace().sqrt();
            if b.norm() > 0.5 * sd {
                cal.warnings.push(Warning::RotationBias {
                    rot_sd_deg: fit.model.rot_sd_deg(),
                    bias: b.norm(),
                    scatter: sd,
                });
            }
        }
        set_covariance(&mut cal, &cov);
        RobustFit {
            calibration: cal,
            outliers: Vec::new(),
            rule: None,
            threshold: None,
            noise: fit.model,
            iterations: 0,
        }
    }

    /// Runs [`ransac`] on the poses (the same ones, in the same order, as the passes
    /// saw). If the consensus rejects no pose beyond [`DETECT_FACTOR`] times the median
    /// distance of its inliers (the streaming test's limit, now judged against a fit the
    /// slips cannot pull), there are no slips and the answer is [`AutoPass::finish`]'s:
    /// every pose, the plain one-step solution. A refusal (no consensus) stands.
    /// Recordings shorter than [`SHORT_RECORDING`] then face the deleted-residual test
    /// (and those shorter than [`MIN_CONSENSUS`], too short for [`ransac`], only that).
    pub fn refine(
        self,
        poses: &[Pose<Tool, W>],
        config: &RobustConfig,
    ) -> Result<RobustFit<W>, CalibrationError> {
        if poses.len() < MIN_CONSENSUS {
            // Too short for a consensus, and for the streaming tests (their quantiles of
            // four or five distances say little): the exact test of each pose against
            // the others decides.
            return self.unless_discordant(poses);
        }
        let fit = match ransac(poses, config) {
            Ok(fit) => fit,
            Err(e @ (CalibrationError::NoConsensus(_) | CalibrationError::TwoPivots { .. })) => {
                return Err(e)
            }
            // A degenerate subset while the whole recording solves: nothing to reject.
            Err(e) if self.suspects_slips() => return Err(e),
            Err(_) => return self.unless_discordant(poses),
        };
        if !has_gross_outliers(&fit, poses) {
            return self.unless_discordant(poses);
        }
        Ok(fit)
    }

    /// [`AutoPass::finish`], unless the recording is shorter than [`SHORT_RECORDING`]
    /// and [`discordant_pose`] finds a pose the others predict worse than their noise
    /// allows (in so few poses, a median-based scale is too rough to tell a slip from
    /// the noise). That pose is then rejected, or, when fewer than [`MIN_CONSENSUS`]
    /// poses would remain, the recording is refused.
    fn unless_discordant(self, poses: &[Pose<Tool, W>]) -> Result<RobustFit<W>, CalibrationError> {
        let n = poses.len();
        if n >= SHORT_RECORDING {
            return Ok(self.finish());
        }
        let Some((k, distance, p_value)) = discordant_pose(poses) else {
            return Ok(self.finish());
        };
        if n - 1 < MIN_CONSENSUS {
            return Err(CalibrationError::NoConsensus(format!(
                "one of the {n} poses lies {distance:.3} from the pivot the others agree on, beyond their noise (p = {p_value:.1e}): the tip slipped, and with fewer than {MIN_CONSENSUS} poses left no consensus can set a slip aside. Record again, longer, holding the tip firmly in one divot"
            )));
        }
        let mask: Vec<bool> = (0..n).map(|i| i != k).collect();
        let sol = solve_mask(poses, &mask)?;
        let (mut cal, fit) = calibrate_subset(sol, poses, |i| mask[i]);
        let rule = RejectionRule::Discordant { distance, p_value };
        cal.warnings.push(Warning::Rejected {
            rejected: 1,
            total: n,
            rule: rule.clone(),
        });
        Ok(RobustFit {
            calibration: cal,
            outliers: vec![k],
            rule: Some(rule),
            threshold: None,
            noise: fit.model,
            iterations: n,
        })
    }
}

/// `--robust auto` on poses in memory: the same decisions as the streaming
/// [`AutoPass`].
pub fn auto<W: Frame>(
    poses: &[Pose<Tool, W>],
    config: &RobustConfig,
) -> Result<RobustFit<W>, CalibrationError> {
    let mut acc = Accumulator::new();
    for p in poses {
        acc.add(p);
    }
    let sol = Solution::from_accumulator(&acc);
    let sol = match sol {
        Ok(s) => s,
        // Degenerate over all poses: only a consensus subset could still calibrate.
        Err(_) if poses.len() >= 6 => return ransac(poses, config),
        Err(e) => return Err(e),
    };
    let mut pass = AutoPass::new(sol);
    for p in poses {
        pass.add(p);
    }
    if pass.needs_poses() {
        pass.refine(poses, config)
    } else {
        Ok(pass.finish())
    }
}

/// The report's one-step method with the honest covariance of the fitted noise model: every pose.
pub fn plain<W: Frame>(poses: &[Pose<Tool, W>]) -> Result<RobustFit<W>, CalibrationError> {
    let mut acc = Accumulator::new();
    for p in poses {
        acc.add(p);
    }
    let sol = Solution::from_accumulator(&acc)?;
    let (cal, fit) = calibrate_subset(sol, poses, |_| true);
    Ok(RobustFit {
        calibration: cal,
        outliers: Vec::new(),
        rule: None,
        threshold: None,
        noise: fit.model,
        iterations: 0,
    })
}

/// True when the fit rejected some pose beyond [`DETECT_FACTOR`] times the median
/// tip-to-pivot distance of its inliers: a slip, not a tail of the noise.
fn has_gross_outliers<W: Frame>(fit: &RobustFit<W>, poses: &[Pose<Tool, W>]) -> bool {
    if fit.outliers.is_empty() {
        return false;
    }
    let cal = &fit.calibration;
    let d = |p: &Pose<Tool, W>| cal.residual(p).norm();
    let mut out = fit.outliers.iter().peekable();
    let mut inl = Vec::with_capacity(poses.len());
    for (i, p) in poses.iter().enumerate() {
        if out.peek() == Some(&&i) {
            out.next();
        } else {
            inl.push(d(p));
        }
    }
    if inl.is_empty() {
        return true;
    }
    let mid = inl.len() / 2;
    let (_, med, _) = inl.select_nth_unstable_by(mid, f64::total_cmp);
    let limit = DETECT_FACTOR * *med;
    fit.outliers.iter().any(|&i| d(&poses[i]) > limit)
}

/// A hypothesis from three poses, or `None` when they do not determine a tip.
fn minimal_fit<W: Frame>(
    poses: &[Pose<Tool, W>],
    idx: [usize; 3],
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let mut acc = Accumulator::new();
    for &i in &idx {
        acc.add(&poses[i]);
    }
    let s = Solution::from_accumulator(&acc).ok()?;
    Some((s.tip.coords, s.pivot.coords))
}

/// Least-quantile-of-squares (or MSAC with a threshold) search over minimal sets.
/// Returns the best tip, pivot, its score distance and the hypotheses drawn.
fn search<W: Frame>(
    poses: &[Pose<Tool, W>],
    candidates: &[usize],
    config: &RobustConfig,
    rng: &mut ChaCha8Rng,
) -> Option<(Vector3<f64>, Vector3<f64>, f64, usize)> {
    let m = candidates.len();
    if m < 3 {
        return None;
    }
    // The score is the distance of the h-th closest pose, h at least the smallest
    // consensus accepted: with fewer, the three poses of the minimal set (which fit
    // themselves almost exactly) would make the score, and a clean short recording
    // would look like three agreeing poses among scattered ones.
    let k = ((LQS_QUANTILE * m as f64).ceil() as usize)
        .max(MIN_CONSENSUS)
        .clamp(1, m)
        - 1;
    let mut scratch = vec![0.0; m];
    let mut best: Option<(Vector3<f64>, Vector3<f64>, f64)> = None;
    let mut needed = config.max_iterations;
    let min_iterations = 50.min(config.max_iterations);
    let mut drawn = 0;
    while drawn < needed.max(min_iterations) && drawn < config.max_iterations {
        drawn += 1;
        let a = rng.random_range(0..m);
        let mut b = rng.random_range(0..m - 1);
        if b >= a {
            b += 1;
        }
        let mut c = rng.random_range(0..m - 2);
        for lo in [a.min(b), a.max(b)] {
            if c >= lo {
                c += 1;
            }
        }
        let Some((tip, pivot)) = minimal_fit(poses, [candidates[a], candidates[b], candidates[c]])
        else {
            continue;
        };
        for (s, &i) in scratch.iter_mut().zip(candidates) {
            *s = distance(&tip, &pivot, &poses[i]);
        }
        let score = match config.threshold {
            Some(t) => scratch.iter().map(|d| d.min(t).powi(2)).sum::<f64>(),
            None => {
                let (_, kth, _) = scratch.select_nth_unstable_by(k, f64::total_cmp);
                *kth
            }
        };
        if best.as_ref().is_none_or(|b| score < b.2) {
            // Inlier ratio estimate for the stopping rule.
            let limit = config.threshold.unwrap_or(3.0 * score);
            let inl = candidates
                .iter()
                .filter(|&&i| distance(&tip, &pivot, &poses[i]) <= limit)
                .count();
            let w = (inl as f64 / m as f64).clamp(1e-3, 1.0);
            let denom = (1.0 - w.powi(3)).ln();
            needed = if denom < 0.0 {
                ((1.0 - config.confidence).ln() / denom)
                    .ceil()
                    .min(config.max_iterations as f64) as usize
            } else {
                1
            };
            best = Some((tip, pivot, score));
        }
    }
    let (tip, pivot, score) = best?;
    let limit = match config.threshold {
        Some(t) => t,
        None => 3.0 * score,
    };
    Some((tip, pivot, limit, drawn))
}

/// Iterates least squares on the inliers and re-judges every pose with the fitted noise
/// model (or the user's distance) until the inlier set is stable.
fn consensus_refit<W: Frame>(
    poses: &[Pose<Tool, W>],
    mut inliers: Vec<bool>,
    threshold: Option<f64>,
) -> Result<(Solution<W>, Vec<bool>, NoiseModel), CalibrationError> {
    let chi = ChiSquared::new(3.0)
        .expect("valid dof")
        .inverse_cdf(INLIER_LEVEL);
    let mut last = None;
    for _ in 0..30 {
        let sol = solve_mask(poses, &inliers)?;
        let mut est = NoiseEstimator::new(&sol);
        for (p, &m) in poses.iter().zip(&inliers) {
            if m {
                est.add(p);
            }
        }
        let model = est.finish().model;
        let tip = sol.tip.coords;
        let floor = (1e-12 * tip.norm().max(1.0)).powi(2);
        let mut m = NoiseModel {
            trans_sd: model.trans_sd.max(floor.sqrt()),
            rot_sd: model.rot_sd,
        };
        // The moments keep the model's shape; its scale comes from the median squared
        // Mahalanobis distance of the inliers (chi-square(3) median 2.366), so that slips
        // just inside the limit cannot inflate the limit and let themselves in.
        let mut m2: Vec<f64> = poses
            .iter()
            .zip(&inliers)
            .filter(|(_, &u)| u)
            .filter_map(|(p, _)| {
                let r = sol.residual(p);
                m.residual_covariance(p.rotation(), &tip)
                    .try_inverse()
                    .map(|w| r.dot(&(w * r)))
            })
            .collect();
        if !m2.is_empty() {
            let mid = m2.len() / 2;
            let (_, med, _) = m2.select_nth_unstable_by(mid, f64::total_cmp);
            let k = (*med / CHI2_3_MEDIAN).sqrt() * small_sample_factor(m2.len());
            if k.is_finite() && k > 0.0 {
                m.trans_sd = (m.trans_sd * k).max(floor.sqrt());
                m.rot_sd *= k;
            }
        }
        let next: Vec<bool> = poses
            .iter()
            .map(|p| {
                let r = sol.residual(p);
                match threshold {
                    Some(t) => r.norm() <= t,
                    None => match m.residual_covariance(p.rotation(), &tip).try_inverse() {
                        Some(w) => r.dot(&(w * r)) <= chi,
                        None => false,
                    },
                }
            })
            .collect();
        let stable = next == inliers;
        inliers = next;
        last = Some((sol, model));
        if stable {
            break;
        }
    }
    let (sol, model) = last.expect("at least one round");
    // The last judgement may have changed the set: solve once more on it.
    let sol = if inliers.iter().filter(|&&m| m).count() == sol.poses {
        sol
    } else {
        solve_mask(poses, &inliers)?
    };
    Ok((sol, inliers, model))
}

/// Rousseeuw's small-sample correction of a median-based scale, `1 + 5 / (m - 6)` for
/// `m` poses and 6 unknowns (Rousseeuw & Leroy, *Robust Regression and Outlier
/// Detection*, 1987, p. 202). The consensus chooses the poses that fit best and the fit
/// follows them, so at small `m` their median residual understates the noise; without
/// the factor a 30-pose clean recording locks onto a tight subset about one time in a
/// hundred (and may even be refused as two groups).
fn small_sample_factor(m: usize) -> f64 {
    if m > 7 {
        1.0 + 5.0 / (m as f64 - 6.0)
    } else {
        6.0
    }
}

fn outlier_list(inliers: &[bool]) -> Vec<usize> {
    inliers
        .iter()
        .enumerate()
        .filter(|(_, &m)| !m)
        .map(|(i, _)| i)
        .collect()
}

/// RANSAC over minimal sets of three poses with a least-squares refit on the consensus
/// (`--robust ransac`). Refuses with [`CalibrationError::NoConsensus`] when fewer than
/// `config.min_inlier_fraction` of the poses (or fewer than 6) agree, or when the
/// rejected poses hold a second consensus nearly as large (two pivots in one
/// recording).
pub fn ransac<W: Frame>(
    poses: &[Pose<Tool, W>],
    config: &RobustConfig,
) -> Result<RobustFit<W>, CalibrationError> {
    let n = poses.len();
    if n < 6 {
        return Err(CalibrationError::TooFewPoses {
            found: n,
            needed: 6,
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let all: Vec<usize> = (0..n).collect();
    let (tip, pivot, limit, drawn) = search(poses, &all, config, &mut rng).ok_or_else(|| {
        CalibrationError::NoConsensus(
            "no three poses determine a tip: the motion is too small or degenerate".into(),
        )
    })?;
    let start: Vec<bool> = poses
        .iter()
        .map(|p| distance(&tip, &pivot, p) <= limit)
        .collect();
    if start.iter().filter(|&&m| m).count() < MIN_CONSENSUS {
        return Err(refusal(poses, &start, &pivot, limit, config, &mut rng));
    }
    let (sol, inliers, _) = consensus_refit(poses, start, config.threshold)?;
    let used = inliers.iter().filter(|&&m| m).count();
    let needed = ((config.min_inlier_fraction * n as f64).ceil() as usize).max(6);
    let max_inlier = poses
        .iter()
        .zip(&inliers)
        .filter(|(_, &m)| m)
        .map(|(p, _)| sol.residual(p).norm())
        .fold(0.0, f64::max);
    if used < needed {
        return Err(refusal(
            poses,
            &inliers,
            &sol.pivot.coords,
            max_inlier,
            config,
            &mut rng,
        ));
    }
    // A second group of poses agreeing on another pivot: refuse rather than pick one.
    let rest: Vec<usize> = outlier_list(&inliers);
    if rest.len() >= needed && rest.len() * 2 >= used {
        let second = RobustConfig {
            threshold: Some(max_inlier.max(f64::MIN_POSITIVE)),
            max_iterations: 300,
            ..*config
        };
        if let Some((t2, p2, lim2, _)) = search(poses, &rest, &second, &mut rng) {
            let agree = rest
                .iter()
                .filter(|&&i| distance(&t2, &p2, &poses[i]) <= lim2)
                .count();
            if agree * 2 >= used && agree >= needed {
                return Err(CalibrationError::TwoPivots {
                    first: used,
                    second: agree,
                    poses: n,
                    distance: (p2 - sol.pivot.coords).norm(),
                });
            }
        }
    }
    let outliers = outlier_list(&inliers);
    let (mut cal, fit) = calibrate_subset(sol, poses, |i| inliers[i]);
    let rule = (!outliers.is_empty()).then(|| match config.threshold {
        Some(threshold) => RejectionRule::Threshold { threshold },
        None => RejectionRule::NoiseModel {
            level: INLIER_LEVEL,
            trans_sd: fit.model.trans_sd,
            rot_sd_deg: fit.model.rot_sd_deg(),
            max_inlier,
        },
    });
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
        threshold: config.threshold,
        noise: fit.model,
        iterations: drawn,
    })
}

fn no_consensus(agree: usize, n: usize, limit: f64) -> CalibrationError {
    CalibrationError::NoConsensus(format!(
        "only {agree} of {n} poses agree on one pivot within {limit:.3}, and the others agree on no second one: the tip slipped too often. Record again holding the tip firmly in one divot"
    ))
}

/// Why too few poses agree: when the poses outside the consensus (`agreeing` false)
/// hold a consensus of their own within the same `limit`, the tip visited two divots
/// ([`CalibrationError::TwoPivots`]); otherwise they scatter, and the tip slipped
/// ([`CalibrationError::NoConsensus`]).
fn refusal<W: Frame>(
    poses: &[Pose<Tool, W>],
    agreeing: &[bool],
    pivot: &Vector3<f64>,
    limit: f64,
    config: &RobustConfig,
    rng: &mut ChaCha8Rng,
) -> CalibrationError {
    let agree = agreeing.iter().filter(|&&m| m).count();
    let rest = outlier_list(agreeing);
    if rest.len() >= MIN_CONSENSUS {
        let second = RobustConfig {
            threshold: Some(limit.max(f64::MIN_POSITIVE)),
            max_iterations: 300,
            ..*config
        };
        if let Some((t2, p2, lim2, _)) = search(poses, &rest, &second, rng) {
            let other = rest
                .iter()
                .filter(|&&i| distance(&t2, &p2, &poses[i]) <= lim2)
                .count();
            if other >= MIN_CONSENSUS {
                return CalibrationError::TwoPivots {
                    first: agree,
                    second: other,
                    poses: poses.len(),
                    distance: (p2 - pivot).norm(),
                };
            }
        }
    }
    no_consensus(agree, poses.len(), limit)
}

/// Significance below which [`discordant_pose`] calls a pose a slip (after the
/// Bonferroni correction for testing every pose).
pub const DISCORDANCE_LEVEL: f64 = 1e-3;

/// A pose that disagrees with the others beyond their noise, in a recording too short
/// for a consensus fit (fewer than [`MIN_CONSENSUS`] poses): the outlier test by
/// deleted residuals (Cook & Weisberg, *Residuals and Influence in Regression*, 1982,
/// ch. 2.2). Each pose in turn is predicted by the least squares of the others; with
/// isotropic Gaussian noise of variance `s^2` its prediction error `e` has covariance
/// `s^2 (I + J P J^T)` (`J = [I | -R_i]`, `P` the others' unscaled covariance), and
/// `e^T (I + J P J^T)^-1 e / (3 s_(i)^2)`, with `s_(i)^2` the others' residual variance,
/// is `F(3, 3(n-1) - 6)`: exact, whatever the noise level. Returns the most discordant
/// pose's index, its distance from the others' pivot and its Bonferroni-corrected
/// p-value, when that is below [`DISCORDANCE_LEVEL`].
fn discordant_pose<W: Frame>(poses: &[Pose<Tool, W>]) -> Option<(usize, f64, f64)> {
    let n = poses.len();
    let mut worst: Option<(usize, f64, f64)> = None;
    for i in 0..n {
        let mut acc = Accumulator::new();
        for (j, p) in poses.iter().enumerate() {
            if j != i {
                acc.add(p);
            }
        }
        let dof = (3 * (n - 1)).saturating_sub(6);
        let Ok(sol) = Solution::from_accumulator(&acc) else {
            continue;
        };
        if dof == 0 {
            continue;
        }
        let s2 = sol.sum_squares / dof as f64;
        if s2.is_nan() || s2 <= 0.0 {
            continue;
        }
        let p = &poses[i];
        let e = sol.residual(p);
        let mut j = nalgebra::Matrix3x6::zeros();
        j.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        j.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-p.rotation()));
        let v = Matrix3::identity() + j * sol.unscaled_covariance * j.transpose();
        let Some(w) = v.try_inverse() else {
            continue;
        };
        let f = e.dot(&(w * e)) / (3.0 * s2);
        let Ok(dist) = FisherSnedecor::new(3.0, dof as f64) else {
            continue;
        };
        let pval = (dist.sf(f) * n as f64).min(1.0);
        if worst.is_none_or(|w| pval < w.2) {
            worst = Some((i, e.norm(), pval));
        }
    }
    worst.filter(|w| w.2 < DISCORDANCE_LEVEL)
}

/// An M-estimator by iteratively reweighted least squares (`--robust irls`), started
/// from the least-quantile-of-squares fit, with the scale fixed from that start
/// (median inlier distance / 1.538, the median of a chi(3) variable). Poses left with
/// zero weight (Tukey) are the outliers.
pub fn irls<W: Frame>(
    poses: &[Pose<Tool, W>],
    estimator: MEstimator,
    config: &RobustConfig,
) -> Result<RobustFit<W>, CalibrationError> {
    let n = poses.len();
    if n < 6 {
        return Err(CalibrationError::TooFewPoses {
            found: n,
            needed: 6,
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let all: Vec<usize> = (0..n).collect();
    let (mut tip, mut pivot, limit, _) = search(poses, &all, config, &mut rng)
        .ok_or_else(|| CalibrationError::NoConsensus("no three poses determine a tip".into()))?;
    let mut inl: Vec<f64> = poses
        .iter()
        .map(|p| distance(&tip, &pivot, p))
        .filter(|&d| d <= limit)
        .collect();
    if inl.len() < 6 {
        return Err(no_consensus(inl.len(), n, limit));
    }
    let mid = inl.len() / 2;
    let (_, med, _) = inl.select_nth_unstable_by(mid, f64::total_cmp);
    let sigma = (*med / 1.538).max(1e-12 * tip.norm().max(1.0));
    let weight = |u: f64| match estimator {
        MEstimator::Tukey => {
            let c = TUKEY_C;
            if u < c {
                (1.0 - (u / c).powi(2)).powi(2)
            } else {
                0.0
            }
        }
        MEstimator::Huber => {
            let k = HUBER_K;
            if u <= k {
                1.0
            } else {
                k / u
            }
        }
    };
    let mut iterations = 0;
    let mut weights = vec![1.0; n];
    let mut sol = None;
    for it in 0..100 {
        iterations = it + 1;
        for (w, p) in weights.iter_mut().zip(poses) {
            *w = weight(distance(&tip, &pivot, p) / sigma);
        }
        let (s, _) = weighted_solve(poses, |i, _| {
            (weights[i] > 0.0).then(|| Matrix3::identity() * weights[i])
        })?;
        let moved = (s.tip.coords - tip).norm() + (s.pivot.coords - pivot).norm();
        tip = s.tip.coords;
        pivot = s.pivot.coords;
        sol = Some(s);
        if moved <= 1e-10 * tip.norm().max(1.0) {
            break;
        }
    }
    let sol = sol.expect("one iteration");
    for (w, p) in weights.iter_mut().zip(poses) {
        *w = weight(distance(&tip, &pivot, p) / sigma);
    }
    let used: Vec<bool> = weights.iter().map(|&w| w > 0.0).collect();
    // Sandwich covariance of an M-estimator (Huber 1967): H^-1 M H^-1 with the bread H
    // the Hessian of sum rho(|r_i| / sigma), not the weighted normal matrix (the weights
    // fall with the distance, so the estimate responds to the data less than the
    // weights alone say, and `P_w M P_w` is too small: 86% coverage for a 95%
    // ellipsoid), and the meat M = sum w_i^2 J_i^T r_i r_i^T J_i.
    let mut bread = Matrix6::zeros();
    let mut meat = Matrix6::zeros();
    let mut stats = ResidualStats::new();
    for (p, &w) in poses.iter().zip(&weights) {
        if w > 0.0 {
            let r = sol.residual(p);
            stats.add(&r);
            let u = r.norm() / sigma;
            let curvature = weight_slope_over_u(estimator, u) / (sigma * sigma);
            let h = Matrix3::identity() * w + r * r.transpose() * curvature;
            bread += crate::noise::jt_m_j(p.rotation(), &h);
            meat += crate::noise::jt_m_j(p.rotation(), &(r * r.transpose() * (w * w)));
        }
    }
    let m = used.iter().filter(|&&u| u).count() as f64;
    // The residuals of the fit are shorter than the errors by the leverage: 3m numbers,
    // 6 unknowns.
    let meat = meat * (3.0 * m / (3.0 * m - 6.0).max(1.0));
    let bread_inv = bread
        .try_inverse()
        .filter(|b| (0..6).all(|i| b[(i, i)] > 0.0))
        .unwrap_or(sol.unscaled_covariance);
    let cov = bread_inv * meat * bread_inv.transpose();
    let outliers = outlier_list(&used);
    let mut acc = Accumulator::new();
    for (p, &u) in poses.iter().zip(&used) {
        if u {
            acc.add(p);
        }
    }
    let motion = Motion::from_s_rr(&acc.s_rr(), acc.len());
    check_motion(&motion, acc.len() as usize)?;
    let noise_sol = Solution {
        motion,
        poses: acc.len() as usize,
        ..sol
    };
    let (_, fit) = calibrate_subset(noise_sol.clone(), poses, |i| used[i]);
    let mut cal = Calibration::new(noise_sol, &stats);
    set_covariance(&mut cal, &cov);
    // The sandwich's meat is a sum over poses, so its own uncertainty is that of m
    // samples, not 3m: the ellipsoid's radius takes the F quantile with m - 6 degrees of
    // freedom (as cluster-robust covariances do), which matters below ~100 poses.
    cal.dof = (m as usize).saturating_sub(6).max(1);
    let rule = (!outliers.is_empty()).then_some(RejectionRule::Tukey { limit: 5.0 * sigma });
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
        threshold: Some(5.0 * sigma).filter(|_| estimator == MEstimator::Tukey),
        noise: fit.model,
        iterations,
    })
}

/// `w'(u) / u` for the weight function of [`irls`]: with `u = |r| / sigma`, the
/// Hessian of `rho(|r| / sigma)` along `r` is `w I + (w'(u) / (u sigma^2)) r r^T`.
fn weight_slope_over_u(estimator: MEstimator, u: f64) -> f64 {
    match estimator {
        MEstimator::Tukey => {
            let c = TUKEY_C;
            if u < c {
                -4.0 / (c * c) * (1.0 - (u / c).powi(2))
            } else {
                0.0
            }
        }
        MEstimator::Huber => {
            let k = HUBER_K;
            if u <= k {
                0.0
            } else {
                -k / (u * u * u)
            }
        }
    }
}

/// Tukey's biweight constant of [`irls`] (robust standard deviations of distance).
const TUKEY_C: f64 = 5.0;
/// Huber's constant of [`irls`].
const HUBER_K: f64 = 2.5;

/// PLUS / IGSIO's iterative 3-sigma rejection of equation rows (`--robust sigma3`),
/// reproduced for users who compare with PLUS. Each pose gives three rows of
/// `[R_i | -I] [tip; pivot] = -t_i`; after each solve, rows with `|d - mean(d)| >= 3 *
/// stdev(d)` (population standard deviation over the remaining rows) are removed, until
/// none is or at most 8 rows remain (then PLUS fails, and so do we). PLUS solves by
/// LSQR; we solve the same least-squares problem by QR. A pose with any row removed is
/// reported as an outlier; the tip and pivot are PLUS's (from the remaining rows).
pub fn sigma3<W: Frame>(poses: &[Pose<Tool, W>]) -> Result<RobustFit<W>, CalibrationError> {
    const MIN_ROWS: usize = 8;
    const MULTIPLIER: f64 = 3.0;
    let n = poses.len();
    let mut rows: Vec<usize> = (0..3 * n).collect();
    let row = |k: usize| -> ([f64; 6], f64) {
        let p = &poses[k / 3];
        let c = k % 3;
        let r = p.rotation();
        let mut a = [0.0; 6];
        a[0] = r[(c, 0)];
        a[1] = r[(c, 1)];
        a[2] = r[(c, 2)];
        a[3 + c] = -1.0;
        (a, -p.translation()[c])
    };
    let mut iterations = 0;
    let (x, p_inv) = loop {
        iterations += 1;
        if rows.len() <= MIN_ROWS {
            return Err(CalibrationError::NoConsensus(format!(
                "PLUS's 3-sigma rejection left only {} equations (it needs more than {MIN_ROWS})",
                rows.len()
            )));
        }
        let mut a = DMatrix::zeros(rows.len(), 6);
        let mut b = DVector::zeros(rows.len());
        for (i, &k) in rows.iter().enumerate() {
            let (ar, br) = row(k);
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
            break (x, &rinv * rinv.transpose());
        }
        rows = keep;
    };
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
        let (a, b) = row(k);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Simulation, Tracker};

    #[test]
    fn histogram_median_is_within_half_a_percent() {
        let mut h = LogHistogram::new();
        for i in 1..=1001 {
            h.add(i as f64 * 1e-3);
        }
        let m = h.quantile(0.5);
        assert!((m / 0.501 - 1.0).abs() < 0.006, "{m}");
    }

    #[test]
    fn auto_on_clean_data_is_the_one_step_answer() {
        for seed in 0..10 {
            let rec = Simulation {
                poses: 300,
                rot_noise_deg: 0.1,
                seed,
                ..Default::default()
            }
            .generate::<Tracker>();
            let fit = auto(&rec.poses, &RobustConfig::default()).unwrap();
            assert!(fit.outliers.is_empty(), "seed {seed}: {:?}", fit.outliers);
            let qr = crate::one_step_stacked(&rec.poses).unwrap();
            assert!((fit.calibration.tip.coords - qr.tip.coords).norm() < 1e-9 * 200.0);
        }
    }

    #[test]
    fn ransac_finds_the_slips() {
        let rec = Simulation {
            poses: 200,
            outlier_fraction: 0.4,
            seed: 7,
            ..Default::default()
        }
        .generate::<Tracker>();
        let fit = ransac(&rec.poses, &RobustConfig::default()).unwrap();
        let err = (fit.calibration.tip.coords - rec.tip.coords).norm();
        assert!(err < 0.3, "tip error {err}");
        // The slips are rejected; few clean poses are.
        let clean_rejected = fit.outliers.iter().filter(|&&i| !rec.slipped[i]).count();
        assert!(clean_rejected <= 3, "{clean_rejected} clean poses rejected");
        let slips_kept = rec
            .slipped
            .iter()
            .enumerate()
            .filter(|(i, &s)| s && !fit.outliers.contains(i))
            .count();
        assert!(slips_kept <= 2, "{slips_kept} slips kept");
    }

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

    /// The rotation-noise bias of three poses, against the formula worked from the
    /// accumulator's own sums rather than from the solution's covariance: the tip's
    /// bias `b = tip - (S_RR - 2 (n - 1) s_r^2 I)^-1 S_RR tip`, the pivot's `Rbar b`.
    #[test]
    fn rotation_noise_bias_of_three_poses_is_the_formula() {
        let rec = Simulation {
            poses: 3,
            noise: 0.0,
            rot_noise_deg: 0.0,
            seed: 4,
            ..Default::default()
        }
        .generate::<Tracker>();
        let mut acc = Accumulator::new();
        rec.poses.iter().for_each(|p| acc.add(p));
        let sol = Solution::from_accumulator(&acc).unwrap();
        let rot_sd = 0.01;
        let v = rotation_noise_bias(&sol, 3, rot_sd).expect("a bias at three poses");
        let s_rr = acc.s_rr();
        let tip = sol.tip.coords;
        let reduced = s_rr - Matrix3::identity() * (2.0 * 2.0 * rot_sd * rot_sd);
        let b = tip - reduced.try_inverse().unwrap() * (s_rr * tip);
        let pb = acc.mean_rotation() * b;
        assert!(b.norm() > 1e-3, "{b}");
        for i in 0..3 {
            assert!((v[3 + i] - b[i]).abs() <= 1e-9 * b.norm(), "{v} vs {b}");
            assert!((v[i] - pb[i]).abs() <= 1e-9 * b.norm(), "{v} vs {pb}");
        }
    }
}

#[cfg(test)]
mod fast_ln_tests {
    /// Against libm's `ln` over the whole range the histogram covers.
    #[test]
    fn fast_ln_is_within_1e5_of_ln() {
        let mut d = 1e-17;
        while d < 1e17 {
            for k in 0..50 {
                let x = d * (1.0 + k as f64 / 50.0);
                assert!((super::fast_ln(x) - x.ln()).abs() < 1e-5, "{x}");
            }
            d *= 2.0;
        }
        assert_eq!(super::fast_ln(1.0), 0.0);
        assert!((super::fast_ln(5e-320) - 5e-320f64.ln()).abs() < 1e-9);
    }

    /// Zero and not-a-number distances count towards the streaming median as zeros: three
    /// of four at zero put the median (and the 75% quantile) at 0, and the largest at the
    /// bin of the one positive distance (5, within the bin's 0.5%).
    #[test]
    fn zero_distances_count_as_zeros_in_the_histogram() {
        let mut h = super::LogHistogram::new();
        for d in [0.0, 5.0, f64::NAN, -1.0] {
            h.add(d);
        }
        assert_eq!(h.quantile(0.5), 0.0);
        assert_eq!(h.quantile(0.75), 0.0);
        let top = h.quantile(1.0);
        assert!((top / 5.0 - 1.0).abs() < 0.006, "{top}");
    }

    /// Merging adds the zeros of both halves: two zeros here and one there, with one
    /// positive distance, put the median and the 75% quantile of the four at 0.
    #[test]
    fn merged_histograms_add_their_zeros() {
        let mut a = super::LogHistogram::new();
        a.add(0.0);
        a.add(0.0);
        let mut b = super::LogHistogram::new();
        b.add(0.0);
        b.add(5.0);
        a.merge(&b);
        assert_eq!(a.quantile(0.5), 0.0);
        assert_eq!(a.quantile(0.75), 0.0);
        let top = a.quantile(1.0);
        assert!((top / 5.0 - 1.0).abs() < 0.006, "{top}");
    }
}
