//! JSON Lines: one object per line, `{"t": [x,y,z], "q": [w,x,y,z]}` or
//! `{"matrix": [16 numbers, row-major]}`, with optional `"time"` (seconds) and
//! `"status"`/`"valid"` (a string or boolean; not OK/valid/1/true is skipped).

use crate::error::Problem;
use crate::format::FormatInfo;
use crate::lines::{trim, FileLines, LinePlan, Row, RowParser, Span};
use crate::reader::{Confidence, Opened, PoseFormat, Probe, Source};
use crate::{ReadError, ReadOptions};
use pivotcal_core::Pose;
use pivotcal_core::SkipReason;
use serde::Deserialize;

/// The row parser: every line is an object of the same shape.
#[derive(Clone)]
struct JsonlLayout;

#[derive(Deserialize)]
struct Line {
    t: Option<[f64; 3]>,
    q: Option<[f64; 4]>,
    matrix: Option<Vec<f64>>,
    time: Option<f64>,
    status: Option<serde_json::Value>,
    valid: Option<serde_json::Value>,
}

fn ok_value(v: &serde_json::Value) -> bool {
    match v {
        serde_json::Value::Bool(b) => *b,
        serde_json::Value::Number(n) => n.as_f64() == Some(1.0),
        serde_json::Value::String(s) => crate::delimited::status_ok(s.as_bytes()),
        _ => false,
    }
}

impl RowParser for JsonlLayout {
    fn parse(&mut self, line: &[u8]) -> Row {
        let t = trim(line);
        if t.is_empty() || t[0] == b'#' {
            return Row::Ignore;
        }
        let rec: Line = match serde_json::from_slice(t) {
            Ok(r) => r,
            Err(e) => {
                return Row::Error(Problem::syntax(format!(
                    "not a pose object ({e}); expected {{\"t\": [x,y,z], \"q\": [w,x,y,z]}} or {{\"matrix\": [16 numbers]}}, optional \"time\""
                )))
            }
        };
        if let Some(s) = rec.status.as_ref().or(rec.valid.as_ref()) {
            if !ok_value(s) {
                return Row::Pose {
                    time: rec.time,
                    pose: Err(SkipReason::Status {
                        tool: None,
                        status: s.to_string(),
                    }),
                    reference: None,
                };
            }
        }
        let pose = match (rec.t, rec.q, &rec.matrix) {
            (Some(t), Some(q), None) => Pose::from_quaternion(t, q),
            (None, None, Some(m)) if m.len() == 16 => Pose::from_row_major_4x4(m),
            (None, None, Some(m)) if m.len() == 12 => Pose::from_row_major_3x4(m),
            (None, None, Some(m)) => {
                return Row::Error(Problem::syntax(format!(
                    "\"matrix\" has {} numbers; expected 16 (4x4, row-major) or 12 (3x4)",
                    m.len()
                )))
            }
            (Some(_), None, None) => {
                return Row::Error(Problem::syntax(
                    "\"t\" without \"q\" (the quaternion, [w,x,y,z])",
                ))
            }
            (None, Some(_), None) => {
                return Row::Error(Problem::syntax(
                    "\"q\" without \"t\" (the translation, [x,y,z])",
                ))
            }
            (None, None, None) => {
                return Row::Error(Problem::syntax(
                    "no pose: expected \"t\" and \"q\", or \"matrix\"",
                ))
            }
            _ => {
                return Row::Error(Problem::syntax(
                    "both \"matrix\" and \"t\"/\"q\" given; give one",
                ))
            }
        };
        match pose {
            Ok(p) => Row::Pose {
                time: rec.time,
                pose: Ok(p),
                reference: None,
            },
            Err(error) => Row::Error(Problem::InvalidPose {
                subject: None,
                error,
            }),
        }
    }
}

/// JSON Lines files.
pub(crate) struct Jsonl;

impl FormatInfo for Jsonl {
    fn name(&self) -> &'static str {
        "jsonl"
    }

    fn aliases(&self) -> &'static [&'static str] {
        &["json", "ndjson"]
    }

    fn description(&self) -> &'static str {
        "JSON Lines, one pose object per line ({\"t\": [x,y,z], \"q\": [w,x,y,z]} or {\"matrix\": [...]})"
    }
}

impl PoseFormat for Jsonl {
    fn detect(&self, probe: &Probe<'_>) -> Option<Confidence> {
        if probe.starts_with(b"{") {
            Some(Confidence::Content)
        } else if probe.has_extension(&[".jsonl", ".ndjson"]) {
            Some(Confidence::Extension)
        } else {
            None
        }
    }

    /// Checks the first object for a time field (for `SourceInfo::has_time`).
    fn open(&self, src: Source<'_>, _opts: &ReadOptions) -> Result<Opened, ReadError> {
        let mut lines = FileLines::open(src.path, src.file)?;
        let mut has_time = false;
        while let Some(line) = lines.next_line()? {
            let t = trim(line);
            if t.is_empty() || t[0] == b'#' {
                continue;
            }
            if let Ok(serde_json::Value::Object(m)) = serde_json::from_slice::<serde_json::Value>(t)
            {
                has_time = m.get("time").is_some_and(|v| v.is_number());
            }
            break;
        }
        let span = Span {
            start: 0,
            end: None,
            first_line: 1,
        };
        Ok(Opened {
            plan: LinePlan::boxed(span, JsonlLayout),
            units: None,
            description: "JSON Lines".into(),
            has_time,
        })
    }
}
