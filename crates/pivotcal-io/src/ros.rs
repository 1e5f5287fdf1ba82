//! ROS `rostopic echo -p` CSV of `geometry_msgs/PoseStamped` (and `PoseWithCovarianceStamped`,
//! `nav_msgs/Odometry`) or `geometry_msgs/TransformStamped`: columns
//! `%time,field.header.seq,field.header.stamp,...,field.pose.position.x,...,
//! field.pose.orientation.w`. Times are integer nanoseconds; lengths are metres
//! (REP 103), so units are `"m"`. Quaternion order comes from the names (x,y,z,w).

use crate::columns::{GroupCols, PoseCols};
use crate::lines::Span;
use crate::lines::{trim, LineReader};
use crate::table::{cells, Delim, Opened, RowLayout, TimeCol};
use crate::{ReadError, ReadOptions};
use std::collections::BTreeMap;
use std::path::Path;

/// The field suffixes of a pose: translation and quaternion, as `rostopic` names them.
const POSE_SUFFIXES: [(&str, &str); 2] = [("position", "orientation"), ("translation", "rotation")];

pub(crate) fn open(path: &Path, display: &str, opts: &ReadOptions) -> Result<Opened, ReadError> {
    let err = |line: Option<usize>, m: String| ReadError {
        file: display.to_string(),
        line,
        message: m,
    };
    let io_err = |e: std::io::Error| err(None, format!("cannot read: {e}"));
    let mut reader = LineReader::open(path, 0, None, 1).map_err(io_err)?;
    let header = loop {
        let Some(line) = reader.next_line().map_err(io_err)? else {
            return Err(err(
                None,
                "the file is empty: expected a rostopic header line (%time,field...)".into(),
            ));
        };
        if !trim(line).is_empty() {
            break cells(line, Delim::Byte(b','));
        }
    };
    let header_line = reader.line_no();
    let span = Span {
        start: reader.offset(),
        end: None,
        first_line: header_line + 1,
    };
    let find = |name: &str| header.iter().position(|h| h == name);
    // Group pose fields by the prefix before `position.`/`translation.`.
    let mut groups: BTreeMap<String, GroupCols> = BTreeMap::new();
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
    let names: Vec<&String> = groups.keys().collect();
    let tool = match (&opts.tool, groups.len()) {
        (_, 0) => {
            return Err(err(
                Some(header_line),
                "no pose fields found: expected field...position.x/y/z with field...orientation.x/y/z/w \
                 (PoseStamped) or field...translation.* with field...rotation.* (TransformStamped)"
                    .into(),
            ))
        }
        (None, 1) => names[0].clone(),
        (Some(t), _) => match names.iter().find(|n| n.as_str() == t || n.contains(t.as_str())) {
            Some(n) => (*n).clone(),
            None => {
                return Err(err(
                    Some(header_line),
                    format!("no pose \"{t}\" in this file; poses present: {}", names.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")),
                ))
            }
        },
        (None, _) => {
            return Err(err(
                Some(header_line),
                format!("several poses per row: {}; pick one with --tool", names.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")),
            ))
        }
    };
    let cols = groups[&tool].clone();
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
        layout,
        span,
        has_time,
        description: format!("rostopic echo -p CSV, {tool} (metres)"),
    })
}
