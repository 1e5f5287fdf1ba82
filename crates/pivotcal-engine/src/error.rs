//! Why a calibration did not happen: typed, with the context a front end needs to word
//! advice in its own terms.

use crate::options::Method;
use pivotcal_core::CalibrationError;
use pivotcal_io::ReadError;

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

/// Why a calibration did not happen.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The recording could not be read (the error names file, line and problem).
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The options cannot be honoured.
    #[error(transparent)]
    Options(OptionError),
    /// The binary copy of the poses kept between the passes failed.
    #[error("temporary spool file: {0}")]
    Spool(#[source] std::io::Error),
    /// The poses cannot give a calibration.
    #[error("{input}: cannot calibrate from {used} usable pose(s) of {total} read: {source}")]
    NoCalibration {
        /// The input as named.
        input: String,
        /// Usable poses.
        used: usize,
        /// Poses read.
        total: usize,
        /// Why.
        #[source]
        source: CalibrationError,
    },
    /// The recording cannot be checked against the stored calibration.
    #[error("{input}: cannot check the calibration: {source}")]
    NoCheck {
        /// The recording as named.
        input: String,
        /// Why.
        #[source]
        source: pivotcal_core::verify::VerifyError,
    },
    /// The spin recording cannot give a shaft direction.
    #[error("{input}: cannot find the shaft: {source}")]
    NoShaft {
        /// The spin recording as named.
        input: String,
        /// Why.
        #[source]
        source: CalibrationError,
    },
}

impl Error {
    /// The estimation error behind a refusal, if this is one.
    pub fn calibration_error(&self) -> Option<&CalibrationError> {
        match self {
            Error::NoCalibration { source, .. } | Error::NoShaft { source, .. } => Some(source),
            _ => None,
        }
    }
}
