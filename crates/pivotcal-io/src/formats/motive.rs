//! OptiTrack Motive CSV export (format versions 1.2x):
//!
//! ```text
//! Format Version,1.23,Take Name,...,Rotation Type,Quaternion,Length Units,Millimeters,...
//! (blank)
//! ,Type,Rigid Body,Rigid Body,...,Rigid Body Marker,...,Marker,...
//! ,Name,Stylus,Stylus,...
//! ,ID,1,1,...
//! ,Parent,...                      (newer exports only)
//! ,,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Mean Marker Error,...
//! Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,,...
//! ```
//!
//! Older exports (Motive 1.21 and before) have the same rows without their labels
//! (`,,Rigid Body,...`, `,,Stylus,...`, `,,1,...`), and per rigid body `Error Per Marker`
//! and `Marker Quality` columns whose axis cell is empty:
//!
//! ```text
//! Format Version,1.21,Take Name,...,Rotation Type,Quaternion,Length Units,Meters,...
//! ,,Rigid Body,Rigid Body,...
//! ,,Stylus,Stylus,...
//! ,,1,1,...
//! ,,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Error Per Marker,Marker Quality,...
//! Frame,Time,X,Y,Z,W,X,Y,Z,,,...
//! ```
//!
//! Rigid-body rotation is a quaternion X,Y,Z,W (named per column, so the order is read,
//! not assumed); occluded frames have empty cells and are skipped. The length unit comes
//! from `Length Units` and is reported, never rescaled.

use crate::columns::{GroupCols, PoseCols};
use crate::delimited::{cells, Delim, RowLayout, TimeCol};
use crate::format::FormatInfo;
use crate::lines::{trim, FileLines, LinePlan, Span};
use crate::reader::{Confidence, Opened, PoseFormat, Probe, Source};
use crate::record::ToolName;
use crate::tools::{Candidate, NoMatch, Tools};
use crate::{ReadError, ReadOptions};
use std::collections::BTreeMap;

/// Header rows are few; a file without the `Frame,Time` row within this many lines is
/// not a Motive export (or its header is cut off).
const MAX_HEADER_LINES: usize = 64;

fn unit_symbol(u: &str) -> String {
    match u.trim().to_ascii_lowercase().as_str() {
        "millimeters" | "millimetres" | "mm" => "mm".into(),
        "centimeters" | "centimetres" | "cm" => "cm".into(),
        "meters" | "metres" | "m" => "m".into(),
        other => other.into(),
    }
}

#[derive(Default)]
struct Body {
    rot: [Option<usize>; 4], // w, x, y, z
    pos: [Option<usize>; 3],
}

/// The header rows of an export, up to the `Frame,Time,X,Y,Z,...` row.
struct Head {
    /// `Format Version`, `Rotation Type`, `Length Units`, ...
    meta: BTreeMap<String, String>,
    /// The axis row: `Frame,Time (Seconds),X,Y,Z,W,...`.
    axes: Vec<String>,
    /// The row above it: `,,Rotation,...,Position,...`.
    components: Vec<String>,
    /// The `Name` row.
    names: Vec<String>,
    /// The number of the axis row, and the offset after it (where the data starts).
    line: usize,
    data_start: u64,
    /// Rigid bodies with all seven pose columns, by name.
    bodies: BTreeMap<String, GroupCols>,
}

impl Head {
    fn read(src: Source<'_>) -> Result<Head, ReadError> {
        let display = src.file;
        let mut lines = FileLines::open(src.path, display)?;
        let mut meta: BTreeMap<String, String> = BTreeMap::new();
        let mut labelled: BTreeMap<String, Vec<String>> = BTreeMap::new();
        let mut components: Vec<String> = Vec::new();
        let mut unlabelled: Vec<Vec<String>> = Vec::new();
        let axes = loop {
            let first = lines.line_no() == 0;
            let Some(line) = lines.next_line()? else {
                return Err(ReadError::header(
                    display,
                    None,
                    "the header is cut off: no \"Frame,Time (Seconds),X,Y,Z,...\" row was found",
                ));
            };
            if trim(line).is_empty() {
                continue;
            }
            let row = cells(line, Delim::Byte(b','));
            let no = lines.line_no();
            if first || (meta.is_empty() && row.first().is_some_and(|c| c == "Format Version")) {
                for kv in row.chunks(2) {
                    if let [k, v] = kv {
                        meta.insert(k.trim().to_string(), v.trim().to_string());
                    }
                }
                // Keys found wherever they stand, should a cell be missing before them.
                for w in row.windows(2) {
                    if META_KEYS
                        .iter()
                        .any(|k| w[0].trim().eq_ignore_ascii_case(k))
                    {
                        meta.insert(w[0].trim().to_string(), w[1].trim().to_string());
                    }
                }
            } else if row.first().is_some_and(|c| c.eq_ignore_ascii_case("frame")) {
                break row;
            } else if row.first().is_some_and(|c| c.is_empty())
                && row.get(1).is_some_and(|c| !c.is_empty())
            {
                labelled.insert(row[1].to_ascii_lowercase(), row.clone());
            } else {
                // Rows of the older layout, or the `,,Rotation,...,Position,...` row just
                // above the axis row.
                unlabelled.push(row.clone());
                components = row;
            }
            if no >= MAX_HEADER_LINES {
                return Err(ReadError::header(
                    display,
                    Some(no),
                    "no \"Frame,Time (Seconds),X,Y,Z,...\" row in the first lines: is this a Motive CSV export?",
                ));
            }
        };
        let line = lines.line_no();
        if let Some(rt) = meta.get("Rotation Type") {
            if !rt.eq_ignore_ascii_case("quaternion") {
                return Err(ReadError::header(
                    display,
                    Some(1),
                    format!("Rotation Type is \"{rt}\" (Euler angles); export the take again with Rotation Type = Quaternion"),
                ));
            }
        }
        if !labelled.contains_key("type") {
            older_layout(&mut labelled, &unlabelled);
        }
        let mut row = |label: &str| {
            labelled.remove(&label.to_ascii_lowercase()).ok_or_else(|| {
                let problem = format!("the header has no \"{label}\" row (,{label},...)");
                ReadError::header(display, Some(line), problem)
            })
        };
        let types = row("Type")?;
        let names = row("Name")?;
        let bodies = bodies(&axes, &types, &names, &components);
        if bodies.is_empty() {
            return Err(ReadError::header(
                display,
                Some(line),
                "no rigid body with Rotation X,Y,Z,W and Position X,Y,Z columns in this export",
            ));
        }
        Ok(Head {
            meta,
            axes,
            components,
            names,
            line,
            data_start: lines.offset(),
            bodies,
        })
    }

    /// Column names for messages: `Stylus Rotation Y`.
    fn column_names(&self) -> Vec<String> {
        self.axes
            .iter()
            .enumerate()
            .map(|(i, a)| match self.names.get(i) {
                Some(n) if !n.is_empty() && i >= 2 => format!(
                    "{n} {} {a}",
                    self.components.get(i).map(String::as_str).unwrap_or("")
                ),
                _ => a.clone(),
            })
            .collect()
    }
}

impl Tools for Head {
    fn candidates(&self) -> Vec<Candidate> {
        Candidate::equal(self.bodies.keys())
    }

    /// A rigid body by name, any case.
    fn find(&self, want: &str) -> Result<usize, NoMatch> {
        self.bodies
            .keys()
            .position(|n| n.eq_ignore_ascii_case(want))
            .ok_or(NoMatch::Absent)
    }

    fn line(&self) -> Option<usize> {
        Some(self.line)
    }
}

/// Keys of the first row looked for in any position.
const META_KEYS: [&str; 3] = ["Format Version", "Rotation Type", "Length Units"];

/// The label rows of older exports (Motive 1.21 and before), which carry no
/// `Type`/`Name`/`ID` words: `,,Rigid Body,...`, `,,Stylus,...`, `,,1,...`, then the
/// `,,Rotation,...,Position,...,Error Per Marker,...` row. The type row is the first
/// whose cells name rigid bodies or markers, the name row the one after it; they are
/// filed under the words of the newer layout.
fn older_layout(labelled: &mut BTreeMap<String, Vec<String>>, rows: &[Vec<String>]) {
    let is_type = |c: &String| {
        let c = c.to_ascii_lowercase();
        c == "rigid body" || c == "rigid body marker" || c == "marker" || c == "bone"
    };
    let Some(t) = rows
        .iter()
        .position(|r| r.iter().skip(2).any(is_type) && r.iter().take(2).all(String::is_empty))
    else {
        return;
    };
    labelled.insert("type".into(), rows[t].clone());
    // The last row is the components row, never the names.
    if t + 2 < rows.len() {
        labelled.insert("name".into(), rows[t + 1].clone());
    }
}

/// The rigid bodies whose seven pose columns are all present, by name.
fn bodies(
    axes: &[String],
    types: &[String],
    names: &[String],
    components: &[String],
) -> BTreeMap<String, GroupCols> {
    let mut bodies: BTreeMap<String, Body> = BTreeMap::new();
    for (i, axis) in axes.iter().enumerate().skip(2) {
        let ty = types.get(i).map(String::as_str).unwrap_or("");
        if !ty.eq_ignore_ascii_case("rigid body") {
            continue;
        }
        let Some(name) = names.get(i).filter(|n| !n.is_empty()) else {
            continue;
        };
        let comp = components
            .get(i)
            .map(|c| c.to_ascii_lowercase())
            .unwrap_or_default();
        let body = bodies.entry(name.clone()).or_default();
        let a = axis.to_ascii_lowercase();
        match (comp.as_str(), a.as_str()) {
            ("rotation", "w") => body.rot[0] = Some(i),
            ("rotation", "x") => body.rot[1] = Some(i),
            ("rotation", "y") => body.rot[2] = Some(i),
            ("rotation", "z") => body.rot[3] = Some(i),
            ("position", "x") => body.pos[0] = Some(i),
            ("position", "y") => body.pos[1] = Some(i),
            ("position", "z") => body.pos[2] = Some(i),
            _ => {}
        }
    }
    bodies
        .into_iter()
        .filter_map(|(n, b)| match (b.rot, b.pos) {
            ([Some(w), Some(x), Some(y), Some(z)], [Some(px), Some(py), Some(pz)]) => Some((
                n,
                GroupCols {
                    pose: PoseCols::Quat {
                        t: [px, py, pz],
                        q: [w, x, y, z],
                    },
                    status: None,
                },
            )),
            _ => None,
        })
        .collect()
}

/// OptiTrack Motive CSV exports.
pub(crate) struct Motive;

impl FormatInfo for Motive {
    fn name(&self) -> &'static str {
        "motive"
    }

    fn aliases(&self) -> &'static [&'static str] {
        &["optitrack"]
    }

    fn description(&self) -> &'static str {
        "OptiTrack Motive CSV export (rigid bodies, quaternion rotation)"
    }

    fn reads_reference(&self) -> bool {
        true
    }
}

impl PoseFormat for Motive {
    fn detect(&self, probe: &Probe<'_>) -> Option<Confidence> {
        probe
            .starts_with(b"Format Version")
            .then_some(Confidence::Content)
    }

    fn tools(&self, src: Source<'_>, _opts: &ReadOptions) -> Result<Vec<ToolName>, ReadError> {
        Ok(Head::read(src)?.names())
    }

    /// Reads the header rows, chooses the rigid body (and reference), and lays out the
    /// row reader.
    fn open(&self, src: Source<'_>, opts: &ReadOptions) -> Result<Opened, ReadError> {
        let head = Head::read(src)?;
        let choice = head.choose(src.file, opts)?;
        let names: Vec<&String> = head.bodies.keys().collect();
        let tool = names[choice.tool].clone();
        let reference = choice.reference.map(|r| names[r].clone());
        let time = head
            .axes
            .get(1)
            .filter(|c| c.to_ascii_lowercase().starts_with("time"))
            .map(|_| TimeCol {
                index: 1,
                fallback: None,
                scale: 1.0,
            });
        let has_time = time.is_some();
        let mut description = format!("OptiTrack Motive CSV, rigid body \"{tool}\"");
        if let Some(v) = head.meta.get("Format Version") {
            description.push_str(&format!(", format version {v}"));
        }
        let labels = match &reference {
            Some(r) => (tool.clone(), r.clone()),
            None => (String::new(), String::new()),
        };
        let layout = RowLayout::new(
            Delim::Byte(b','),
            head.bodies[&tool].clone(),
            reference.as_ref().map(|r| head.bodies[r].clone()),
            time,
            head.column_names(),
            labels.0,
            labels.1,
        );
        let span = Span {
            start: head.data_start,
            end: None,
            first_line: head.line + 1,
        };
        Ok(Opened {
            plan: LinePlan::boxed(span, layout),
            units: head.meta.get("Length Units").map(|u| unit_symbol(u)),
            description,
            has_time,
        })
    }
}
