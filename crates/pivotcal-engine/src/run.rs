//! The calibration: pass 1 over the source, the chosen estimator, pass 2 for the
//! figures, and the result. The only place where the options decide what runs.

use crate::checks;
use crate::options::{Duplicates, Method, Options, Robust};
use crate::pipeline::{self, Scan, Select};
use crate::report::{
    EllipsoidReport, FrameName, LimitFailure, MultiPivotReport, NoiseReport, PivotDistance, Report,
    SegmentReport, ShaftReport, TrimReport, UncertaintyReport,
};
use crate::report_data::{
    self, AxisKind, Basis, Binner, DistanceModel, Fit, Gatherer, Layout, ReportData, State,
};
use crate::source::PoseSource;
use crate::uncertainty::{self, UncertaintyPass};
use crate::Error;
use nalgebra::{Matrix3, Matrix6, Vector3};
use pivotcal_core::accuracy::AccuracySums;
use pivotcal_core::motion::Motion;
use pivotcal_core::robust::{self, AutoPass, MEstimator, RobustConfig};
use pivotcal_core::segment;
use pivotcal_core::sphere::{sphere_fit, SphereMethod};
use pivotcal_core::spin;
use pivotcal_core::unfit;
use pivotcal_core::{
    Calibration, CalibrationError, Frame, NoiseModel, Point, Pose, Reference, ResidualStats,
    Solution, Tool, Tracker, Warning,
};
use pivotcal_io::export::TipAxes;

/// Calibrates the tip from `source` as `options` say.
///
/// Reads the source twice (pass 1 solves the one-step system in a streaming
/// accumulator, pass 2 computes the residual figures and the robust checks), in
/// parallel chunks where the source splits, in memory independent of its length unless
/// the estimator needs the poses (robust refits, trimming, multi-pivot, the sphere
/// fits).
///
/// ```
/// use pivotcal_core::{Simulation, Tracker};
/// use pivotcal_engine::{calibrate, Options, Poses};
/// let rec = Simulation::default().generate::<Tracker>();
/// let report = calibrate(&Poses::new("sim", &rec.poses), &Options::default()).unwrap();
/// assert!((report.tip - rec.tip.coords).norm() < 0.5);
/// assert_eq!(report.poses_used, rec.poses.len());
/// ```
pub fn calibrate(source: &dyn PoseSource, options: &Options) -> Result<Report, Error> {
    calibrate_in(source, options, None).result
}

/// A calibration with the data of its report's figures.
#[derive(Debug)]
pub struct Outcome {
    /// The calibration, or why there is none.
    pub result: Result<Report, Error>,
    /// The figures' data: `None` when no pose could be looked at (the recording could
    /// not be read through, or the options are refused: `result` says why); an error
    /// when the extra pass failed. Present for a refused calibration, with what the
    /// poses show.
    pub data: Option<Result<ReportData, Error>>,
}

/// [`calibrate`], then one more pass over the poses that bins what a report draws
/// ([`ReportData`], bounded in size by `layout` whatever the number of poses). The
/// calibration is the same as [`calibrate`]'s.
pub fn calibrate_with_data(source: &dyn PoseSource, options: &Options, layout: &Layout) -> Outcome {
    calibrate_in(source, options, Some(layout))
}

fn calibrate_in(source: &dyn PoseSource, options: &Options, layout: Option<&Layout>) -> Outcome {
    if let Err(e) = options.check() {
        return Outcome {
            result: Err(e),
            data: None,
        };
    }
    if options.reference.is_some() {
        run::<Reference>(source, options, layout)
    } else {
        run::<Tracker>(source, options, layout)
    }
}

/// What the estimators produced beyond the calibration.
#[derive(Default)]
struct Found {
    /// Input indices of used poses rejected by the robust step.
    rejected: Vec<usize>,
    /// Input indices of used poses cut as motion.
    trimmed: Vec<usize>,
    noise: Option<NoiseModel>,
    multi_pivot: Option<MultiPivotReport>,
    trim: Option<TrimReport>,
    method: Method,
    robust: Robust,
    /// The report's bins, filled during pass 2 where it measured the final answer.
    bins: Option<State>,
    /// Tilt and spin sums of the streaming pass 2, when it ran over the poses solved.
    tilt: Option<pivotcal_core::tilt::TiltSpin>,
    /// How the covariance was found.
    uncertainty: Option<UncertaintyReport>,
}

fn config(options: &Options) -> RobustConfig {
    RobustConfig {
        seed: options.seed,
        threshold: options.threshold,
        ..RobustConfig::default()
    }
}

/// The pipeline for poses in frame `W`: pass 1, the estimator the options choose, the
/// checks of its answer, then the report and its figures' data; each refusal on the way
/// returns with what the report can show of it.
fn run<W: Select>(source: &dyn PoseSource, options: &Options, layout: Option<&Layout>) -> Outcome {
    let dedupe = options.duplicates == Duplicates::Drop;
    let scanned = match layout {
        Some(_) => pipeline::scan_timed::<W>(source, dedupe),
        None => pipeline::scan::<W>(source, dedupe),
    };
    let scan = match scanned {
        Ok(scan) => scan,
        Err(e) => return failed(e),
    };
    let solution = match Solution::from_accumulator(&scan.acc) {
        Ok(solution) => solution,
        Err(e) => return refused_motion(source, &scan, e, layout),
    };
    let mut found = Found {
        method: options.method,
        robust: options.robust,
        ..Found::default()
    };
    let early = early_binner(&scan, &solution, options, layout);
    let gatherer = early.as_ref().map(|(fit, b)| b.gatherer(Some(fit)));
    // The used poses, where an estimator needed them in memory.
    let mut loaded: Option<Loaded<W>> = None;
    let estimated = estimate_as_chosen(
        source,
        &scan,
        &solution,
        options,
        &mut found,
        gatherer.as_ref(),
        &mut loaded,
    );
    let mut cal = match estimated {
        Ok(cal) => cal,
        Err(Failure::Source(e)) => return failed(e),
        Err(Failure::Estimate(e)) => {
            return refused_estimate(source, &scan, &solution, options, e, layout)
        }
    };
    let mut convention = None;
    if !options.multi_pivot {
        match check_divots(source, &scan, &mut cal, &found, loaded, options) {
            Ok(Checked::Answer(c)) => convention = c,
            Ok(Checked::Unfit(e)) => {
                let data = layout.map(|l| {
                    let fit = calibrated_fit(&cal, &found);
                    let axis = (cal.tip.coords, AxisKind::Tip);
                    report_data::gather(source, &scan, Some(&fit), axis, l)
                });
                return Outcome {
                    result: Err(refusal(source, &scan, e)),
                    data,
                };
            }
            Err(e) => return failed(e),
        }
    }
    conclude(
        source,
        &scan,
        cal,
        found,
        convention,
        early.as_ref(),
        options,
        layout,
    )
}

/// A run that stopped before any pose could be looked at: no figures' data.
fn failed(e: Error) -> Outcome {
    Outcome {
        result: Err(e),
        data: None,
    }
}

/// The refusal of a calibration, naming the input and the poses read and used.
fn refusal<W: Frame>(source: &dyn PoseSource, scan: &Scan<W>, e: CalibrationError) -> Error {
    Error::NoCalibration {
        input: source.name().to_string(),
        used: scan.acc.len() as usize,
        total: scan.total,
        source: e,
    }
}

/// Pass 1's motion cannot give a tip: the report shows the poses about the axis that
/// says why (the single rotation axis, else the weakest direction).
fn refused_motion<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    e: CalibrationError,
    layout: Option<&Layout>,
) -> Outcome {
    let data = layout.map(|l| {
        let axis = match &e {
            CalibrationError::SingleAxis { axis, .. } => {
                (Vector3::from(*axis), AxisKind::RotationAxis)
            }
            _ => (
                Motion::from_s_rr(&scan.acc.s_rr(), scan.acc.len()).weakest_direction(),
                AxisKind::Weakest,
            ),
        };
        report_data::gather(source, scan, None, axis, l)
    });
    Outcome {
        result: Err(refusal(source, scan, e)),
        data,
    }
}

/// The default estimators' pass 2 knows the answer already (the least-squares one,
/// unless slips turn up): the report's bins ride along instead of a pass of their own.
/// `None` where another estimator runs, or no report is drawn.
fn early_binner<W: Select>(
    scan: &Scan<W>,
    solution: &Solution<W>,
    options: &Options,
    layout: Option<&Layout>,
) -> Option<(Fit, Binner)> {
    match layout {
        Some(l)
            if W::NAME != Reference::NAME
                && !options.multi_pivot
                && !options.trim
                && options.spin.is_none()
                && options.method == Method::OneStep
                && matches!(options.robust, Robust::Auto | Robust::None) =>
        {
            let fit = least_squares_fit(solution, Basis::Calibration);
            let binner = Binner::new(scan, Some(&fit), (solution.tip.coords, AxisKind::Tip), l);
            Some((fit, binner))
        }
        _ => None,
    }
}

/// The estimator the options choose: multi-pivot, trimming, the plain least squares,
/// or the others (robust, weighted, corrected, the sphere fits).
fn estimate_as_chosen<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    solution: &Solution<W>,
    options: &Options,
    found: &mut Found,
    bins: Option<&Gatherer>,
    loaded: &mut Option<Loaded<W>>,
) -> Result<Calibration<W>, Failure> {
    if options.multi_pivot {
        found.method = Method::MultiPivot;
        found.robust = Robust::None;
        multi_pivot(source, scan, found, options.accuracy())
    } else if options.trim {
        trim(source, scan, options, found, loaded)
    } else if options.method == Method::OneStep && options.robust == Robust::None {
        plain(source, scan, solution, options, found, bins)
    } else {
        estimate(source, scan, solution.clone(), options, found, bins, loaded)
    }
}

/// The estimator found no answer: the refusal (two pivots explained by their cause,
/// for the default estimator), with the plain least-squares fit showing why.
fn refused_estimate<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    solution: &Solution<W>,
    options: &Options,
    e: CalibrationError,
    layout: Option<&Layout>,
) -> Outcome {
    // Two groups agreeing on two pivots: the poses tell which of the causes.
    let e = match e {
        CalibrationError::TwoPivots { .. } if is_default(options) => {
            match explain_two_pivots(source, scan, solution) {
                Ok(Some(cause)) => cause,
                Ok(None) => e,
                Err(err) => return failed(err),
            }
        }
        e => e,
    };
    // The plain least-squares fit shows why the estimator found no answer.
    let data = layout.map(|l| {
        let fit = least_squares_fit(solution, Basis::RefusedLeastSquares);
        let axis = (solution.tip.coords, AxisKind::Tip);
        report_data::gather(source, scan, Some(&fit), axis, l)
    });
    Outcome {
        result: Err(refusal(source, scan, e)),
        data,
    }
}

/// The accepted answer made a report: the spin recording's shaft, the orientation
/// figures, the warnings found after the solve, and the figures' data (from the early
/// bins where they rode along, else from a pass of their own).
#[allow(clippy::too_many_arguments)]
fn conclude<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    mut cal: Calibration<W>,
    mut found: Found,
    convention: Option<Option<Warning>>,
    early: Option<&(Fit, Binner)>,
    options: &Options,
    layout: Option<&Layout>,
) -> Outcome {
    let (shaft, shaft_error) = match &options.spin {
        Some(input) => match shaft::<W>(input, options, &cal.tip.coords) {
            Ok(s) => (Some(s), None),
            Err(e) => (None, Some(e)),
        },
        None => (None, None),
    };
    let orientation = match orientation_of(source, scan, &cal, &mut found) {
        Ok(o) => o,
        Err(e) => return failed(e),
    };
    if let Err(e) = warn_after(source, scan, &mut cal, orientation.as_ref(), convention) {
        return failed(e);
    }
    let fit = layout.map(|_| calibrated_fit(&cal, &found));
    let early_bins = found.bins.take();
    let mut report = report(source, scan, cal, found, shaft, options);
    if let Some(f) = orientation {
        report.tilt_deg = Some(f.tilt_deg);
        report.tilt_max_deg = Some(f.tilt_max_deg);
        report.spin_deg = f.spin_deg.is_finite().then_some(f.spin_deg);
    }
    let data = match (layout, &fit, early_bins, early) {
        (Some(_), Some(fit), Some(state), Some((_, binner))) => {
            Some(Ok(binner.finish(state, scan, Some(fit))))
        }
        (Some(l), Some(fit), _, _) => Some(report_data::gather(
            source,
            scan,
            Some(fit),
            coverage_axis(&report),
            l,
        )),
        _ => None,
    };
    Outcome {
        result: match shaft_error {
            Some(e) => Err(e),
            None => Ok(report),
        },
        data,
    }
}

/// The tilt and spin figures over the poses of the solve: summed in the streaming
/// pass 2 when it ran over exactly them, else in a pass that skips the rejected and
/// trimmed poses.
fn orientation_of<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    cal: &Calibration<W>,
    found: &mut Found,
) -> Result<Option<pivotcal_core::tilt::TiltSpinFigures>, Error> {
    match found.tilt.take() {
        // Summed in the streaming pass 2 over exactly the poses of the solve.
        Some(t) if found.rejected.is_empty() && found.trimmed.is_empty() => Ok(t.figures()),
        _ => {
            let mut skip: Vec<usize> = found
                .rejected
                .iter()
                .chain(&found.trimmed)
                .copied()
                .collect();
            skip.sort_unstable();
            checks::orientation(source, scan, cal, &skip)
        }
    }
}

/// `--robust none` with the one-step method: the least-squares answer of pass 1, its
/// residual figures, tilt, report bins and the tracker accuracy's sums gathered in one
/// streaming pass, and the textbook covariance.
fn plain<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    solution: &Solution<W>,
    options: &Options,
    found: &mut Found,
    bins: Option<&Gatherer>,
) -> Result<Calibration<W>, Failure> {
    let tip = solution.tip.coords;
    let accuracy = options.accuracy();
    checks::for_each_used_with_tilt(
        source,
        scan,
        &tip,
        || {
            (
                ResidualStats::new(),
                bins.map(|g| g.state()),
                accuracy.map(|_| AccuracySums::new(tip)),
            )
        },
        |s, i, p| {
            s.0.add(&solution.residual(p));
            if let (Some(g), Some(st)) = (bins, &mut s.1) {
                g.visit(st, i, p.rotation(), p.translation());
            }
            if let Some(a) = &mut s.2 {
                a.add(p.rotation());
            }
        },
    )
    .map(|(parts, tilt)| {
        found.tilt = tilt;
        let mut stats = ResidualStats::new();
        let mut states = Vec::new();
        let mut sums: Option<AccuracySums> = None;
        for (p, st, a) in parts {
            stats.merge(&p);
            states.extend(st);
            match (&mut sums, a) {
                (Some(all), Some(a)) => all.merge(&a),
                (None, a) => sums = a,
                _ => {}
            }
        }
        found.bins = bins.map(|g| report_data::merge_states(states, g));
        let mut cal = Calibration::new(solution.clone(), &stats);
        let p = solution.unscaled_covariance;
        let sys = sums.zip(accuracy).map(|(a, acc)| a.covariance(acc, &p));
        found.uncertainty = Some(uncertainty::model(&mut cal, "least-squares", sys, accuracy));
        cal
    })
    .map_err(Failure::Source)
}

/// The warnings found once the answer is known: poses cut, too little tilt, a tip
/// behind the tool, and, with large residuals, a frame convention that fits better.
fn warn_after<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    cal: &mut Calibration<W>,
    orientation: Option<&pivotcal_core::tilt::TiltSpinFigures>,
    convention: Option<Option<Warning>>,
) -> Result<(), Error> {
    cal.warnings.extend(checks::cut_warning(&scan.skipped));
    cal.warnings.extend(checks::tilt_warning(cal, orientation));
    if W::NAME == Tracker::NAME {
        cal.warnings.extend(checks::inverted_warning(
            &cal.tip.coords,
            &cal.pivot.coords,
            source.units(),
        ));
    }
    if cal
        .warnings
        .iter()
        .any(|w| matches!(w, Warning::LargeResiduals { .. }))
    {
        match convention.map_or_else(|| checks::convention_warning::<W>(source, scan.dedupe), Ok) {
            Ok(w) => cal.warnings.extend(w),
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// The residuals' basis of a calibration: its tip, its pivot(s), what it set aside, and
/// the noise model it fitted (else the isotropic residual variance).
fn calibrated_fit<W: Frame>(cal: &Calibration<W>, found: &Found) -> Fit {
    let tip = cal.tip.coords;
    let mut rejected = found.rejected.clone();
    rejected.sort_unstable();
    let mut trimmed = found.trimmed.clone();
    trimmed.sort_unstable();
    let centres = match &found.multi_pivot {
        Some(mp) => mp.pivots.clone(),
        None => vec![cal.pivot.coords],
    };
    let model = match &found.noise {
        Some(noise) => Some(DistanceModel::from_noise(noise, &tip)),
        None => (cal.residual_variance.is_finite() && cal.residual_variance > 0.0)
            .then(|| DistanceModel::isotropic(cal.residual_variance)),
    };
    let range = HISTOGRAM_RMS * cal.figures.rms_distance;
    Fit {
        basis: Basis::Calibration,
        tip,
        centres,
        rejected,
        trimmed,
        model,
        range: histogram_range(range, cal.figures.max_distance),
    }
}

/// The plain least-squares fit of every pose: the answer of the default estimators on
/// clean data, or what a refused estimate started from.
fn least_squares_fit<W: Frame>(solution: &Solution<W>, basis: Basis) -> Fit {
    let rms = (solution.sum_squares / solution.poses.max(1) as f64).sqrt();
    Fit {
        basis,
        tip: solution.tip.coords,
        centres: vec![solution.pivot.coords],
        rejected: Vec::new(),
        trimmed: Vec::new(),
        model: None,
        range: histogram_range(HISTOGRAM_RMS * rms, rms),
    }
}

/// The histogram's range in RMS distances: the 99.9% limit of clean residuals is 2.3 to
/// 2.6 of them (isotropic noise to rotation noise dominating).
pub(crate) const HISTOGRAM_RMS: f64 = 4.0;

/// A positive histogram range, even for residuals that are all zero.
pub(crate) fn histogram_range(range: f64, fallback: f64) -> f64 {
    if range.is_finite() && range > 0.0 {
        range
    } else if fallback.is_finite() && fallback > 0.0 {
        1.05 * fallback
    } else {
        1e-9
    }
}

/// The tool-frame direction the coverage figure follows: the measured shaft, else the
/// tip's direction.
fn coverage_axis(report: &Report) -> (Vector3<f64>, AxisKind) {
    match &report.shaft {
        Some(s) => (s.direction, AxisKind::Shaft),
        None if report.tip.norm() > 0.0 => (report.tip, AxisKind::Tip),
        None => (Vector3::z(), AxisKind::Weakest),
    }
}

/// What [`check_divots`] found.
enum Checked {
    /// The answer stands (with any warning added); the convention check's finding when
    /// it already ran.
    Answer(Option<Option<Warning>>),
    /// One pivot cannot fit the recording, and why.
    Unfit(CalibrationError),
}

/// The default estimator's choice, the one that refuses what one pivot cannot fit.
fn is_default(options: &Options) -> bool {
    !options.multi_pivot
        && !options.trim
        && options.method == Method::OneStep
        && options.robust == Robust::Auto
}

/// Millimetres per unit of a source that states its unit.
fn mm_per_unit(source: &dyn PoseSource) -> Option<f64> {
    source.units().and_then(checks::metres_per).map(|m| m * 1e3)
}

/// A single-pivot answer on a recording that rests in several divots in turn is not the
/// tip (unless it agrees with the divots' one tip: the robust search kept one divot's
/// poses). Looked for only where the answer already shows trouble (residuals too large for
/// a tracker's noise, or a tenth of the poses or more rejected or cut), on the poses an
/// estimator loaded, else loaded for it; a clean recording costs nothing.
///
/// With the default estimator, an answer whose noise model or residuals are beyond any
/// tracker's ([`unfit::TrackerBounds`]) is refused with its cause
/// ([`unfit::diagnose`]), unless the rotations read in another convention fit (that
/// warning names the fix); with the others, several divots are warned about
/// ([`Warning::SeveralDivots`]).
fn check_divots<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    cal: &mut Calibration<W>,
    found: &Found,
    loaded: Option<Loaded<W>>,
    options: &Options,
) -> Result<Checked, Error> {
    let given = scan.acc.len() as usize;
    let dropped = found.rejected.len() + found.trimmed.len();
    let large = cal
        .warnings
        .iter()
        .any(|w| matches!(w, Warning::LargeResiduals { .. }));
    if !(large || 10 * dropped >= given) {
        return Ok(Checked::Answer(None));
    }
    let tip_length = cal.tip.coords.norm();
    let bounds = unfit::TrackerBounds::new::<W>(mm_per_unit(source), tip_length);
    let beyond = is_default(options)
        && bounds.exceeded(
            found.noise.as_ref(),
            cal.figures.rms_distance,
            tip_length,
            cal.pivot.coords.norm(),
        );
    let mut convention = None;
    if beyond {
        let c = checks::convention_warning::<W>(source, scan.dedupe)?;
        let read_wrong = c.is_some();
        convention = Some(c);
        if !read_wrong {
            let poses = match loaded {
                Some((_, poses)) => poses,
                None => load(source, scan)?.1,
            };
            return Ok(Checked::Unfit(unfit::diagnose(&poses, &bounds)));
        }
    }
    let poses = match loaded {
        Some((_, poses)) => poses,
        None => load(source, scan)?.1,
    };
    if let Some(w) = segment::several_divots_against(&poses, &cal.tip.coords, &cal.tip_covariance) {
        cal.warnings.push(w);
    }
    Ok(Checked::Answer(convention))
}

/// The cause behind two groups of poses agreeing on two pivots, where the poses tell
/// it: several divots, a divot that moved, or two tools' poses.
fn explain_two_pivots<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    solution: &Solution<W>,
) -> Result<Option<CalibrationError>, Error> {
    let (_, poses) = load(source, scan)?;
    let tip_length = solution.tip.coords.norm();
    let bounds = unfit::TrackerBounds::new::<W>(mm_per_unit(source), tip_length);
    Ok(match unfit::diagnose(&poses, &bounds) {
        e @ (CalibrationError::SeveralDivots { .. }
        | CalibrationError::MovedDivot { .. }
        | CalibrationError::TwoTools { .. }) => Some(e),
        _ => None,
    })
}

/// An estimator's failure: reading the source again, or the estimate itself.
enum Failure {
    Source(Error),
    Estimate(CalibrationError),
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        Failure::Source(e)
    }
}

impl From<CalibrationError> for Failure {
    fn from(e: CalibrationError) -> Self {
        Failure::Estimate(e)
    }
}

/// The used poses in memory with their input indices.
type Loaded<W> = (Vec<usize>, Vec<Pose<Tool, W>>);

/// Loads the used poses (for the estimators that need them all at once).
fn load<W: Select>(source: &dyn PoseSource, scan: &Scan<W>) -> Result<Loaded<W>, Error> {
    let parts = pipeline::for_each_used(source, scan, Vec::new, |v, i, p| v.push((i, *p)))?;
    Ok(parts.into_iter().flatten().unzip())
}

/// The estimators beyond the plain streaming one: the default (one-step, robust auto)
/// streams its pass 2 and loads the poses only when slips are suspected; the others
/// load them.
fn estimate<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    solution: Solution<W>,
    options: &Options,
    found: &mut Found,
    bins: Option<&Gatherer>,
    loaded: &mut Option<Loaded<W>>,
) -> Result<Calibration<W>, Failure> {
    if options.method == Method::OneStep && options.robust == Robust::Auto {
        let p = solution.unscaled_covariance;
        let tip = solution.tip.coords;
        let accuracy = options.accuracy();
        let (parts, tilt) = checks::for_each_used_with_tilt(
            source,
            scan,
            &solution.tip.coords,
            || {
                (
                    AutoPass::new(solution.clone()),
                    bins.map(|g| g.state()),
                    UncertaintyPass::new(scan.total, &p, &tip, accuracy),
                )
            },
            |s, i, pose| {
                let e = s.0.add(pose);
                s.2.add(i, pose.rotation(), &e);
                if let (Some(g), Some(st)) = (bins, &mut s.1) {
                    g.visit(st, i, pose.rotation(), pose.translation());
                }
            },
        )?;
        let mut passes = Vec::with_capacity(parts.len());
        let mut states = Vec::with_capacity(parts.len());
        let mut honest: Option<UncertaintyPass> = None;
        for (a, st, u) in parts {
            passes.push(a);
            states.push(st);
            match &mut honest {
                Some(h) => h.merge(&u),
                None => honest = Some(u),
            }
        }
        let mut passes = passes.into_iter();
        let mut pass = passes
            .next()
            .unwrap_or_else(|| AutoPass::new(solution.clone()));
        passes.for_each(|p| pass.merge(&p));
        if !pass.needs_poses() {
            let mut fit = pass.finish();
            found.noise = Some(fit.noise);
            found.bins =
                bins.map(|g| report_data::merge_states(states.into_iter().flatten().collect(), g));
            found.tilt = tilt;
            if let Some(h) = honest {
                let bias = robust::rotation_noise_bias(&solution, h.len(), fit.noise.rot_sd);
                found.uncertainty = Some(h.apply(&mut fit.calibration, &p, accuracy, bias));
            }
            return Ok(fit.calibration);
        }
        let (index, poses) = load(source, scan)?;
        let mut fit = pass.refine(&poses, &config(options))?;
        found.rejected = fit.outliers.iter().map(|&k| index[k]).collect();
        found.noise = Some(fit.noise);
        // The plain answer kept (no pose rejected) carries least squares' bias under
        // rotation noise.
        let bias = fit
            .outliers
            .is_empty()
            .then(|| robust::rotation_noise_bias(&solution, poses.len() as u64, fit.noise.rot_sd))
            .flatten();
        found.uncertainty = Some(honest_in_memory(
            &mut fit.calibration,
            &index,
            &poses,
            &fit.outliers,
            scan.total,
            None,
            accuracy,
            bias,
        ));
        *loaded = Some((index, poses));
        return Ok(fit.calibration);
    }
    let (index, poses) = load(source, scan)?;
    let mut fit = fit_in_memory(&poses, options)?;
    found.rejected = fit.rejected.iter().map(|&k| index[k]).collect();
    found.noise = fit.noise;
    found.uncertainty = Some(memory_uncertainty(
        &mut fit, &index, &poses, scan.total, options,
    ));
    *loaded = Some((index, poses));
    Ok(fit.calibration)
}

/// The honest covariance of an estimate on the poses `poses` (input indices `index`)
/// but those at `rejected` (indices into `poses`, sorted).
#[allow(clippy::too_many_arguments)]
fn honest_in_memory<W: Frame>(
    cal: &mut Calibration<W>,
    index: &[usize],
    poses: &[Pose<Tool, W>],
    rejected: &[usize],
    total: usize,
    noise: Option<&NoiseModel>,
    accuracy: Option<pivotcal_core::accuracy::Accuracy>,
    bias: Option<nalgebra::Vector6<f64>>,
) -> UncertaintyReport {
    let kept: Vec<(usize, Pose<Tool, W>)> = (0..poses.len())
        .filter(|k| rejected.binary_search(k).is_err())
        .map(|k| (index[k], poses[k]))
        .collect();
    uncertainty::in_memory(cal, &kept, total, noise, accuracy, bias)
}

/// The covariance an in-memory estimate reports: the block jackknife for the
/// least-squares family (weighted by the fitted noise for the weighted method), the
/// estimator's own for `--robust none` (the textbook figure) and the sphere fits.
fn memory_uncertainty<W: Frame>(
    fit: &mut MemoryFit<W>,
    index: &[usize],
    poses: &[Pose<Tool, W>],
    total: usize,
    options: &Options,
) -> UncertaintyReport {
    let accuracy = options.accuracy();
    let own = |cal: &mut Calibration<W>, what| {
        let sys = accuracy.and_then(|acc| {
            let kept = (0..poses.len())
                .filter(|k| fit.rejected.binary_search(k).is_err())
                .map(|k| *poses[k].rotation());
            let p = least_squares_inverse(kept.clone())?;
            Some(pivotcal_core::accuracy::accuracy_covariance(
                kept,
                cal.tip.coords,
                acc,
                &p,
            ))
        });
        uncertainty::model(cal, what, sys, accuracy)
    };
    match (options.method, options.robust) {
        (Method::TwoStep | Method::Sphere, _) | (Method::OneStep, Robust::None) => {
            let mut cal = fit.calibration.clone();
            let u = own(&mut cal, "least-squares");
            fit.calibration = cal;
            u
        }
        (Method::Weighted, _) => {
            let noise = fit.noise;
            // Weighting does not take away the bias that rotation noise gives a solve
            // of the measured rotations. It is found for the weights used, by a
            // parametric bootstrap around the fit, and taken off the answer: a bias
            // carried as variance instead widens the ellipsoid along it (coverage
            // 0.977 at 1000 poses in a 15 deg cone) and leaves the tip as far off.
            if let Some(b) = noise
                .as_ref()
                .and_then(|m| pivotcal_core::weighted_bias(poses, &fit.calibration, m))
            {
                fit.calibration.pivot.coords -= b.fixed_rows::<3>(0);
                fit.calibration.tip.coords -= b.fixed_rows::<3>(3);
            }
            honest_in_memory(
                &mut fit.calibration,
                index,
                poses,
                &fit.rejected,
                total,
                noise.as_ref(),
                accuracy,
                None,
            )
        }
        _ => honest_in_memory(
            &mut fit.calibration,
            index,
            poses,
            &fit.rejected,
            total,
            None,
            accuracy,
            None,
        ),
    }
}

/// `(sum J^T J)^{-1}` of the poses with these rotations.
fn least_squares_inverse(rotations: impl Iterator<Item = Matrix3<f64>>) -> Option<Matrix6<f64>> {
    let mut n = Matrix6::zeros();
    for r in rotations {
        n += uncertainty::jt_j(&r);
    }
    n.try_inverse()
}

/// An estimate on poses in memory.
struct MemoryFit<W: pivotcal_core::Frame> {
    calibration: Calibration<W>,
    /// Indices into the poses given.
    rejected: Vec<usize>,
    noise: Option<NoiseModel>,
}

/// The chosen method and outlier handling on poses in memory: the one dispatch of
/// estimators.
fn fit_in_memory<W: Select>(
    poses: &[Pose<Tool, W>],
    options: &Options,
) -> Result<MemoryFit<W>, CalibrationError> {
    let plain = |calibration| MemoryFit {
        calibration,
        rejected: Vec::new(),
        noise: None,
    };
    let config = config(options);
    let fit = match (options.method, options.robust) {
        (Method::Weighted, _) => {
            let f = pivotcal_core::weighted(poses, options.noise)?;
            return Ok(MemoryFit {
                calibration: f.calibration,
                rejected: Vec::new(),
                noise: Some(f.noise),
            });
        }
        (Method::TwoStep, _) => return Ok(plain(sphere_fit(poses, SphereMethod::TwoStep)?)),
        (Method::Sphere, _) => return Ok(plain(sphere_fit(poses, SphereMethod::Geometric)?)),
        (_, Robust::Ransac) => robust::ransac(poses, &config),
        (_, Robust::Irls) => robust::irls(poses, MEstimator::Tukey, &config),
        (_, Robust::Sigma3) => robust::sigma3(poses),
        (_, Robust::None) => robust::plain(poses).and_then(|mut f| {
            // The least-squares covariance of the report, as the streaming path gives.
            let c = Calibration::from_poses(poses)?;
            f.calibration.tip_covariance = c.tip_covariance;
            f.calibration.pivot_covariance = c.pivot_covariance;
            f.calibration.pivot_tip_covariance = c.pivot_tip_covariance;
            Ok(f)
        }),
        (_, Robust::Auto) => robust::auto(poses, &config),
    }?;
    if options.method == Method::Corrected {
        let kept: Vec<Pose<Tool, W>> = (0..poses.len())
            .filter(|i| fit.outliers.binary_search(i).is_err())
            .map(|i| poses[i])
            .collect();
        let mut cal = pivotcal_core::corrected(&kept, options.noise)?;
        cal.warnings.extend(
            fit.calibration
                .warnings
                .iter()
                .filter(|w| matches!(w, Warning::Rejected { .. }))
                .cloned(),
        );
        return Ok(MemoryFit {
            calibration: cal,
            rejected: fit.outliers,
            noise: None,
        });
    }
    Ok(MemoryFit {
        calibration: fit.calibration,
        rejected: fit.outliers,
        noise: Some(fit.noise),
    })
}

/// Trimming: the motion before and after the pivoting is cut, the rest calibrated as
/// the options say.
fn trim<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    options: &Options,
    found: &mut Found,
    loaded: &mut Option<Loaded<W>>,
) -> Result<Calibration<W>, Failure> {
    let (index, poses) = load(source, scan)?;
    let t = segment::trim(&poses)?;
    let mut fit = fit_in_memory(&poses[t.first..=t.last], options)?;
    found.uncertainty = Some(memory_uncertainty(
        &mut fit,
        &index[t.first..=t.last],
        &poses[t.first..=t.last],
        scan.total,
        options,
    ));
    found.trimmed = index[..t.first].to_vec();
    found.trimmed.extend(&index[t.last + 1..]);
    found.rejected = fit.rejected.iter().map(|&k| index[t.first + k]).collect();
    found.noise = fit.noise;
    let report = TrimReport {
        before: t.before,
        after: t.after,
        first_kept: index[t.first],
        last_kept: index[t.last],
    };
    let mut cal = fit.calibration;
    cal.warnings.push(Warning::Trimmed {
        before: report.before,
        after: report.after,
        first_kept: report.first_kept,
        last_kept: report.last_kept,
    });
    found.trim = Some(report);
    *loaded = Some((index, poses));
    Ok(cal)
}

/// Several divots: one tip, one pivot per divot.
fn multi_pivot<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    found: &mut Found,
    accuracy: Option<pivotcal_core::accuracy::Accuracy>,
) -> Result<Calibration<W>, Failure> {
    let (index, poses) = load(source, scan)?;
    let mp = segment::multi_pivot(&poses)?;
    let k = mp.pivots.len();
    let mut stats = ResidualStats::new();
    for seg in &mp.segments {
        for p in &poses[seg.first..=seg.last] {
            stats.add(&(p.rotation() * mp.tip + p.translation() - mp.pivots[seg.pivot]));
        }
    }
    let used: usize = mp.pivot_poses.iter().sum();
    // [pivot; tip] of the first divot per unit residual variance, as a single solve
    // reports it: the joint solve's blocks (segment::MultiPivot's covariances).
    let r0 = mp.mean_rotations[0];
    let p_tip = mp.tip_unscaled;
    let mut unscaled = Matrix6::zeros();
    unscaled
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Matrix3::identity() / mp.pivot_poses[0] as f64 + r0 * p_tip * r0.transpose()));
    unscaled
        .fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(r0 * p_tip));
    unscaled
        .fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(p_tip * r0.transpose()));
    unscaled.fixed_view_mut::<3, 3>(3, 3).copy_from(&p_tip);
    let sol = Solution {
        tip: Point::from_vector(mp.tip),
        pivot: Point::from_vector(mp.pivots[0]),
        unscaled_covariance: unscaled,
        poses: used,
        sum_squares: stats.sum_squares(),
        motion: mp.motion.clone(),
    };
    let mut cal = Calibration::new(sol, &stats);
    cal.tip_covariance = mp.tip_covariance();
    cal.pivot_covariance = mp.pivot_covariance(0, 0);
    cal.pivot_tip_covariance = mp.pivot_tip_covariance(0);
    cal.residual_variance = mp.residual_variance;
    cal.dof = mp.dof;
    let (report, cov) = uncertainty::multi_pivot(&mut cal, &mp, &poses, accuracy);
    found.uncertainty = Some(report);
    let pivot_cov = |i: usize, j: usize| -> Matrix3<f64> {
        cov.fixed_view::<3, 3>(3 + 3 * i, 3 + 3 * j).into_owned()
    };
    found.trimmed = mp.trimmed.iter().map(|&i| index[i]).collect();
    cal.warnings.push(Warning::Divots {
        divots: k,
        segments: mp.segments.len(),
        unused: found.trimmed.len(),
    });
    found.multi_pivot = Some(MultiPivotReport {
        pivots: mp.pivots.clone(),
        pivot_poses: mp.pivot_poses.clone(),
        pivot_covariances: (0..k).map(|i| pivot_cov(i, i)).collect(),
        pivot_distances: mp
            .distances
            .iter()
            .map(|d| PivotDistance {
                from: d.from,
                to: d.to,
                distance: d.distance,
                distance_sd: {
                    // The two pivots' joint covariance carried to their distance.
                    let c = pivot_cov(d.from, d.from) + pivot_cov(d.to, d.to)
                        - pivot_cov(d.from, d.to)
                        - pivot_cov(d.to, d.from);
                    let u = (mp.pivots[d.from] - mp.pivots[d.to]).normalize();
                    let sd = (u.transpose() * c * u)[0].sqrt();
                    (d.sd.is_finite() && sd.is_finite()).then_some(sd)
                },
            })
            .collect(),
        segments: mp
            .segments
            .iter()
            .map(|s| SegmentReport {
                first: index[s.first],
                last: index[s.last],
                pivot: s.pivot,
            })
            .collect(),
    });
    Ok(cal)
}

/// The shaft direction from a spin recording, read in the same frame and with the same
/// duplicates policy as the calibration.
fn shaft<W: Select>(
    input: &crate::Input,
    options: &Options,
    tip: &Vector3<f64>,
) -> Result<ShaftReport, Error> {
    let opened = input.open()?;
    let source = opened.source();
    let scan = pipeline::scan::<W>(source, options.duplicates == Duplicates::Drop)?;
    let (_, poses) = load(source, &scan)?;
    let s = spin::shaft(&poses, Some(tip)).map_err(|e| Error::NoShaft {
        input: source.name().to_string(),
        source: e,
    })?;
    Ok(ShaftReport {
        direction: s.direction,
        covariance: s.covariance,
        sd_deg: s.sd_deg,
        spin_deg: s.spin_deg,
        to_tip_deg: s.direction.angle(tip).to_degrees(),
    })
}

/// The engine's report of an accepted calibration: the calibration's numbers with
/// what the run found around them (outliers, method, frame, shaft, limits).
fn report<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    cal: Calibration<W>,
    found: Found,
    shaft: Option<ShaftReport>,
    options: &Options,
) -> Report {
    let (weak, weak_sd) = cal.weakest_direction();
    let (outliers, rejected) = outliers_of(scan, &found);
    let tip = cal.tip.coords;
    let tip_transform = tip_transform_of(options.tip_axes, &tip, shaft.as_ref());
    let frame = if W::NAME == Reference::NAME {
        FrameName::Reference
    } else {
        FrameName::Tracker
    };
    let finite = |x: f64| x.is_finite().then_some(x);
    let limit_failures = limit_failures(&cal, options);
    let tip_ellipsoid = ellipsoid_report(&cal);
    Report {
        tip,
        pivot: cal.pivot.coords,
        tip_covariance: cal.tip_covariance,
        pivot_covariance: cal.pivot_covariance,
        pivot_tip_covariance: cal.pivot_tip_covariance,
        poses_total: scan.total,
        poses_used: cal.poses_used,
        outliers,
        rms_component: cal.figures.rms_component,
        rms_distance: cal.figures.rms_distance,
        mean_distance: cal.figures.mean_distance,
        max_distance: cal.figures.max_distance,
        method: found.method,
        robust: found.robust,
        units: source.units().map(str::to_string),
        warnings: cal.warnings,
        frame,
        tip_ellipsoid,
        residual_variance: finite(cal.residual_variance),
        dof: cal.dof,
        orientation_spread_deg: Some(cal.motion.spread_deg),
        tilt_deg: None,
        tilt_max_deg: None,
        spin_deg: None,
        weakest_direction: Some([weak.x, weak.y, weak.z]),
        weakest_sd: finite(weak_sd),
        skipped: scan.skipped.clone(),
        input: Some(format!("{} ({})", source.name(), source.description())),
        tool: None,
        version: env!("CARGO_PKG_VERSION").to_string(),
        poses_rejected: found.rejected.len(),
        poses_trimmed: found.trimmed.len(),
        noise_model: found.noise.as_ref().map(NoiseReport::from),
        multi_pivot: found.multi_pivot,
        trimmed: found.trim,
        shaft,
        tip_transform,
        tip_axes: options.tip_axes,
        reference_pairing: if frame == FrameName::Reference {
            source.pairing()
        } else {
            None
        },
        uncertainty: found.uncertainty,
        live: None,
        limit_failures,
        rejected,
    }
}

/// The poses left out of the solve, in input order: all of them (`outliers`: unused in
/// pass 1, rejected or trimmed), and those the robust step or the trimming left out.
fn outliers_of<W: Frame>(scan: &Scan<W>, found: &Found) -> (Vec<usize>, Vec<usize>) {
    let mut rejected: Vec<usize> = found.rejected.clone();
    rejected.extend(&found.trimmed);
    rejected.sort_unstable();
    let mut outliers = scan.unused.clone();
    outliers.extend(&rejected);
    outliers.sort_unstable();
    outliers.dedup();
    (outliers, rejected)
}

/// TipToTool as a 4x4 matrix, its rotation as `--tip-axes` says (`None` when the
/// shaft axes are asked for and no direction gives them).
fn tip_transform_of(
    axes: TipAxes,
    tip: &Vector3<f64>,
    shaft: Option<&ShaftReport>,
) -> Option<[[f64; 4]; 4]> {
    match axes {
        TipAxes::Identity => Some(pivotcal_io::export::tip_to_tool([tip.x, tip.y, tip.z])),
        TipAxes::Shaft => spin::tip_transform(tip, shaft.map(|s| &s.direction)).map(|t| {
            let r = t.rotation();
            let o = t.translation();
            let mut m = [[0.0, 0.0, 0.0, 1.0]; 4];
            for (i, row) in m.iter_mut().take(3).enumerate() {
                *row = [r[(i, 0)], r[(i, 1)], r[(i, 2)], o[i]];
            }
            m
        }),
    }
}

/// The tip's 95% ellipsoid, where its semi-axes are finite.
fn ellipsoid_report<W: Frame>(cal: &Calibration<W>) -> Option<EllipsoidReport> {
    let e = cal.tip_ellipsoid(0.95);
    let axes: [[f64; 3]; 3] = std::array::from_fn(|k| {
        let c = e.axes.column(k);
        [c[0], c[1], c[2]]
    });
    e.semi_axes
        .iter()
        .all(|s| s.is_finite())
        .then_some(EllipsoidReport {
            level: e.level,
            semi_axes: e.semi_axes,
            axes,
        })
}

/// The `--max-*` limits the calibration fails.
fn limit_failures<W: Frame>(cal: &Calibration<W>, options: &Options) -> Vec<LimitFailure> {
    let mut limit_failures = Vec::new();
    if let Some(limit) = options.limits.max_rms_distance {
        if cal.figures.rms_distance > limit {
            limit_failures.push(LimitFailure::RmsDistance {
                value: cal.figures.rms_distance,
                limit,
            });
        }
    }
    limit_failures
}
