//! Messy real recordings: motion before and after the pivoting, and several divots.
//!
//! The tip is the same all along a recording; what changes is where it rests. With a
//! tip estimate, each pose gives a tracker-frame tip position `p_i = R_i tip + t_i`,
//! which stays put (within the noise) while the tip rests in a divot and moves while
//! the user picks the tool up, carries it to the next divot or puts it away. So:
//!
//! 1. solve short windows of consecutive poses; the windows that pivot cleanly (RMS
//!    distance within 3x the median window's) give a robust first tip (their
//!    coordinate-wise median) and the noise scale;
//! 2. walk the poses in time, cutting a segment wherever `p_i` leaves the running
//!    centre of the current one by more than 6 noise scales; short segments are motion
//!    (trimmed), and segments whose centres agree are the same divot;
//! 3. solve one tip with one pivot per divot (the centred sums of each divot's poses
//!    add up: `tip = -(sum_k S_RR^k)^{-1} sum_k S_Rt^k`), and repeat 2-3 with the new
//!    tip until the segmentation is stable.
//!
//! Distances between the pivots check the result against a phantom with known divot
//! spacing.

use crate::accumulator::Accumulator;
use crate::error::CalibrationError;
use crate::frame::{Frame, Tool};
use crate::motion::Motion;
use crate::pose::Pose;
use crate::solution::{check_motion, Solution};
use nalgebra::{Matrix3, Vector3};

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
    /// `(i, j, distance)` between pivots `i < j`.
    pub distances: Vec<(usize, usize, f64)>,
    /// RMS tip-to-pivot distance of the poses used.
    pub rms_distance: f64,
    /// The motion of the poses used.
    pub motion: Motion,
    frame: std::marker::PhantomData<W>,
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
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// A first tip and the noise scale from windows of consecutive poses.
fn window_start<W: Frame>(poses: &[Pose<Tool, W>]) -> Option<(Vector3<f64>, f64, usize)> {
    let n = poses.len();
    let w = (n / 20).clamp(12, 60);
    let mut tips = Vec::new();
    let mut i = 0;
    while i + w <= n {
        let mut acc = Accumulator::new();
        for p in &poses[i..i + w] {
            acc.add(p);
        }
        if let Ok(s) = Solution::from_accumulator(&acc) {
            let rms = (s.sum_squares / w as f64).sqrt();
            tips.push((s.tip.coords, rms));
        }
        i += w / 2;
    }
    if tips.is_empty() {
        return None;
    }
    let med_rms = median(tips.iter().map(|t| t.1).collect());
    let good: Vec<&(Vector3<f64>, f64)> = tips.iter().filter(|t| t.1 <= 3.0 * med_rms).collect();
    let tip = Vector3::new(
        median(good.iter().map(|t| t.0.x).collect()),
        median(good.iter().map(|t| t.0.y).collect()),
        median(good.iter().map(|t| t.0.z).collect()),
    );
    Some((tip, med_rms.max(f64::MIN_POSITIVE), w))
}

/// Cuts the recording into pivoting segments for a given tip; returns the segments and
/// their divot centres.
fn cut<W: Frame>(
    poses: &[Pose<Tool, W>],
    tip: &Vector3<f64>,
    limit: f64,
    min_len: usize,
) -> (Vec<Segment>, Vec<Vector3<f64>>) {
    let mut runs: Vec<(usize, usize, Vector3<f64>)> = Vec::new();
    let mut start = 0;
    let mut sum = Vector3::zeros();
    let mut count = 0usize;
    for (i, p) in poses.iter().enumerate() {
        let q = p.rotation() * tip + p.translation();
        if count > 0 && (q - sum / count as f64).norm() > limit {
            runs.push((start, i - 1, sum / count as f64));
            start = i;
            sum = Vector3::zeros();
            count = 0;
        }
        sum += q;
        count += 1;
    }
    if count > 0 {
        runs.push((start, poses.len() - 1, sum / count as f64));
    }
    let mut centres: Vec<(Vector3<f64>, usize)> = Vec::new();
    let mut segments = Vec::new();
    for (first, last, c) in runs {
        let len = last - first + 1;
        if len < min_len {
            continue;
        }
        let k = match centres.iter().position(|(x, _)| (x - c).norm() <= limit) {
            Some(k) => {
                let (x, m) = centres[k];
                centres[k] = ((x * m as f64 + c * len as f64) / (m + len) as f64, m + len);
                k
            }
            None => {
                centres.push((c, len));
                centres.len() - 1
            }
        };
        segments.push(Segment {
            first,
            last,
            pivot: k,
        });
    }
    (segments, centres.into_iter().map(|c| c.0).collect())
}

/// Multi-pivot calibration: segments, one tip, one pivot per divot, distances between
/// pivots. Also serves single-divot recordings with motion before and after
/// ([`trim`]).
pub fn multi_pivot<W: Frame>(poses: &[Pose<Tool, W>]) -> Result<MultiPivot<W>, CalibrationError> {
    let n = poses.len();
    let (mut tip, scale, w) = window_start(poses).ok_or(CalibrationError::TooFewPoses {
        found: n,
        needed: 24,
    })?;
    let limit = 6.0 * scale;
    let min_len = (w / 2).max(8);
    let mut last_segments = Vec::new();
    let mut result = None;
    for _ in 0..10 {
        let (segments, centres) = cut(poses, &tip, limit, min_len);
        if segments.is_empty() {
            return Err(CalibrationError::NoConsensus(
                "no stretch of the recording holds the tip still in a divot".into(),
            ));
        }
        let mut accs: Vec<Accumulator<W>> = vec![Accumulator::new(); centres.len()];
        for s in &segments {
            for p in &poses[s.first..=s.last] {
                accs[s.pivot].add(p);
            }
        }
        let mut s_rr = Matrix3::zeros();
        let mut s_rt = Vector3::zeros();
        let mut used = 0;
        for a in &accs {
            s_rr += a.s_rr();
            s_rt += a.s_rt();
            used += a.len();
        }
        let motion = Motion::from_s_rr(&s_rr, used);
        check_motion(&motion, used as usize)?;
        let chol = s_rr.cholesky().ok_or_else(|| {
            CalibrationError::Singular("the rotation sums have no inverse".into())
        })?;
        tip = -chol.solve(&s_rt);
        let pivots: Vec<Vector3<f64>> = accs
            .iter()
            .map(|a| a.mean_rotation() * tip + a.mean_translation())
            .collect();
        let stable = segments == last_segments;
        last_segments = segments.clone();
        result = Some((segments, pivots, accs, motion));
        if stable {
            break;
        }
    }
    let (segments, pivots, accs, motion) = result.expect("one round");
    let mut in_segment = vec![false; n];
    let mut ss = 0.0;
    for s in &segments {
        for i in s.first..=s.last {
            in_segment[i] = true;
            ss += (poses[i].rotation() * tip + poses[i].translation() - pivots[s.pivot])
                .norm_squared();
        }
    }
    let used: usize = accs.iter().map(|a| a.len() as usize).sum();
    let mut distances = Vec::new();
    for i in 0..pivots.len() {
        for j in i + 1..pivots.len() {
            distances.push((i, j, (pivots[i] - pivots[j]).norm()));
        }
    }
    Ok(MultiPivot {
        tip,
        pivot_poses: accs.iter().map(|a| a.len() as usize).collect(),
        pivots,
        segments,
        trimmed: (0..n).filter(|&i| !in_segment[i]).collect(),
        distances,
        rms_distance: (ss / used.max(1) as f64).sqrt(),
        motion,
        frame: std::marker::PhantomData,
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
        assert!((mp.distances[0].2 - 50.0).abs() < 0.1, "{:?}", mp.distances);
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
}
