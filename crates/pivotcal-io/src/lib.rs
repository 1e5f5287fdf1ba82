//! # pivotcal-io
//!
//! Streaming readers of pose recordings (the files trackers and toolkits write) and
//! writers of calibration results. Readers never load a whole file: they yield one
//! [`PoseRecord`] at a time, and every problem is a [`ReadError`] naming the file, the
//! line (or frame) and what is wrong.
#![deny(missing_docs)]

use pivotcal_core::{Pose, Tool, Tracker};
use std::fmt;

/// One pose as read from a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseRecord {
    /// 0-based index among all poses read, in input order, including those whose
    /// status marks them invalid (CONVENTIONS.md `outliers` uses these indices).
    pub index: usize,
    /// 1-based line number (or frame number, for formats without lines) for messages.
    pub line: usize,
    /// Timestamp in seconds, when the format has one.
    pub time: Option<f64>,
    /// The pose, or why this row is not usable (status not OK, tool missing, occluded).
    pub pose: Result<Pose<Tool, Tracker>, Skipped>,
}

/// Why a row that was read holds no usable pose. Such rows are skipped and counted, not
/// errors.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Skipped {
    /// Plain words, e.g. `status "INVALID"`, `tool missing`, `occluded`.
    pub reason: String,
}

/// A problem with the input: exit code 2 in the CLI.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ReadError {
    /// The file as the user named it (`-` for stdin).
    pub file: String,
    /// 1-based line (or frame) number, when the problem is at one place.
    pub line: Option<usize>,
    /// What is wrong, and where useful how to fix it.
    pub message: String,
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}: {}", self.file, line, self.message),
            None => write!(f, "{}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for ReadError {}
