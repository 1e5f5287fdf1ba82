//! Why a pose that was read (from a file or a live stream) is not used.
//!
//! Skipped poses are counted, not errors: a tracker that loses sight of a tool for a
//! moment writes a row or sends a message all the same. The reasons are typed so that
//! callers can count and tell them apart without reading the words; the words are the
//! [`Display`](std::fmt::Display) form, which names no per-pose numbers, so that equal
//! reasons count together.

use serde::Serialize;
use std::fmt;

/// Why one pose that was read is not used.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[non_exhaustive]
pub enum SkipReason {
    /// The tracker flagged the pose as not valid; `status` is its word for it as written
    /// (empty when the status cell was empty).
    Status {
        /// The tool the status belongs to, where the source names tools.
        tool: Option<String>,
        /// The status word, e.g. `INVALID`, `MISSING`, `0x0011`.
        status: String,
    },
    /// The tool is not present in this row or frame.
    Missing {
        /// The tool, where the source names tools.
        tool: Option<String>,
    },
    /// Every pose cell of the tool is empty (how some exports write an occluded tool).
    Empty {
        /// The tool, where the source names tools.
        tool: Option<String>,
    },
    /// The message carries a position without an orientation.
    NoOrientation {
        /// The tool (device or element name).
        tool: Option<String>,
    },
    /// The numbers do not form a valid pose (not a rotation, not finite).
    InvalidPose {
        /// The tool (device or element name).
        tool: Option<String>,
        /// What is wrong, without numbers ([`crate::PoseError::summary`]).
        problem: &'static str,
    },
    /// No usable pose of the reference to pair this pose with.
    NoReference {
        /// The reference, where named.
        reference: Option<String>,
    },
    /// The latest reference pose is further from this pose in time than the pairing
    /// limit allows.
    StaleReference {
        /// The reference.
        reference: String,
    },
    /// An exact repeat of the previous pose (trackers resend their last frame).
    Duplicate,
    /// The recording's last line (or frame, or file) was cut short: it ends without
    /// its end of line and does not read, as when the recorder is killed mid-write or
    /// the disk fills. `line` is its line (or frame, or file) number.
    CutShort {
        /// The 1-based line of the file (frame, file of a directory).
        line: usize,
    },
}

impl SkipReason {
    /// The same reason with the tool named (for a reader that learns the name late).
    pub fn for_tool(self, name: &str) -> Self {
        let t = Some(name.to_string());
        match self {
            SkipReason::Status { status, .. } => SkipReason::Status { tool: t, status },
            SkipReason::Missing { .. } => SkipReason::Missing { tool: t },
            SkipReason::Empty { .. } => SkipReason::Empty { tool: t },
            SkipReason::NoOrientation { .. } => SkipReason::NoOrientation { tool: t },
            SkipReason::InvalidPose { problem, .. } => SkipReason::InvalidPose { tool: t, problem },
            other => other,
        }
    }
}

fn prefix(f: &mut fmt::Formatter<'_>, tool: &Option<String>) -> fmt::Result {
    match tool {
        Some(t) if !t.is_empty() => write!(f, "{t}: "),
        _ => Ok(()),
    }
}

impl fmt::Display for SkipReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SkipReason::Status { tool, status } => {
                prefix(f, tool)?;
                if status.is_empty() {
                    f.write_str("empty status")
                } else {
                    write!(f, "status \"{status}\"")
                }
            }
            SkipReason::Missing { tool } => {
                prefix(f, tool)?;
                f.write_str("tool missing")
            }
            SkipReason::Empty { tool } => {
                prefix(f, tool)?;
                f.write_str("occluded (empty cells)")
            }
            SkipReason::NoOrientation { tool } => {
                prefix(f, tool)?;
                f.write_str("position without orientation")
            }
            SkipReason::InvalidPose { tool, problem } => {
                prefix(f, tool)?;
                write!(f, "not a valid pose ({problem})")
            }
            SkipReason::NoReference { reference: Some(r) } => write!(f, "no {r:?} pose"),
            SkipReason::NoReference { reference: None } => f.write_str("no reference pose"),
            SkipReason::StaleReference { reference } => {
                write!(f, "no {reference:?} pose within the time limit")
            }
            SkipReason::Duplicate => f.write_str("duplicate of the previous pose"),
            SkipReason::CutShort { .. } => {
                f.write_str("last line cut short (the recording stopped mid-write)")
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::SkipReason;

    #[test]
    fn words_name_the_tool_and_no_numbers() {
        let s = SkipReason::Status {
            tool: Some("Stylus".into()),
            status: "INVALID".into(),
        };
        assert_eq!(s.to_string(), "Stylus: status \"INVALID\"");
        let e = SkipReason::Status {
            tool: None,
            status: String::new(),
        };
        assert_eq!(e.to_string(), "empty status");
        assert_eq!(
            SkipReason::StaleReference {
                reference: "Ref".into()
            }
            .to_string(),
            "no \"Ref\" pose within the time limit"
        );
    }
}
