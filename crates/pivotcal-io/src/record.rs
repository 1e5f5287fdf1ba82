//! What reading a recording yields and is asked: the records ([`PoseRecord`]), the
//! options ([`ReadOptions`]), what was found ([`SourceInfo`]) and the tools a file holds
//! ([`ToolName`]). Plain data, used by every reader and by the opening of a recording.

use crate::Format;
use pivotcal_core::{Pose, Reference, SkipReason, Tool, Tracker};
use std::fmt;

/// One pose as read from a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseRecord {
    /// 0-based index among all poses read, in input order, including those whose
    /// status marks them invalid (the calibration's `outliers` list uses these indices).
    pub index: usize,
    /// 1-based line number (or frame number, for formats without lines) for messages.
    pub line: usize,
    /// Timestamp in seconds, when the format has one.
    pub time: Option<f64>,
    /// The pose, or why this row is not usable (status not OK, tool missing, occluded).
    /// When a reference is read ([`ReadOptions::reference`]), this is also `Err` when the
    /// reference is unusable in this frame, so `pose.is_ok()` alone decides whether a
    /// frame is used.
    pub pose: Result<Pose<Tool, Tracker>, SkipReason>,
    /// The reference tool's pose in the same frame (row), when [`ReadOptions::reference`]
    /// names one; `None` otherwise. Always `Some(Ok(_))` when `pose` is `Ok` and a
    /// reference was asked for.
    pub reference: Option<Result<Pose<Reference, Tracker>, SkipReason>>,
}

impl PoseRecord {
    /// The tool's pose in the reference's frame, `inverse(ReferenceToTracker) *
    /// ToolToTracker`, when a reference was read and both poses are usable.
    pub fn relative(&self) -> Option<Result<Pose<Tool, Reference>, SkipReason>> {
        let reference = self.reference.as_ref()?;
        Some(match (&self.pose, reference) {
            (Ok(tool), Ok(reference)) => Ok(reference.inverse() * *tool),
            (Err(s), _) | (_, Err(s)) => Err(s.clone()),
        })
    }
}

/// How to read a recording. All fields optional: by default the format is detected,
/// columns are taken from the header and a single tool is expected.
#[derive(Clone, Debug, Default)]
pub struct ReadOptions {
    /// Force a format instead of detecting it.
    pub format: Option<Format>,
    /// Column names for a table, acting as its header (`x,y,z,qx,qy,qz,qw`); for an
    /// `n x 7` MAT-file variable, the order of its columns.
    pub columns: Option<Vec<String>>,
    /// Which tool to read where a file holds several: PLUS transform name (`Stylus`),
    /// NDI port handle or tool info, Motive rigid body name, table column prefix.
    pub tool: Option<String>,
    /// A second tool read from the same frames as a moving reference; its pose goes to
    /// [`PoseRecord::reference`].
    pub reference: Option<String>,
    /// MAT-files: the variable that holds the poses, where several do.
    pub variable: Option<String>,
    /// The file holds every transform the other way round (`TrackerToTool`, a common
    /// export mistake): each pose, the tool's and the reference's, is inverted as read.
    pub invert: bool,
}

/// What was found when opening a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceInfo {
    /// The format read (detected or forced).
    pub format: Format,
    /// Length unit where the format states or implies one (`"mm"` for PLUS and NDI,
    /// the file's for Motive, `"m"` for ROS); `None` for generic tables.
    pub units: Option<String>,
    /// One line for people: format, layout, tool picked.
    pub description: String,
    /// Whether records carry a time.
    pub has_time: bool,
}

/// A tool that a recording holds, named as [`ReadOptions::tool`] and
/// [`ReadOptions::reference`] select it.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub struct ToolName {
    /// What selects it: a transform name (`Stylus`), a port handle (`Port:1`), a rigid
    /// body, a column-name prefix (`stylus`); empty for a table's unprefixed columns.
    pub name: String,
    /// More about it where the file says (NDI's tool info: part and serial number).
    pub detail: Option<String>,
}

impl ToolName {
    pub(crate) fn new(name: impl Into<String>, detail: Option<String>) -> ToolName {
        ToolName {
            name: name.into(),
            detail: detail.filter(|d| !d.is_empty()),
        }
    }
}

impl fmt::Display for ToolName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.detail, self.name.is_empty()) {
            (Some(d), true) => write!(f, "({d})"),
            (Some(d), false) => write!(f, "{} ({d})", self.name),
            (None, _) => f.write_str(&self.name),
        }
    }
}
