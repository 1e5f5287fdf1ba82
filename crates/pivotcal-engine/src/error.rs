//! Why a calibration did not happen: typed, with the context a front end needs to word
//! advice in its own terms.

use crate::options::OptionError;
use pivotcal_core::CalibrationError;
use pivotcal_io::ReadError;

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
