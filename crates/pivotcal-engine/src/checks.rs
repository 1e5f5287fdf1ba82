//! What the engine checks about an answer beyond the estimate: the tilt and spin of the
//! motion.

use crate::pipeline::{self, Scan, Select};
use crate::source::PoseSource;
use crate::Error;
use pivotcal_core::tilt::{TiltSpin, TiltSpinFigures, WARN_TILT_DEG};
use pivotcal_core::{motion, Calibration, Warning};

/// Tilt and spin, about the direction of the tip from the tool origin, of the poses in
/// the final solve (every used pose but those in `not_in_solve`, sorted), measured from
/// the mean direction of the poses of pass 1. One pass over the used poses.
pub(crate) fn orientation<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    cal: &Calibration<W>,
    not_in_solve: &[usize],
) -> Result<Option<TiltSpinFigures>, Error> {
    let Some(proto) = TiltSpin::new(&cal.tip.coords, scan.acc.mean_rotation()) else {
        return Ok(None);
    };
    let parts = pipeline::for_each_used(
        source,
        scan,
        || proto.clone(),
        |t, i, p| {
            if not_in_solve.binary_search(&i).is_err() {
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
