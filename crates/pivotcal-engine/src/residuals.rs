//! Per-pose residuals of a calibration and measured tip positions: the passes after the
//! answer is known.

use crate::pipeline::{self, Select};
use crate::report::Report;
use crate::source::PoseSource;
use crate::{Duplicates, Error};
use nalgebra::Vector3;
use pivotcal_core::{Frame, Point, Pose, Reference, Tool, Tracker};
use pivotcal_io::PoseRecord;

/// One record's residual under a calibration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Residual {
    /// Input index.
    pub index: usize,
    /// Whether the pose was used in the final solve.
    pub used: bool,
    /// `R tip + t - pivot` (the pose's own divot for multi-pivot; the nearest one for
    /// motion between divots), `None` for a record holding no usable pose.
    pub vector: Option<Vector3<f64>>,
}

/// Calls `visit` with every record's residual under `report`, in input order (a
/// sequential pass over the source). `duplicates` must be the calibration's policy.
pub fn residuals<E: From<Error>>(
    source: &dyn PoseSource,
    report: &Report,
    duplicates: Duplicates,
    visit: impl FnMut(Residual) -> Result<(), E>,
) -> Result<(), E> {
    if report.in_reference() {
        residuals_in::<Reference, E>(source, report, duplicates, visit)
    } else {
        residuals_in::<Tracker, E>(source, report, duplicates, visit)
    }
}

fn residuals_in<W: Select, E: From<Error>>(
    source: &dyn PoseSource,
    report: &Report,
    duplicates: Duplicates,
    mut visit: impl FnMut(Residual) -> Result<(), E>,
) -> Result<(), E> {
    let tip = report.tip;
    let centres: Vec<Vector3<f64>> = match &report.multi_pivot {
        Some(mp) => mp.pivots.clone(),
        None => vec![report.pivot],
    };
    let residual = |p: &Pose<Tool, W>| {
        let q = p.rotation() * tip + p.translation();
        let c = centres
            .iter()
            .min_by(|a, b| (*a - q).norm().total_cmp(&(*b - q).norm()))
            .expect("at least one pivot");
        q - c
    };
    pipeline::for_each_record::<W, E>(
        source,
        duplicates == Duplicates::Drop,
        |index, rec, used| {
            let used = used.filter(|_| report.rejected.binary_search(&index).is_err());
            let vector = match (used, W::select(rec)) {
                (Some(p), _) => Some(residual(p)),
                (None, Ok(p)) => Some(residual(&p)),
                (None, Err(_)) => None,
            };
            visit(Residual {
                index,
                used: used.is_some(),
                vector,
            })
        },
    )
}

/// Calls `visit(record, tip)` for every record in input order with the measured tip
/// position: `R tip + t` in the tracker frame, or with `in_reference` in the
/// reference's frame; `None` for a record holding no usable pose.
pub fn tip_positions<E: From<Error>>(
    source: &dyn PoseSource,
    tip: &Vector3<f64>,
    in_reference: bool,
    visit: impl FnMut(&PoseRecord, Option<Vector3<f64>>) -> Result<(), E>,
) -> Result<(), E> {
    if in_reference {
        tips_in::<Reference, E>(source, tip, visit)
    } else {
        tips_in::<Tracker, E>(source, tip, visit)
    }
}

fn tips_in<W: Select, E: From<Error>>(
    source: &dyn PoseSource,
    tip: &Vector3<f64>,
    mut visit: impl FnMut(&PoseRecord, Option<Vector3<f64>>) -> Result<(), E>,
) -> Result<(), E> {
    let tip = Point::<Tool>::from_vector(*tip);
    pipeline::for_each_record::<W, E>(source, false, |_, rec, pose| {
        visit(rec, pose.map(|p| p.transform_point(&tip).coords))
    })
}

/// The measured position of a point held with the tip, with its scatter: the mean of
/// tip positions (Welford, one pass).
#[derive(Clone, Copy, Debug, Default)]
pub struct MeanPoint {
    n: u64,
    mean: Vector3<f64>,
    m2: Vector3<f64>,
}

impl MeanPoint {
    /// Adds one measured position.
    pub fn add(&mut self, p: &Vector3<f64>) {
        self.n += 1;
        let d = p - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d.component_mul(&(p - self.mean));
    }

    /// Positions added.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// Whether none was added.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The mean position.
    pub fn mean(&self) -> Vector3<f64> {
        self.mean
    }

    /// Sample standard deviation per axis (NaN below two positions).
    pub fn sd(&self) -> Vector3<f64> {
        if self.n > 1 {
            (self.m2 / (self.n - 1) as f64).map(f64::sqrt)
        } else {
            Vector3::repeat(f64::NAN)
        }
    }

    /// RMS distance of the positions from their mean.
    pub fn rms_from_mean(&self) -> f64 {
        (self.m2.sum() / self.n.max(1) as f64).sqrt()
    }

    /// Standard error of the mean position (RMS over the three axes).
    pub fn standard_error(&self) -> f64 {
        (self.m2.sum() / ((self.n.max(2) - 1) as f64 * self.n.max(1) as f64)).sqrt()
    }
}

/// The frame name a measured point is in.
pub fn frame_name(in_reference: bool) -> &'static str {
    if in_reference {
        Reference::NAME
    } else {
        Tracker::NAME
    }
}
