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
//! Rigid-body rotation is a quaternion X,Y,Z,W (named per column, so the order is read,
//! not assumed); occluded frames have empty cells and are skipped. The length unit comes
//! from `Length Units` and is reported, never rescaled.

use crate::columns::{GroupCols, PoseCols};
use crate::lines::{trim, LineReader, Span};
use crate::table::{cells, Delim, Opened, RowLayout, TimeCol};
use crate::{ReadError, ReadOptions};
use std::collections::BTreeMap;
use std::path::Path;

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

pub(crate) fn open(
    path: &Path,
    display: &str,
    opts: &ReadOptions,
) -> Result<(Opened, Option<String>), ReadError> {
    let err = |line: Option<usize>, m: String| ReadError {
        file: display.to_string(),
        line,
        message: m,
    };
    let io_err = |e: std::io::Error| err(None, format!("cannot read: {e}"));
    let mut reader = LineReader::open(path, 0, None, 1).map_err(io_err)?;
    let mut meta: BTreeMap<String, String> = BTreeMap::new();
    let mut labelled: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut previous: Vec<String> = Vec::new();
    let axis_row = loop {
        let first = reader.line_no() == 0;
        let Some(line) = reader.next_line().map_err(io_err)? else {
            return Err(err(
                None,
                "the header is cut off: no \"Frame,Time (Seconds),X,Y,Z,...\" row was found".into(),
            ));
        };
        if trim(line).is_empty() {
            continue;
        }
        let row = cells(line, Delim::Byte(b','));
        let no = reader.line_no();
        if first || (meta.is_empty() && row.first().is_some_and(|c| c == "Format Version")) {
            for kv in row.chunks(2) {
                if let [k, v] = kv {
                    meta.insert(k.trim().to_string(), v.trim().to_string());
                }
            }
        } else if row.first().is_some_and(|c| c.eq_ignore_ascii_case("frame")) {
            break row;
        } else if row.first().is_some_and(|c| c.is_empty())
            && row.get(1).is_some_and(|c| !c.is_empty())
        {
            labelled.insert(row[1].to_ascii_lowercase(), row.clone());
        } else {
            // The `,,Rotation,...,Position,...` row just above the axis row.
            previous = row;
        }
        if no >= MAX_HEADER_LINES {
            return Err(err(
                Some(no),
                "no \"Frame,Time (Seconds),X,Y,Z,...\" row in the first lines: is this a Motive CSV export?".into(),
            ));
        }
    };
    let header_line = reader.line_no();
    if let Some(rt) = meta.get("Rotation Type") {
        if !rt.eq_ignore_ascii_case("quaternion") {
            return Err(err(
                Some(1),
                format!("Rotation Type is \"{rt}\" (Euler angles); export the take again with Rotation Type = Quaternion"),
            ));
        }
    }
    let units = meta.get("Length Units").map(|u| unit_symbol(u));
    let types = labelled.get("type").ok_or_else(|| {
        err(
            Some(header_line),
            "the header has no \"Type\" row (,Type,Rigid Body,...)".into(),
        )
    })?;
    let names = labelled.get("name").ok_or_else(|| {
        err(
            Some(header_line),
            "the header has no \"Name\" row (,Name,...)".into(),
        )
    })?;
    let components = &previous;
    let mut bodies: BTreeMap<String, Body> = BTreeMap::new();
    for (i, axis) in axis_row.iter().enumerate().skip(2) {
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
    let complete: BTreeMap<&String, GroupCols> = bodies
        .iter()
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
        .collect();
    let list = || {
        complete
            .keys()
            .map(|s| format!("\"{s}\""))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if complete.is_empty() {
        return Err(err(
            Some(header_line),
            "no rigid body with Rotation X,Y,Z,W and Position X,Y,Z columns in this export".into(),
        ));
    }
    let find = |want: &str, what: &str| -> Result<String, ReadError> {
        complete
            .keys()
            .find(|n| n.eq_ignore_ascii_case(want))
            .map(|n| (*n).clone())
            .ok_or_else(|| {
                err(
                    Some(header_line),
                    format!(
                        "no {what} \"{want}\" in this file; rigid bodies present: {}",
                        list()
                    ),
                )
            })
    };
    let reference = opts
        .reference
        .as_deref()
        .map(|r| find(r, "rigid body"))
        .transpose()?;
    let tool = match &opts.tool {
        Some(t) => find(t, "rigid body")?,
        None => {
            let rest: Vec<&&String> = complete
                .keys()
                .filter(|n| Some(**n) != reference.as_ref())
                .collect();
            match rest.as_slice() {
                [one] => (**one).clone(),
                [] => {
                    return Err(err(
                        Some(header_line),
                        "no rigid body besides the reference".into(),
                    ))
                }
                _ => {
                    return Err(err(
                        Some(header_line),
                        format!(
                            "the file has several rigid bodies: {}; pick one with --tool NAME",
                            list()
                        ),
                    ))
                }
            }
        }
    };
    if reference.as_ref() == Some(&tool) {
        return Err(err(
            Some(header_line),
            format!("the tool and the reference are the same rigid body \"{tool}\""),
        ));
    }
    let time = axis_row
        .get(1)
        .filter(|c| c.to_ascii_lowercase().starts_with("time"))
        .map(|_| TimeCol {
            index: 1,
            fallback: None,
            scale: 1.0,
        });
    let has_time = time.is_some();
    let names: Vec<String> = axis_row
        .iter()
        .enumerate()
        .map(|(i, a)| match names.get(i) {
            Some(n) if !n.is_empty() && i >= 2 => format!(
                "{n} {} {a}",
                components.get(i).map(String::as_str).unwrap_or("")
            ),
            _ => a.clone(),
        })
        .collect();
    let mut description = format!("OptiTrack Motive CSV, rigid body \"{tool}\"");
    if let Some(v) = meta.get("Format Version") {
        description.push_str(&format!(", format version {v}"));
    }
    let layout = RowLayout::new(
        Delim::Byte(b','),
        complete[&tool].clone(),
        reference.as_ref().map(|r| complete[r].clone()),
        time,
        names,
        if reference.is_some() {
            tool.clone()
        } else {
            String::new()
        },
        reference.clone().unwrap_or_default(),
    );
    Ok((
        Opened {
            layout,
            span: Span {
                start: reader.offset(),
                end: None,
                first_line: header_line + 1,
            },
            has_time,
            description,
        },
        units,
    ))
}
