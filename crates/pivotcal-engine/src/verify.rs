//! Is a stored calibration still good: one pass over a short recording in a divot, and
//! the check of `pivotcal_core::verify` against the stored tip.

use crate::options::Duplicates;
use crate::pipeline::{self, Select};
use crate::source::PoseSource;
use crate::Error;
use nalgebra::{Matrix3, Vector3};
use pivotcal_core::verify::{self, Check, Mode, Reason, Request, Stored, Verdict};
use pivotcal_core::{Reference, Tracker};
use serde::Serialize;

/// A direction the recording observes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObservedReport {
    /// Unit tool-frame direction.
    pub direction: [f64; 3],
    /// The RMS rotation it saw (degrees).
    pub rotation_deg: f64,
    /// Standard deviation of the change along it (input units).
    pub sd: f64,
}

/// A direction the recording does not observe.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct UnobservedReport {
    /// Unit tool-frame direction.
    pub direction: [f64; 3],
    /// The RMS rotation it saw (degrees): below what tells a change along it.
    pub rotation_deg: f64,
}

/// The result of a check, and its JSON (`pivotcal verify --json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VerifyReport {
    /// The recording as named, with its format.
    pub input: String,
    /// How the change was read: `rotation` (the divot unknown) or `same-divot`.
    pub mode: &'static str,
    /// The stored tip, tool frame.
    pub stored_tip: [f64; 3],
    /// The tip now: the stored tip plus the change.
    pub tip: [f64; 3],
    /// The estimated change, tool frame (in the observed directions).
    pub change: [f64; 3],
    /// Its length.
    pub distance: f64,
    /// Confidence interval of the true change's length, `[lower, upper]` (`upper`
    /// null when nothing is observed).
    pub interval: [Option<f64>; 2],
    /// Confidence level (0.95).
    pub level: f64,
    /// The tolerance asked for.
    pub tolerance: Option<f64>,
    /// `unchanged`, `changed`, `no change detected` or `cannot tell`.
    pub verdict: &'static str,
    /// What limits the verdict, in plain words.
    pub reasons: Vec<String>,
    /// The directions observed.
    pub observed: Vec<ObservedReport>,
    /// The directions not observed.
    pub unobserved: Vec<UnobservedReport>,
    /// Tracker noise from the residuals, per coordinate (input units).
    pub noise_sd: f64,
    /// Its degrees of freedom.
    pub dof: usize,
    /// Poses used.
    pub poses_used: usize,
    /// Records read.
    pub poses_total: usize,
    /// Whether the stored tip's uncertainty was known and included.
    pub stored_uncertainty: bool,
    /// The length unit, where the recording states it.
    pub units: Option<String>,
    /// What the user should know about the recording (a last line cut short).
    pub warnings: Vec<String>,
    /// The typed check.
    #[serde(skip)]
    pub check: Check,
}

impl VerifyReport {
    /// The JSON object, pretty-printed.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a report serialises")
    }
}

/// A reason in plain words (no option names).
pub fn reason_text(r: &Reason, units: Option<&str>) -> String {
    let u = units.map(|u| format!(" {u}")).unwrap_or_default();
    match r {
        Reason::Unobserved {
            directions,
            rotation_deg,
        } => {
            let list: Vec<String> = directions
                .iter()
                .zip(rotation_deg)
                .map(|(d, deg)| {
                    format!(
                        "[{:.3} {:.3} {:.3}] (turned {deg:.2} deg)",
                        d[0], d[1], d[2]
                    )
                })
                .collect();
            format!(
                "the tool did not turn tool-frame direction(s) {}: a change of the tip along them moves the measured point as a moved divot would, so this recording cannot see it",
                list.join(", ")
            )
        }
        Reason::Straddles {
            lower,
            upper,
            tolerance,
        } => format!(
            "the change is between {lower:.4} and {upper:.4}{u} (95%), reaching across the tolerance {tolerance}{u}: a longer recording, or more tilt, narrows it"
        ),
        _ => "unknown".to_string(),
    }
}

/// Checks the stored calibration against `source`: the tool's poses in the tracker
/// frame, or with `in_reference` in the reference's frame (the frame of the stored
/// pivot for `request.same_divot`).
pub fn verify(
    source: &dyn PoseSource,
    stored: &Stored,
    request: &Request,
    in_reference: bool,
    duplicates: Duplicates,
) -> Result<VerifyReport, Error> {
    if in_reference {
        run::<Reference>(source, stored, request, duplicates)
    } else {
        run::<Tracker>(source, stored, request, duplicates)
    }
}

fn run<W: Select>(
    source: &dyn PoseSource,
    stored: &Stored,
    request: &Request,
    duplicates: Duplicates,
) -> Result<VerifyReport, Error> {
    let scan = pipeline::scan::<W>(source, duplicates == Duplicates::Drop)?;
    let check = verify::check(&scan.acc, stored, request).map_err(|e| Error::NoCheck {
        input: source.name().to_string(),
        source: e,
    })?;
    let arr = |v: &Vector3<f64>| [v.x, v.y, v.z];
    let tip = stored.tip + check.change;
    let unobserved = unobserved(&check);
    let units = source.units().map(str::to_string);
    Ok(VerifyReport {
        input: format!("{} ({})", source.name(), source.description()),
        mode: match check.mode {
            Mode::SameDivot => "same-divot",
            _ => "rotation",
        },
        stored_tip: arr(&stored.tip),
        tip: arr(&tip),
        change: arr(&check.change),
        distance: check.distance,
        interval: [
            Some(check.interval.0),
            check.interval.1.is_finite().then_some(check.interval.1),
        ],
        level: check.level,
        tolerance: check.tolerance,
        verdict: match check.verdict {
            Verdict::Unchanged => "unchanged",
            Verdict::Changed => "changed",
            Verdict::NoChangeDetected => "no change detected",
            _ => "cannot tell",
        },
        reasons: check
            .reasons
            .iter()
            .map(|r| reason_text(r, units.as_deref()))
            .collect(),
        observed: check
            .observed
            .iter()
            .map(|o| ObservedReport {
                direction: o.direction,
                rotation_deg: o.rotation_deg,
                sd: o.sd,
            })
            .collect(),
        unobserved,
        noise_sd: check.noise_sd,
        dof: check.dof,
        poses_used: check.poses,
        poses_total: scan.total,
        stored_uncertainty: check.stored_covariance,
        units,
        warnings: crate::checks::cut_warning(&scan.skipped)
            .iter()
            .map(|w| w.to_string())
            .collect(),
        check,
    })
}

fn unobserved(check: &Check) -> Vec<UnobservedReport> {
    check
        .reasons
        .iter()
        .filter_map(|r| match r {
            Reason::Unobserved {
                directions,
                rotation_deg,
            } => Some(
                directions
                    .iter()
                    .zip(rotation_deg)
                    .map(|(d, deg)| UnobservedReport {
                        direction: *d,
                        rotation_deg: *deg,
                    })
                    .collect::<Vec<_>>(),
            ),
            _ => None,
        })
        .flatten()
        .collect()
}

/// A stored calibration from the numbers a calibration file holds.
pub fn stored(
    tip: [f64; 3],
    tip_covariance: Option<[[f64; 3]; 3]>,
    pivot: Option<[f64; 3]>,
    pivot_covariance: Option<[[f64; 3]; 3]>,
) -> Stored {
    let m = |a: [[f64; 3]; 3]| Matrix3::from_fn(|r, c| a[r][c]);
    Stored {
        tip: Vector3::from(tip),
        tip_covariance: tip_covariance.map(m),
        pivot: pivot.map(|p| (Vector3::from(p), pivot_covariance.map(m))),
    }
}
