//! What a calibration is asked to do: one [`Options`] value for every entry point.
//!
//! [`Method::ALL`] and [`Robust::ALL`] are the registries of the estimators and the
//! outlier handlings: the command line's values and help, Python's names, the accuracy
//! table's rows and the checks of the JSON schema and the docs all come from them.

use pivotcal_core::NoiseModel;
use serde::{Serialize, Serializer};
use std::fmt;
use std::str::FromStr;

/// The estimator.
///
/// How to add one: write it in `pivotcal-core` (a function from poses to a
/// `Calibration`), add a variant here with its line in [`Method::ALL`], `name` and
/// `summary`, and its arm in the dispatch (`fit_in_memory` in the `run` module).
/// Parsing, the command line, Python and the accuracy table take it from
/// [`Method::ALL`]; the registry test of the `pivotcal` crate names the schema and doc
/// lines still missing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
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

    /// One line for people: what the estimator does (the command line's help).
    pub fn summary(&self) -> &'static str {
        match self {
            Method::OneStep => "The report's one-step least squares (Low, UNC 2002)",
            Method::Weighted => {
                "Weighted least squares by the fitted translation and rotation noise"
            }
            Method::Corrected => {
                "One-step minus the expected errors-in-variables bias of rotation noise"
            }
            Method::TwoStep => "Yaniv's algebraic two-step (sphere centre, then the tip)",
            Method::Sphere => "A geometric sphere fit",
            Method::MultiPivot => "One tip and one pivot per divot (the multi-pivot option)",
        }
    }
}

/// Outlier handling (applies to the one-step and corrected methods).
///
/// How to add one: write it in `pivotcal-core`'s `robust` module (one file under
/// `src/robust/`), add a variant here with its line in [`Robust::ALL`], `name` and
/// `summary`, and its arm in the dispatch (`fit_in_memory` in the `run` module).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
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

    /// One line for people: what the outlier handling does (the command line's help).
    pub fn summary(&self) -> &'static str {
        match self {
            Robust::Auto => "Every pose and the plain answer when the data are clean; RANSAC when slips are found",
            Robust::None => "Every pose",
            Robust::Ransac => "Consensus of random minimal sets, then least squares on the inliers",
            Robust::Irls => "Iteratively reweighted least squares with Tukey's biweight",
            Robust::Sigma3 => "PLUS's rule: drop poses with a coordinate residual beyond 3 standard deviations",
        }
    }
}

/// A name that is none of a registry's choices ([`Method::ALL`], [`Robust::ALL`]).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} \"{given}\"; expected one of: {}", .expected.join(", "))]
#[non_exhaustive]
pub struct UnknownChoice {
    /// What was being chosen: `method` or `robust`.
    pub what: &'static str,
    /// The name given.
    pub given: String,
    /// The names accepted, in help order.
    pub expected: Vec<&'static str>,
}

/// The entry of `all` named `s`.
fn choose<T: Copy>(
    what: &'static str,
    s: &str,
    all: &[T],
    name: fn(&T) -> &'static str,
) -> Result<T, UnknownChoice> {
    all.iter()
        .find(|c| name(c) == s)
        .copied()
        .ok_or_else(|| UnknownChoice {
            what,
            given: s.to_string(),
            expected: all.iter().map(name).collect(),
        })
}

impl FromStr for Method {
    type Err = UnknownChoice;

    /// One of [`Method::ALL`] by its [`Method::name`] (`multi-pivot` is the
    /// [`Options::multi_pivot`] option, not a name to choose).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        choose("method", s, &Method::ALL, Method::name)
    }
}

impl FromStr for Robust {
    type Err = UnknownChoice;

    /// One of [`Robust::ALL`] by its [`Robust::name`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        choose("robust", s, &Robust::ALL, Robust::name)
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for Robust {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for Method {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl Serialize for Robust {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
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
        use OptionError as E;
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

/// An option, or a pair of options, that cannot be honoured.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OptionError {
    /// Trimming and multi-pivot both cut the recording, differently.
    #[error("trimming and multi-pivot cannot be combined (multi-pivot already cuts the motion between divots)")]
    TrimWithMultiPivot,
    /// The outlier threshold is not a positive number.
    #[error("the outlier threshold {0} is not a positive number")]
    Threshold(f64),
    /// The noise override is not positive.
    #[error(
        "the noise model (translation {trans_sd}, rotation {rot_sd_deg} deg) must be positive"
    )]
    Noise {
        /// Translation sd given.
        trans_sd: f64,
        /// Rotation sd given (degrees).
        rot_sd_deg: f64,
    },
    /// A limit is not a non-negative number.
    #[error("the limit {0} is not a non-negative number")]
    Limit(f64),
    /// The tracker's accuracy is not a positive number.
    #[error("the tracker accuracy {0} is not a positive number")]
    TrackerAccuracy(f64),
    /// An outlier threshold was given to an outlier handling that has no use for one
    /// (the consensus search of ransac, irls and the default takes a distance).
    #[error("the outlier threshold applies to the auto, ransac and irls outlier handling only, not to {0}")]
    ThresholdUnused(&'static str),
    /// Multi-pivot is chosen by its own option.
    #[error("multi-pivot is not chosen as a method but by the multi-pivot option")]
    MultiPivotAsMethod,
    /// Multi-pivot solves by one-step least squares only.
    #[error("multi-pivot solves by one-step least squares; the {} method does not apply", .0.name())]
    MultiPivotMethod(Method),
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every choice parses back from its name, and its JSON is that name; the names are
    /// distinct within each registry.
    #[test]
    fn names_parse_back_and_are_the_json() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>(), Ok(m));
            assert_eq!(serde_json::to_string(&m).unwrap(), format!("\"{m}\""));
        }
        for r in Robust::ALL {
            assert_eq!(r.name().parse::<Robust>(), Ok(r));
            assert_eq!(serde_json::to_string(&r).unwrap(), format!("\"{r}\""));
        }
        assert_eq!(
            serde_json::to_string(&Method::MultiPivot).unwrap(),
            "\"multi-pivot\""
        );
        let mut names: Vec<_> = Method::ALL.iter().map(Method::name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Method::ALL.len());
    }

    /// A name outside the registry is refused with the names it accepts; multi-pivot is
    /// an option, not a method to name.
    #[test]
    fn unknown_names_list_the_choices() {
        let e = "multi-pivot".parse::<Method>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown method \"multi-pivot\"; expected one of: one-step, weighted, corrected, two-step, sphere"
        );
        let e = "Auto".parse::<Robust>().unwrap_err();
        assert_eq!(e.what, "robust");
        assert_eq!(e.expected, ["auto", "none", "ransac", "irls", "sigma3"]);
    }
}
