//! CLI errors carry their exit code (CONVENTIONS.md): 2 bad input or usage, 3 no
//! calibration possible, 4 a user-set limit failed.

use std::fmt;

/// An error with the exit code it maps to.
#[derive(Debug)]
pub struct CliError {
    /// Exit code: 2, 3 or 4.
    pub code: u8,
    /// The message, already naming file, line and problem where there is one.
    pub message: String,
}

impl CliError {
    /// Usage error or unusable input (exit 2).
    pub fn input(message: impl Into<String>) -> Self {
        CliError {
            code: 2,
            message: message.into(),
        }
    }

    /// The data cannot give a calibration (exit 3).
    pub fn no_calibration(message: impl Into<String>) -> Self {
        CliError {
            code: 3,
            message: message.into(),
        }
    }

    /// A result fails a user-set limit (exit 4).
    pub fn limit(message: impl Into<String>) -> Self {
        CliError {
            code: 4,
            message: message.into(),
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl From<pivotcal_io::ReadError> for CliError {
    fn from(e: pivotcal_io::ReadError) -> Self {
        CliError::input(e.to_string())
    }
}

impl From<pivotcal_core::CalibrationError> for CliError {
    fn from(e: pivotcal_core::CalibrationError) -> Self {
        CliError::no_calibration(format!("cannot calibrate: {e}"))
    }
}

/// Result alias for subcommands.
pub type CliResult<T> = Result<T, CliError>;

/// An error writing an output file (exit 2, naming the file).
pub fn write_error(path: &str, e: std::io::Error) -> CliError {
    CliError::input(format!("{path}: cannot write: {e}"))
}
