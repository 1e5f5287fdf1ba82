//! Is a stored calibration still good: one pass over a short recording in a divot, and
//! the check of `pivotcal_core::verify` against the stored tip.

use crate::options::Duplicates;
use crate::pipeline::{self, Scan, Select};
use crate::report::EllipsoidReport;
use crate::report_data::{self, AxisKind, Basis, DistanceModel, Fit, Layout, ReportData};
use crate::source::PoseSource;
use crate::Error;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use pivotcal_core::accuracy::AccuracySums;
use pivotcal_core::verify::{self, Check, Mode, Reason, Request, Stored, Verdict};
use pivotcal_core::{Frame, Reference, Tracker};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, FisherSnedecor};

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
    /// The tracker's accuracy included in the change's uncertainty (both recordings'
    /// systematic error), or `None`.
    pub tracker_accuracy: Option<f64>,
    /// The kind of tracker that accuracy belongs to, present with it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tracker_kind: Option<&'static str>,
    /// The length unit, where the recording states it.
    pub units: Option<String>,
    /// What the user should know about the recording (a last line cut short).
    pub warnings: Vec<String>,
    /// The typed check.
    #[serde(skip)]
    pub check: Check,
    /// The confidence region of the change at `level`, tool frame, centred on `change`,
    /// when the recording observes every direction (else the region is flat or empty).
    #[serde(skip)]
    pub region: Option<EllipsoidReport>,
}

/// A check with the data of its report's figures.
#[derive(Debug)]
pub struct VerifyOutcome {
    /// The check, or why there is none.
    pub result: Result<VerifyReport, Error>,
    /// The figures' data (residuals against the stored tip, the coverage, a moving
    /// reference's motion): `None` when no pose could be looked at; present when the
    /// check is refused, with what the poses show.
    pub data: Option<Result<ReportData, Error>>,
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
    run_in(source, stored, request, in_reference, duplicates, None).result
}

/// [`verify`], then one more pass over the poses that bins what a report draws: each
/// pose's residual against the stored tip (from the point that tip fits best, or the
/// stored pivot for `request.same_divot`), with the recording's own noise level, and
/// the orientations. The check is the same as [`verify`]'s.
pub fn verify_with_data(
    source: &dyn PoseSource,
    stored: &Stored,
    request: &Request,
    in_reference: bool,
    duplicates: Duplicates,
    layout: &Layout,
) -> VerifyOutcome {
    run_in(
        source,
        stored,
        request,
        in_reference,
        duplicates,
        Some(layout),
    )
}

fn run_in(
    source: &dyn PoseSource,
    stored: &Stored,
    request: &Request,
    in_reference: bool,
    duplicates: Duplicates,
    layout: Option<&Layout>,
) -> VerifyOutcome {
    if in_reference {
        run::<Reference>(source, stored, request, duplicates, layout)
    } else {
        run::<Tracker>(source, stored, request, duplicates, layout)
    }
}

fn run<W: Select>(
    source: &dyn PoseSource,
    stored: &Stored,
    request: &Request,
    duplicates: Duplicates,
    layout: Option<&Layout>,
) -> VerifyOutcome {
    let dedupe = duplicates == Duplicates::Drop;
    let scanned = match layout {
        Some(_) => pipeline::scan_timed::<W>(source, dedupe),
        None => pipeline::scan::<W>(source, dedupe),
    };
    let scan = match scanned {
        Ok(scan) => scan,
        Err(e) => {
            return VerifyOutcome {
                result: Err(e),
                data: None,
            }
        }
    };
    let systematic = match request.tracker_accuracy {
        Some(accuracy) if !scan.acc.is_empty() => {
            let t0 = stored.tip;
            let parts = pipeline::for_each_used(
                source,
                &scan,
                || AccuracySums::new(t0),
                |s, _, p| s.add(p.rotation()),
            );
            match parts {
                Ok(parts) => {
                    let mut sums = AccuracySums::new(t0);
                    parts.iter().for_each(|p| sums.merge(p));
                    Some(verify::Systematic {
                        accuracy,
                        sums,
                        stored_included: request.stored_includes_accuracy,
                    })
                }
                Err(e) => {
                    return VerifyOutcome {
                        result: Err(e),
                        data: None,
                    }
                }
            }
        }
        _ => None,
    };
    let checked = match verify::check_with(&scan.acc, stored, request, None, systematic.as_ref()) {
        Ok(first) => match recording_covariance(source, &scan, stored, &first) {
            Ok(Some(rec)) => {
                verify::check_with(&scan.acc, stored, request, Some(rec), systematic.as_ref())
            }
            Ok(None) => Ok(first),
            Err(e) => {
                return VerifyOutcome {
                    result: Err(e),
                    data: None,
                }
            }
        },
        Err(e) => Err(e),
    };
    let data = layout.filter(|_| !scan.acc.is_empty()).map(|l| {
        let noise = checked.as_ref().ok().map(|c| c.noise_sd);
        let fit = stored_fit(&scan, stored, request, noise);
        let axis = (stored.tip, AxisKind::Tip);
        report_data::gather(source, &scan, Some(&fit), axis, l)
    });
    let result = checked
        .map_err(|e| Error::NoCheck {
            input: source.name().to_string(),
            source: e,
        })
        .map(|check| report(source, &scan, stored, check));
    VerifyOutcome { result, data }
}

/// The correlation time (poses) below which verify takes a recording's poses as
/// independent: a lag-1 correlation of the tip's influence under 1/3.
const INDEPENDENT_BELOW: f64 = 2.0;

/// The recording's own covariance of the change, from the block jackknife of its poses
/// in time (`pivotcal_core::jackknife::TipBlocks`), with the degrees of freedom of its
/// radius: a hand's smooth motion and a tracker's persistent errors make the poses far
/// from independent, and `sigma^2 (S_RR)^-1` would then call an unchanged tool changed.
/// `None` when not every direction is observed or the jackknife cannot be formed (the
/// textbook covariance stands).
fn recording_covariance<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    stored: &Stored,
    first: &verify::Check,
) -> Result<Option<(Matrix3<f64>, usize)>, Error> {
    if first.observed.len() < 3 {
        return Ok(None);
    }
    let acc = &scan.acc;
    let n = acc.len() as f64;
    let x = stored.tip + first.change;
    let rbar = *acc.mean_rotation();
    let tbar = *acc.mean_translation();
    if let (verify::Mode::SameDivot, Some((c, _))) = (first.mode, &stored.pivot) {
        // Against the stored divot the change alone is unknown: `R_i x + t_i - c`.
        let c = *c;
        let normal = Matrix3::identity() * n;
        let p = Matrix3::identity() / n;
        let parts = pipeline::for_each_used(
            source,
            scan,
            || pivotcal_core::jackknife::TipBlocks::new(scan.total, &p),
            |b, i, pose| {
                let r = pose.rotation();
                b.add(i, r, &(r * x + pose.translation() - c));
            },
        )?;
        let mut parts = parts.into_iter();
        let Some(mut all) = parts.next() else {
            return Ok(None);
        };
        parts.for_each(|b| all.merge(&b));
        return Ok(all
            .finish(&normal)
            .filter(|(_, _, _, tau)| *tau >= INDEPENDENT_BELOW)
            .map(|(c, dof, _, _)| (c, dof)));
    }
    // By rotation the divot is unknown too: the jackknife of the joint solve of
    // `[divot; tip]`, whose tip block is the change's covariance.
    let mut normal = nalgebra::Matrix6::identity() * n;
    let sum_r = rbar * n;
    normal.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-sum_r));
    normal
        .fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(-sum_r.transpose()));
    let Some(p) = normal.try_inverse() else {
        return Ok(None);
    };
    let centre = rbar * x + tbar;
    let parts = pipeline::for_each_used(
        source,
        scan,
        || pivotcal_core::jackknife::TimeBlocks::new(scan.total, &p),
        |b, i, pose| {
            let r = pose.rotation();
            b.add(i, r, &(r * x + pose.translation() - centre));
        },
    )?;
    let mut parts = parts.into_iter();
    let Some(mut all) = parts.next() else {
        return Ok(None);
    };
    parts.for_each(|b| all.merge(&b));
    // Independent poses keep the textbook region and its 3n - 6 degrees of freedom,
    // which with few poses tells a change far sooner than a jackknife of as many groups.
    Ok(all
        .finish(&normal)
        .filter(|jk| jk.correlation_poses >= INDEPENDENT_BELOW)
        .map(|jk| (jk.covariance.fixed_view::<3, 3>(3, 3).into_owned(), jk.dof)))
}

/// The residuals' basis of a check: the stored tip, and the point it fits best (the
/// mean of `R_i tip + t_i`) or, against the same divot, the stored pivot; the noise
/// model is the recording's own noise level, isotropic.
fn stored_fit<W: Frame>(
    scan: &Scan<W>,
    stored: &Stored,
    request: &Request,
    noise_sd: Option<f64>,
) -> Fit {
    let acc = &scan.acc;
    let n = acc.len() as f64;
    let t0 = stored.tip;
    let mean_point = acc.mean_rotation() * t0 + acc.mean_translation();
    let (centre, from_stored_pivot) = match (&stored.pivot, request.same_divot) {
        (Some((c, _)), true) => (*c, true),
        _ => (mean_point, false),
    };
    // sum |R_i t0 + t_i - c|^2 from the centred sums, and the offset of the mean point.
    let s_rr = acc.s_rr();
    let ssr = t0.dot(&(s_rr * t0))
        + 2.0 * t0.dot(acc.s_rt())
        + acc.s_tt()
        + n * (mean_point - centre).norm_squared();
    let rms = (ssr.max(0.0) / n.max(1.0)).sqrt();
    Fit {
        basis: Basis::StoredTip { from_stored_pivot },
        tip: t0,
        centres: vec![centre],
        rejected: Vec::new(),
        trimmed: Vec::new(),
        model: noise_sd
            .filter(|s| s.is_finite() && *s > 0.0)
            .map(|s| DistanceModel::isotropic(s * s)),
        range: crate::run::histogram_range(crate::run::HISTOGRAM_RMS * rms, rms),
    }
}

/// The confidence region of the change when every direction is observed: the
/// ellipsoid `x^T C^-1 x <= 3 F(3, dof)` about the change.
fn region(check: &Check) -> Option<EllipsoidReport> {
    if check.observed.len() < 3 || check.dof == 0 {
        return None;
    }
    let f = FisherSnedecor::new(3.0, check.dof as f64).ok()?;
    let r2 = 3.0 * f.inverse_cdf(check.level);
    let e = SymmetricEigen::new(check.covariance);
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
    let semi_axes = idx.map(|i| (e.eigenvalues[i].max(0.0) * r2).sqrt());
    let axes = idx.map(|i| {
        let v = pivotcal_core::motion::canonical_sign(e.eigenvectors.column(i).into_owned());
        [v.x, v.y, v.z]
    });
    semi_axes
        .iter()
        .all(|s| s.is_finite())
        .then_some(EllipsoidReport {
            level: check.level,
            semi_axes,
            axes,
        })
}

fn report<W: Frame>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    stored: &Stored,
    check: Check,
) -> VerifyReport {
    let arr = |v: &Vector3<f64>| [v.x, v.y, v.z];
    let tip = stored.tip + check.change;
    let unobserved = unobserved(&check);
    let units = source.units().map(str::to_string);
    VerifyReport {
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
        tracker_accuracy: check.tracker_accuracy.map(|a| a.rms),
        tracker_kind: check.tracker_accuracy.map(|a| a.kind.name()),
        units,
        warnings: crate::checks::cut_warning(&scan.skipped)
            .iter()
            .map(|w| w.to_string())
            .collect(),
        region: region(&check),
        check,
    }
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
