//! What the engine checks about an answer beyond the estimate: the tilt and spin of the
//! motion, and the signs of poses read in the wrong convention (inverted, or with the
//! quaternion components in another order).
//!
//! Tilt and spin are summed over at most [`TILT_SAMPLE`] poses evenly spaced through
//! the recording (every pose of a recording that long or shorter): consecutive poses of
//! a tracker differ little, so the figures of a longer one are the same to a fraction of
//! a percent, and a million-pose calibration does not pay for them.

use crate::pipeline::{self, Scan, Select};
use crate::source::PoseSource;
use crate::Error;
use nalgebra::Vector3;
use pivotcal_core::tilt::{TiltSpin, TiltSpinFigures, WARN_TILT_DEG};
use pivotcal_core::{
    motion, Accumulator, Calibration, Pose, QuaternionOrder, Solution, Tool, Warning,
    LARGE_RESIDUAL_RATIO,
};

/// Most poses the tilt and spin are summed over.
pub(crate) const TILT_SAMPLE: usize = 1 << 16;

/// Every how many input records one is looked at for the tilt and spin.
fn tilt_stride(total: usize) -> usize {
    total.div_ceil(TILT_SAMPLE).max(1)
}

/// [`pipeline::for_each_used`], summing the tilt and spin about `tip` of the used poses
/// on the way (the streaming estimators' pass 2 then gives them at no extra pass).
pub(crate) fn for_each_used_with_tilt<S: Send, W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    tip: &Vector3<f64>,
    make: impl Fn() -> S + Sync,
    visit: impl Fn(&mut S, usize, &Pose<Tool, W>) + Sync,
) -> Result<(Vec<S>, Option<TiltSpin>), Error> {
    let proto = TiltSpin::new(tip, scan.acc.mean_rotation());
    let stride = tilt_stride(scan.total);
    let parts = pipeline::for_each_used(
        source,
        scan,
        || (make(), proto.clone(), 0usize),
        |(s, t, next), i, p| {
            visit(s, i, p);
            // `i % stride == 0`, with the next multiple of `stride` kept (the indices
            // increase) instead of a division per pose.
            if i > *next {
                *next = i.div_ceil(stride) * stride;
            }
            if i == *next {
                *next += stride;
                if let Some(t) = t.as_mut() {
                    t.add(p.rotation());
                }
            }
        },
    )?;
    let mut tilt = proto;
    let mut states = Vec::with_capacity(parts.len());
    for (s, t, _) in parts {
        if let (Some(all), Some(t)) = (tilt.as_mut(), t.as_ref()) {
            all.merge(t);
        }
        states.push(s);
    }
    Ok((states, tilt))
}

/// Tilt and spin, about the direction of the tip from the tool origin, of the poses in
/// the final solve (every used pose but those in `not_in_solve`, sorted), measured from
/// the mean direction of the poses of pass 1. One pass over the used poses (for the
/// estimators that hold them in memory anyway).
pub(crate) fn orientation<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    cal: &Calibration<W>,
    not_in_solve: &[usize],
) -> Result<Option<TiltSpinFigures>, Error> {
    let Some(proto) = TiltSpin::new(&cal.tip.coords, scan.acc.mean_rotation()) else {
        return Ok(None);
    };
    let stride = tilt_stride(scan.total);
    let parts = pipeline::for_each_used(
        source,
        scan,
        || proto.clone(),
        |t, i, p| {
            if i % stride == 0 && not_in_solve.binary_search(&i).is_err() {
                t.add(p.rotation());
            }
        },
    )?;
    let mut all = proto;
    parts.iter().for_each(|p| all.merge(p));
    Ok(all.figures())
}

/// The warning for a recording whose tool was spun more than tilted.
pub(crate) fn tilt_warning<W: pivotcal_core::Frame>(
    cal: &Calibration<W>,
    figures: Option<&TiltSpinFigures>,
) -> Option<Warning> {
    let f = figures?;
    (f.tilt_max_deg < WARN_TILT_DEG && cal.motion.spread_deg >= motion::WARN_SPREAD_DEG).then_some(
        Warning::LittleTilt {
            tilt_max_deg: f.tilt_max_deg,
            spin_deg: f.spin_deg,
        },
    )
}

/// The warning for a recording whose last line was cut short (left out by the reader).
pub(crate) fn cut_warning(
    skipped: &std::collections::BTreeMap<pivotcal_core::SkipReason, usize>,
) -> Option<Warning> {
    skipped.keys().find_map(|k| match k {
        pivotcal_core::SkipReason::CutShort { line } => Some(Warning::CutShort { line: *line }),
        _ => None,
    })
}

/// The largest tip offset of a hand-held tool, metres: a tip farther from the tool's
/// origin is no tool's.
const MAX_TOOL_TIP_M: f64 = 0.6;

/// Metres per unit for the units formats state.
pub(crate) fn metres_per(units: &str) -> Option<f64> {
    Some(match units.trim().to_ascii_lowercase().as_str() {
        "mm" | "millimeter" | "millimeters" | "millimetre" | "millimetres" => 1e-3,
        "cm" | "centimeter" | "centimeters" | "centimetre" | "centimetres" => 1e-2,
        "m" | "meter" | "meters" | "metre" | "metres" => 1.0,
        "in" | "inch" | "inches" => 0.0254,
        _ => return None,
    })
}

/// The warning for poses that look inverted (`TrackerToTool` read as `ToolToTracker`):
/// read that way they fit exactly as well with tip and pivot swapped, so the sign is
/// plausibility: the tip farther from the tool origin than the pivot from the tracker,
/// and either beyond any hand-held tool (when the unit is known) or more than twice
/// as far. Only in the tracker frame (a reference's origin may sit next to its divot).
pub(crate) fn inverted_warning(
    tip: &Vector3<f64>,
    pivot: &Vector3<f64>,
    units: Option<&str>,
) -> Option<Warning> {
    let (tip_length, pivot_distance) = (tip.norm(), pivot.norm());
    // Not finite, or not farther: nothing to say.
    if tip_length.partial_cmp(&pivot_distance) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let limit = units.and_then(metres_per).map(|m| MAX_TOOL_TIP_M / m);
    let beyond = limit.filter(|&l| tip_length > l);
    (beyond.is_some() || tip_length > 2.0 * pivot_distance).then_some(Warning::Inverted {
        tip_length,
        pivot_distance,
        beyond,
    })
}

/// Poses tried by [`convention_warning`]: the first ones of the recording.
const CONVENTION_POSES: usize = 2000;

/// A pose's rotation re-read with its quaternion's components in `order`.
fn reordered<F: pivotcal_core::Frame, T: pivotcal_core::Frame>(
    p: &Pose<F, T>,
    order: Option<QuaternionOrder>,
) -> Option<Pose<F, T>> {
    let Some(order) = order else {
        return Some(*p);
    };
    let q = p.quaternion();
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    // Read as (w', x', y', z'); the data's own (w, x, y, z):
    let wxyz = match order {
        QuaternionOrder::ScalarFirst => [x, y, z, w],
        QuaternionOrder::ScalarLast => [z, w, x, y],
        _ => return None,
    };
    let t = p.translation();
    Pose::from_quaternion([t.x, t.y, t.z], wxyz).ok()
}

/// `rms_distance` and tip length of the plain one-step fit of `poses`.
fn plain_fit<W: pivotcal_core::Frame>(poses: &[Pose<Tool, W>]) -> Option<(f64, f64)> {
    let mut acc = Accumulator::<W>::new();
    poses.iter().for_each(|p| acc.add(p));
    let s = Solution::from_accumulator(&acc).ok()?;
    let ss: f64 = poses.iter().map(|p| s.residual(p).norm_squared()).sum();
    Some(((ss / poses.len() as f64).sqrt(), s.tip.coords.norm()))
}

enum Gather {
    Full,
    Failed(Error),
}

impl From<Error> for Gather {
    fn from(e: Error) -> Self {
        Gather::Failed(e)
    }
}

/// When the residuals are large: the rotations read in the other conventions (the
/// quaternion components scalar-first or scalar-last, the poses inverted, both) on the
/// first poses of the recording, and a warning naming the one that fits far better
/// (residuals within a tracker's noise and a fifth of those as read), if one does.
pub(crate) fn convention_warning<W: Select>(
    source: &dyn PoseSource,
    dedupe: bool,
) -> Result<Option<Warning>, Error> {
    let mut records = Vec::new();
    let gathered = pipeline::for_each_record::<W, Gather>(source, dedupe, |_, rec, used| {
        if used.is_some() {
            records.push(rec.clone());
        }
        if records.len() >= CONVENTION_POSES {
            return Err(Gather::Full);
        }
        Ok(())
    });
    if let Err(Gather::Failed(e)) = gathered {
        return Err(e);
    }
    let fit = |order: Option<QuaternionOrder>, invert: bool| -> Option<(f64, f64)> {
        let mut poses = Vec::with_capacity(records.len());
        for rec in &records {
            let mut r = rec.clone();
            let tool = reordered(rec.pose.as_ref().ok()?, order)?;
            r.pose = Ok(if invert { tool.inverted() } else { tool });
            if let Some(Ok(reference)) = &rec.reference {
                let reference = reordered(reference, order)?;
                r.reference = Some(Ok(if invert {
                    reference.inverted()
                } else {
                    reference
                }));
            }
            poses.push(W::select(&r).ok()?);
        }
        plain_fit(&poses)
    };
    let Some((rms_as_read, tip_as_read)) = fit(None, false) else {
        return Ok(None);
    };
    if rms_as_read.partial_cmp(&(LARGE_RESIDUAL_RATIO * tip_as_read))
        != Some(std::cmp::Ordering::Greater)
    {
        return Ok(None);
    }
    let orders = [
        None,
        Some(QuaternionOrder::ScalarFirst),
        Some(QuaternionOrder::ScalarLast),
    ];
    let tried: Vec<_> = orders
        .iter()
        .flat_map(|&o| [(o, false), (o, true)])
        .filter(|&(o, inv)| o.is_some() || inv)
        .filter_map(|(o, inv)| fit(o, inv).map(|(rms, tip)| (o, inv, rms, tip)))
        .collect();
    // In the tracker frame inverting fits exactly as well (tip and pivot swap), so of
    // the fits within 1% of the best, the one that changes least is named.
    let least = tried.iter().map(|t| t.2).fold(f64::INFINITY, f64::min);
    let best = tried
        .into_iter()
        .filter(|t| t.2 <= least * 1.01)
        .min_by_key(|t| (t.1, t.0.is_some()));
    Ok(best.and_then(|(order, inverted, rms, tip)| {
        (rms < LARGE_RESIDUAL_RATIO * tip && rms < rms_as_read / 5.0).then_some(
            Warning::Convention {
                order,
                inverted,
                rms_as_read,
                rms,
                poses: records.len(),
            },
        )
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverted_is_told_by_the_sizes_of_tip_and_pivot() {
        let v = |x: f64| Vector3::new(0.0, 0.0, x);
        // A 200 mm tool 1.1 m from the tracker, read inverted: tip 1100, pivot 200.
        match inverted_warning(&v(1100.0), &v(200.0), Some("mm")) {
            Some(Warning::Inverted { beyond, .. }) => assert_eq!(beyond, Some(600.0)),
            other => panic!("{other:?}"),
        }
        // Without a unit, more than twice as far is enough; in metres, beyond 0.6 m
        // is enough alone.
        assert!(inverted_warning(&v(1100.0), &v(200.0), None).is_some());
        assert!(inverted_warning(&v(0.7), &v(0.5), Some("m")).is_some());
        assert!(inverted_warning(&v(0.3), &v(0.2), Some("m")).is_none());
        assert!(inverted_warning(&v(300.0), &v(200.0), None).is_none());
        // The right way round: never.
        assert!(inverted_warning(&v(200.0), &v(1100.0), Some("mm")).is_none());
        // Exactly at the limits is within them: a tip of exactly the largest tool's
        // length (0.6 m), and exactly twice the pivot's distance.
        assert!(inverted_warning(&v(0.6), &v(0.5), Some("m")).is_none());
        assert!(inverted_warning(&v(600.0), &v(500.0), Some("mm")).is_none());
        assert!(inverted_warning(&v(400.0), &v(200.0), None).is_none());
        assert!(inverted_warning(&v(400.0 + 1e-9), &v(200.0), None).is_some());
        // An electromagnetic tracker's divot close to its generator.
        assert!(inverted_warning(&v(150.0), &v(120.0), Some("mm")).is_none());
    }
}
