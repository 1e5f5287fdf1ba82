//! What the engine checks about an answer beyond the estimate: the tilt and spin of the
//! motion.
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
use pivotcal_core::{motion, Calibration, Pose, Tool, Warning};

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
        || (make(), proto.clone()),
        |(s, t), i, p| {
            visit(s, i, p);
            if let Some(t) = t.as_mut().filter(|_| i % stride == 0) {
                t.add(p.rotation());
            }
        },
    )?;
    let mut tilt = proto;
    let mut states = Vec::with_capacity(parts.len());
    for (s, t) in parts {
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
