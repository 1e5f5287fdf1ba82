//! ROS `rostopic echo -p` CSV of `geometry_msgs/PoseStamped` (and `PoseWithCovarianceStamped`,
//! `nav_msgs/Odometry`) or `geometry_msgs/TransformStamped`: columns
//! `%time,field.header.seq,field.header.stamp,...,field.pose.position.x,...,
//! field.pose.orientation.w`. Times are integer nanoseconds; lengths are metres
//! (REP 103), so units are `"m"`. Quaternion order comes from the names (x,y,z,w).

use crate::columns::{GroupCols, PoseCols};
use crate::delimited::{cells, Delim, RowLayout, TimeCol};
use crate::format::FormatInfo;
use crate::lines::{trim, FileLines, LinePlan, Span};
use crate::reader::{Confidence, Opened, PoseFormat, Probe, Source};
use crate::record::ToolName;
use crate::tools::{Candidate, NoMatch, Tools};
use crate::{Format, ReadError, ReadOptions};
use std::collections::BTreeMap;

/// The field suffixes of a pose: translation and quaternion, as `rostopic` names them.
const POSE_SUFFIXES: [(&str, &str); 2] = [("position", "orientation"), ("translation", "rotation")];

/// The header line and the poses it names, by field prefix (`field.pose`,
/// `field.transform`).
struct Head {
    header: Vec<String>,
    line: usize,
    data_start: u64,
    groups: BTreeMap<String, GroupCols>,
}

impl Head {
    fn read(src: Source<'_>) -> Result<Head, ReadError> {
        let display = src.file;
        let mut lines = FileLines::open(src.path, display)?;
        let header = loop {
            let Some(line) = lines.next_line()? else {
                return Err(ReadError::Empty {
                    file: display.to_string(),
                    format: Format::of(&Ros),
                });
            };
            if !trim(line).is_empty() {
                break cells(line, Delim::Byte(b','));
            }
        };
        let line = lines.line_no();
        let groups = pose_groups(&header);
        if groups.is_empty() {
            return Err(ReadError::header(
                display,
                Some(line),
                "no pose fields found: expected field...position.x/y/z with field...orientation.x/y/z/w \
                 (PoseStamped) or field...translation.* with field...rotation.* (TransformStamped)",
            ));
        }
        Ok(Head {
            header,
            line,
            data_start: lines.offset(),
            groups,
        })
    }
}

impl Tools for Head {
    fn candidates(&self) -> Vec<Candidate> {
        Candidate::equal(self.groups.keys())
    }

    /// A pose by its field prefix, or a part of it.
    fn find(&self, want: &str) -> Result<usize, NoMatch> {
        self.groups
            .keys()
            .position(|n| n == want || n.contains(want))
            .ok_or(NoMatch::Absent)
    }

    fn line(&self) -> Option<usize> {
        Some(self.line)
    }
}

/// Pose fields grouped by the prefix before `position.`/`translation.`.
fn pose_groups(header: &[String]) -> BTreeMap<String, GroupCols> {
    let find = |name: &str| header.iter().position(|h| h == name);
    let mut groups = BTreeMap::new();
    for (i, h) in header.iter().enumerate() {
        for (tr, rot) in POSE_SUFFIXES {
            let Some(prefix) = h.strip_suffix(&format!(".{tr}.x")) else {
                continue;
            };
            let col = |s: &str| find(&format!("{prefix}.{s}"));
            let (Some(y), Some(z)) = (col(&format!("{tr}.y")), col(&format!("{tr}.z"))) else {
                continue;
            };
            let q: Vec<Option<usize>> = ["w", "x", "y", "z"]
                .iter()
                .map(|a| col(&format!("{rot}.{a}")))
                .collect();
            if let [Some(w), Some(qx), Some(qy), Some(qz)] = q[..] {
                groups.insert(
                    prefix.to_string(),
                    GroupCols {
                        pose: PoseCols::Quat {
                            t: [i, y, z],
                            q: [w, qx, qy, qz],
                        },
                        status: None,
                    },
                );
            }
        }
    }
    groups
}

/// ROS `rostopic echo -p` CSV files.
pub(crate) struct Ros;

impl FormatInfo for Ros {
    fn name(&self) -> &'static str {
        "ros"
    }

    fn aliases(&self) -> &'static [&'static str] {
        &["rostopic"]
    }

    fn description(&self) -> &'static str {
        "ROS `rostopic echo -p` CSV of PoseStamped or TransformStamped (metres)"
    }
}

impl PoseFormat for Ros {
    fn detect(&self, probe: &Probe<'_>) -> Option<Confidence> {
        (probe.starts_with(b"%time") || probe.contains(b"field.header."))
            .then_some(Confidence::Content)
    }

    fn tools(&self, src: Source<'_>, _opts: &ReadOptions) -> Result<Vec<ToolName>, ReadError> {
        Ok(Head::read(src)?.names())
    }

    /// Reads the header line and chooses the pose.
    fn open(&self, src: Source<'_>, opts: &ReadOptions) -> Result<Opened, ReadError> {
        let head = Head::read(src)?;
        let choice = head.choose(src.file, opts)?;
        let names: Vec<&String> = head.groups.keys().collect();
        let tool = names[choice.tool].clone();
        let span = Span {
            start: head.data_start,
            end: None,
            first_line: head.line + 1,
        };
        let header = head.header;
        let find = |name: &str| header.iter().position(|h| h == name);
        let cols = head.groups[&tool].clone();
        // Message time (header stamp) first, the recording time `%time` when it is zero.
        let stamp = header.iter().position(|h| h.ends_with("header.stamp"));
        let rec_time = find("%time").or_else(|| find("time"));
        let time = match (stamp, rec_time) {
            (Some(s), fb) => Some(TimeCol {
                index: s,
                fallback: fb,
                scale: 1e-9,
            }),
            (None, Some(t)) => Some(TimeCol {
                index: t,
                fallback: None,
                scale: 1e-9,
            }),
            (None, None) => None,
        };
        let has_time = time.is_some();
        let layout = RowLayout::new(
            Delim::Byte(b','),
            cols,
            None,
            time,
            header,
            String::new(),
            String::new(),
        );
        Ok(Opened {
            plan: LinePlan::boxed(span, layout),
            units: Some("m".into()),
            description: format!("rostopic echo -p CSV, {tool} (metres)"),
            has_time,
        })
    }
}
