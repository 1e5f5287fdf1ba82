//! What a calibration is asked to do: one [`Options`] value for every entry point.

use pivotcal_core::NoiseModel;
use serde::Serialize;

/// The estimator.
///
/// How to add one: write it in `pivotcal-core` (a function from poses to a
/// `Calibration`), add an arm here, and one arm in the dispatch (`fit_in_memory` in the
/// `run` module); the accuracy table picks it up from [`Method::ALL`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Method {
    /// The report's one-step least squares (Low, UNC 2002).
    #[default]
    OneStep,
    /// Weighted least squares by the fitted translation and rotation noise.
    Weighted,
    /// One-step minus the expected errors-in-variables bias of rotation noise.
    Corrected,
    /// Yaniv's algebraic two-step (sphere centre, then the tip).
    TwoStep,
    /// A geometric sphere fit.
    Sphere,
    /// One tip and one pivot per divot, for a recording that visits several; set by
    /// [`Options::multi_pivot`], not chosen directly.
    #[cfg_attr(feature = "clap", value(skip))]
    MultiPivot,
}

impl Method {
    /// The estimators a caller can choose, in the order help and tables list them.
    pub const ALL: [Method; 5] = [
        Method::OneStep,
        Method::Weighted,
        Method::Corrected,
        Method::TwoStep,
        Method::Sphere,
    ];

    /// The name in results and on the command line (`one-step`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            Method::OneStep => "one-step",
            Method::Weighted => "weighted",
            Method::Corrected => "corrected",
            Method::TwoStep => "two-step",
            Method::Sphere => "sphere",
            Method::MultiPivot => "multi-pivot",
        }
    }
}

/// Outlier handling (applies to the one-step and corrected methods).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Robust {
    /// Every pose and the plain answer when the data are clean; RANSAC when slips are
    /// found.
    #[default]
    Auto,
    /// Every pose.
    None,
    /// Consensus of random minimal sets, then least squares on the inliers.
    Ransac,
    /// Iteratively reweighted least squares with Tukey's biweight.
    Irls,
    /// PLUS's rule: drop poses with a coordinate residual beyond 3 standard deviations.
    Sigma3,
}

impl Robust {
    /// Every choice, in help order.
    pub const ALL: [Robust; 5] = [
        Robust::Auto,
        Robust::None,
        Robust::Ransac,
        Robust::Irls,
        Robust::Sigma3,
    ];

    /// The name in results and on the command line (`auto`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            Robust::Auto => "auto",
            Robust::None => "none",
            Robust::Ransac => "ransac",
            Robust::Irls => "irls",
            Robust::Sigma3 => "sigma3",
        }
    }
}

/// What to do with a pose that exactly repeats the previous one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Duplicates {
    /// Skip it: trackers resend their last frame when nothing new arrived, and a repeat
    /// carries no new information.
    #[default]
    Drop,
    /// Use it.
    Keep,
}

/// Limits on the result that the caller wants checked; a failed limit does not stop the
/// calibration, it is reported in [`crate::Report::limit_failures`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Limits {
    /// Largest acceptable `rms_distance` (input units).
    pub max_rms_distance: Option<f64>,
}

/// Everything a calibration is asked to do. `Options::default()` is what the command
/// line does without options.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// The estimator.
    pub method: Method,
    /// Outlier handling.
    pub robust: Robust,
    /// Cut the motion before and after the pivoting and calibrate on the rest.
    pub trim: bool,
    /// The tip visits several divots: one tip, one pivot per divot.
    pub multi_pivot: bool,
    /// Calibrate in the frame of this tracked reference (the source supplies the
    /// reference's poses, paired with the tool's).
    pub reference: Option<String>,
    /// A second recording spinning the tool about its shaft, for the shaft direction.
    pub spin: Option<crate::Input>,
    /// What to do with exact repeats.
    pub duplicates: Duplicates,
    /// Tip-to-pivot distance beyond which a pose is an outlier (input units); derived
    /// from the data when `None`.
    pub threshold: Option<f64>,
    /// Seed of the robust methods' random pose sets: the same seed gives the same answer.
    pub seed: u64,
    /// The tracker's noise for the weighted and corrected methods; estimated when `None`.
    pub noise: Option<NoiseModel>,
    /// The tracker's stated accuracy (RMS over its volume, input units, as tracker makers
    /// state it): its systematic error, which no single recording shows, is added to
    /// the covariance. `None` leaves it out, and the result says so.
    pub tracker_accuracy: Option<f64>,
    /// The kind of tracker the accuracy belongs to, which sets how fast its error
    /// changes across the volume ([`pivotcal_core::accuracy::TrackerKind`]).
    pub tracker_kind: pivotcal_core::accuracy::TrackerKind,
    /// Limits to check.
    pub limits: Limits,
    /// The rotation of the tip frame in the report's TipToTool transform
    /// ([`crate::Report::tip_transform`]), which every saved form of the calibration
    /// holds: the identity, or Z along the shaft.
    pub tip_axes: pivotcal_io::export::TipAxes,
}

impl Options {
    /// The tracker's accuracy with its kind, when one is stated.
    pub fn accuracy(&self) -> Option<pivotcal_core::accuracy::Accuracy> {
        self.tracker_accuracy
            .map(|rms| pivotcal_core::accuracy::Accuracy {
                rms,
                kind: self.tracker_kind,
            })
    }

    /// Checks the options against each other; the error names the options involved in
    /// the library's terms.
    pub fn check(&self) -> Result<(), crate::Error> {
        use crate::error::OptionError as E;
        let bad = |e| Err(crate::Error::Options(e));
        if self.trim && self.multi_pivot {
            return bad(E::TrimWithMultiPivot);
        }
        if let Some(t) = self.threshold {
            if !(t.is_finite() && t > 0.0) {
                return bad(E::Threshold(t));
            }
            // A threshold that would be ignored is refused rather than left to look
            // as if it had been applied.
            if self.multi_pivot {
                return bad(E::ThresholdUnused("multi-pivot"));
            }
            if !matches!(self.robust, Robust::Auto | Robust::Ransac | Robust::Irls) {
                return bad(E::ThresholdUnused(self.robust.name()));
            }
        }
        if let Some(n) = &self.noise {
            if !(n.trans_sd.is_finite()
                && n.trans_sd > 0.0
                && n.rot_sd.is_finite()
                && n.rot_sd > 0.0)
            {
                return bad(E::Noise {
                    trans_sd: n.trans_sd,
                    rot_sd_deg: n.rot_sd.to_degrees(),
                });
            }
        }
        if let Some(a) = self.tracker_accuracy {
            if !(a.is_finite() && a > 0.0) {
                return bad(E::TrackerAccuracy(a));
            }
        }
        if let Some(l) = self.limits.max_rms_distance {
            if !(l.is_finite() && l >= 0.0) {
                return bad(E::Limit(l));
            }
        }
        if self.method == Method::MultiPivot {
            return bad(E::MultiPivotAsMethod);
        }
        if self.multi_pivot && self.method != Method::OneStep {
            return bad(E::MultiPivotMethod(self.method));
        }
        Ok(())
    }
}
