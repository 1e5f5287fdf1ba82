//! [`auto`] (`--robust auto`, the CLI default): least squares, then one streaming pass
//! that looks for slips, refined in memory only where it finds some or the recording
//! is short.

use super::ransac::ransac;
use super::shared::{
    calibrate_subset, discordant_pose, solve_mask, RobustConfig, RobustFit, MIN_CONSENSUS,
};
use crate::accumulator::Accumulator;
use crate::error::CalibrationError;
use crate::figures::ResidualStats;
use crate::frame::{Frame, Tool};
use crate::noise::NoiseEstimator;
use crate::pose::Pose;
use crate::solution::{Calibration, Solution};
use crate::warning::{RejectionRule, Warning};
use crate::weighted::set_covariance;
use nalgebra::{Matrix3, Vector3};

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

/// Recordings of fewer poses than this are also checked pose by pose with the exact
/// deleted-residual test ([`AutoPass::refine`]): below it the consensus fit's median
/// scale, over a handful of poses, is too rough to reject a slip of a few noise levels.
pub const SHORT_RECORDING: usize = 12;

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

    /// Against libm's `ln` over the whole range the histogram covers.
    #[test]
    fn fast_ln_is_within_1e5_of_ln() {
        let mut d = 1e-17;
        while d < 1e17 {
            for k in 0..50 {
                let x = d * (1.0 + k as f64 / 50.0);
                assert!((fast_ln(x) - x.ln()).abs() < 1e-5, "{x}");
            }
            d *= 2.0;
        }
        assert_eq!(fast_ln(1.0), 0.0);
        assert!((fast_ln(5e-320) - 5e-320f64.ln()).abs() < 1e-9);
    }

    /// Zero and not-a-number distances count towards the streaming median as zeros: three
    /// of four at zero put the median (and the 75% quantile) at 0, and the largest at the
    /// bin of the one positive distance (5, within the bin's 0.5%).
    #[test]
    fn zero_distances_count_as_zeros_in_the_histogram() {
        let mut h = LogHistogram::new();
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
        let mut a = LogHistogram::new();
        a.add(0.0);
        a.add(0.0);
        let mut b = LogHistogram::new();
        b.add(0.0);
        b.add(5.0);
        a.merge(&b);
        assert_eq!(a.quantile(0.5), 0.0);
        assert_eq!(a.quantile(0.75), 0.0);
        let top = a.quantile(1.0);
        assert!((top / 5.0 - 1.0).abs() < 0.006, "{top}");
    }
}
