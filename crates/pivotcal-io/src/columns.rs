//! Column names: the aliases that real files use for positions, quaternions, matrix
//! elements, time and status, and the grouping of prefixed names (`stylus_x`,
//! `ref_qw`) into tools.
//!
//! Quaternion order is always taken from names, never from position.

use crate::record::ToolName;
use crate::tools::{Candidate, NoMatch, Tools};
use crate::{ReadError, ReadOptions};
use std::collections::BTreeMap;

/// What a column holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Role {
    X,
    Y,
    Z,
    Qw,
    Qx,
    Qy,
    Qz,
    /// Row-major matrix element `m{r}{c}`.
    M(u8, u8),
    Time,
    Status,
}

impl Role {
    pub(crate) fn name(self) -> String {
        match self {
            Role::X => "x".into(),
            Role::Y => "y".into(),
            Role::Z => "z".into(),
            Role::Qw => "qw".into(),
            Role::Qx => "qx".into(),
            Role::Qy => "qy".into(),
            Role::Qz => "qz".into(),
            Role::M(r, c) => format!("m{r}{c}"),
            Role::Time => "time".into(),
            Role::Status => "status".into(),
        }
    }
}

/// Lower-case ASCII letters and digits only: `Pos_X` -> `posx`, `position.x` -> `positionx`.
fn squash(s: &str) -> String {
    s.chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .map(|c| c.to_ascii_lowercase())
        .collect()
}

/// The role of a squashed name without prefix.
fn alias(n: &str) -> Option<Role> {
    let role =
        match n {
            "x" | "tx" | "px" | "posx" | "positionx" | "translationx" | "transx" | "locx"
            | "locationx" => Role::X,
            "y" | "ty" | "py" | "posy" | "positiony" | "translationy" | "transy" | "locy"
            | "locationy" => Role::Y,
            "z" | "tz" | "pz" | "posz" | "positionz" | "translationz" | "transz" | "locz"
            | "locationz" => Role::Z,
            "qw" | "q0" | "qs" | "quatw" | "quaternionw" | "orientationw" | "rotationw"
            | "rotw" | "qr" => Role::Qw,
            "qx" | "q1" | "quatx" | "quaternionx" | "orientationx" | "rotationx" | "rotx"
            | "qi" => Role::Qx,
            "qy" | "q2" | "quaty" | "quaterniony" | "orientationy" | "rotationy" | "roty"
            | "qj" => Role::Qy,
            "qz" | "q3" | "quatz" | "quaternionz" | "orientationz" | "rotationz" | "rotz"
            | "qk" => Role::Qz,
            "time" | "t" | "timestamp" | "times" | "timesec" | "timesecs" | "timeseconds"
            | "stamp" | "timestamps" => Role::Time,
            "status" | "valid" | "isvalid" | "validity" | "state" | "transformstatus"
            | "tracked" => Role::Status,
            _ => {
                let b = n.as_bytes();
                if b.len() == 3
                    && b[0] == b'm'
                    && (b'0'..=b'3').contains(&b[1])
                    && (b'0'..=b'3').contains(&b[2])
                {
                    Role::M(b[1] - b'0', b[2] - b'0')
                } else {
                    return None;
                }
            }
        };
    Some(role)
}

/// Drops a unit suffix: `x (mm)`, `Time (Seconds)`, `x[mm]`.
fn strip_unit(s: &str) -> &str {
    let s = s.trim();
    for open in ['(', '['] {
        if let Some(i) = s.find(open) {
            if i > 0 {
                return s[..i].trim();
            }
        }
    }
    s
}

/// A unit named in a column name.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Unit {
    /// A length, by its symbol (`mm`, `cm`, `m`, `um`, `in`).
    Length(&'static str),
    /// A time, by its length in seconds (`ms`: 0.001).
    Time(f64),
}

/// The unit a word names: `mm`, `Millimeters`, `m`, `s`, `ms`, ...
fn unit_word(w: &str) -> Option<Unit> {
    Some(match w.trim().to_ascii_lowercase().as_str() {
        "mm" | "millimeter" | "millimeters" | "millimetre" | "millimetres" => Unit::Length("mm"),
        "cm" | "centimeter" | "centimeters" | "centimetre" | "centimetres" => Unit::Length("cm"),
        "m" | "meter" | "meters" | "metre" | "metres" => Unit::Length("m"),
        "um" | "\u{b5}m" | "micrometer" | "micrometers" | "micrometre" | "micrometres" => {
            Unit::Length("um")
        }
        "in" | "inch" | "inches" => Unit::Length("in"),
        "s" | "sec" | "secs" | "second" | "seconds" => Unit::Time(1.0),
        "ms" | "msec" | "millisecond" | "milliseconds" => Unit::Time(1e-3),
        "us" | "\u{b5}s" | "usec" | "microsecond" | "microseconds" => Unit::Time(1e-6),
        "ns" | "nsec" | "nanosecond" | "nanoseconds" => Unit::Time(1e-9),
        _ => return None,
    })
}

/// A name and the unit it ends with: `x (mm)`, `x [m]`, `tx_mm`, `pos_x_m`, `time_ms`.
/// `None` when the name ends with no unit word.
fn split_unit(s: &str) -> Option<(&str, Unit)> {
    let s = s.trim();
    for (open, close) in [('(', ')'), ('[', ']')] {
        if let Some(i) = s.find(open) {
            if i > 0 && s.ends_with(close) {
                return unit_word(&s[i + 1..s.len() - 1]).map(|u| (s[..i].trim(), u));
            }
        }
    }
    let i = s.rfind(['_', ' ', '.', '-'])?;
    if i == 0 {
        return None;
    }
    unit_word(&s[i + 1..]).map(|u| (s[..i].trim_end(), u))
}

/// Whether a unit fits what a column holds: lengths for positions (and a matrix's
/// translation column), times for time.
fn unit_fits(role: Role, unit: Unit) -> bool {
    match unit {
        Unit::Length(_) => matches!(role, Role::X | Role::Y | Role::Z | Role::M(0..=2, 3)),
        Unit::Time(_) => role == Role::Time,
    }
}

/// [`classify`], with the unit the name states (`tx_mm`, `X (mm)`, `pos_x_m`), where it
/// states one that fits the column.
pub(crate) fn classify_with_unit(raw: &str) -> Option<(String, Role, Option<Unit>)> {
    let s = raw.trim().trim_matches('"').trim_start_matches('%');
    if let Some((base, unit)) = split_unit(s) {
        if let Some((prefix, role)) = classify(base) {
            if unit_fits(role, unit) {
                return Some((prefix, role, Some(unit)));
            }
        }
    }
    classify(s).map(|(p, r)| (p, r, None))
}

/// `(prefix, role)` for a header cell: `"x"` -> `("", X)`, `"stylus_qw"` -> `("stylus", Qw)`,
/// `"Ref.Pos.X"` -> `("ref", X)`. Unknown names give `None` and are ignored.
pub(crate) fn classify(raw: &str) -> Option<(String, Role)> {
    let s = strip_unit(raw.trim().trim_matches('"').trim_start_matches('%'));
    if let Some(role) = alias(&squash(s)) {
        return Some((String::new(), role));
    }
    for (i, c) in s.char_indices() {
        if matches!(c, '_' | '.' | ' ' | ':' | '-' | '/') {
            let (prefix, rest) = (&s[..i], &s[i + 1..]);
            if prefix.is_empty() {
                continue;
            }
            if let Some(role) = alias(&squash(rest)) {
                return Some((prefix.to_ascii_lowercase(), role));
            }
        }
    }
    None
}

/// Where one tool's pose is in a row.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) enum PoseCols {
    /// Translation columns `[x, y, z]` and quaternion columns `[w, x, y, z]`.
    Quat { t: [usize; 3], q: [usize; 4] },
    /// Row-major matrix columns: 12 (3x4) or 16 (4x4).
    Matrix(Vec<usize>),
}

impl PoseCols {
    pub(crate) fn columns(&self) -> Vec<usize> {
        match self {
            PoseCols::Quat { t, q } => t.iter().chain(q.iter()).copied().collect(),
            PoseCols::Matrix(m) => m.clone(),
        }
    }
}

/// Columns of one tool: pose and (optionally) its own status.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct GroupCols {
    pub pose: PoseCols,
    pub status: Option<usize>,
}

/// The columns found for one prefix.
#[derive(Clone, Debug, Default)]
pub(crate) struct Group {
    pub roles: BTreeMap<Role, usize>,
}

impl Group {
    /// The pose columns when complete, else a sentence saying what is missing.
    pub(crate) fn pose(&self) -> Result<PoseCols, String> {
        let get = |r: Role| self.roles.get(&r).copied();
        let m3: Vec<Option<usize>> = (0..3u8)
            .flat_map(|r| (0..4u8).map(move |c| (r, c)))
            .map(|(r, c)| get(Role::M(r, c)))
            .collect();
        if m3.iter().all(Option::is_some) {
            let mut cols: Vec<usize> = m3.into_iter().flatten().collect();
            let bottom: Vec<Option<usize>> = (0..4u8).map(|c| get(Role::M(3, c))).collect();
            if bottom.iter().all(Option::is_some) {
                cols.extend(bottom.into_iter().flatten());
            }
            return Ok(PoseCols::Matrix(cols));
        }
        let t = [get(Role::X), get(Role::Y), get(Role::Z)];
        let q = [get(Role::Qw), get(Role::Qx), get(Role::Qy), get(Role::Qz)];
        if let ([Some(x), Some(y), Some(z)], [Some(w), Some(qx), Some(qy), Some(qz)]) = (t, q) {
            return Ok(PoseCols::Quat {
                t: [x, y, z],
                q: [w, qx, qy, qz],
            });
        }
        let names = |roles: &[Role]| -> Vec<String> {
            roles
                .iter()
                .filter(|r| get(**r).is_none())
                .map(|r| r.name())
                .collect()
        };
        let any_m = self.roles.keys().any(|r| matches!(r, Role::M(..)));
        if any_m && t.iter().chain(q.iter()).all(Option::is_none) {
            let missing: Vec<String> = (0..3u8)
                .flat_map(|r| (0..4u8).map(move |c| Role::M(r, c)))
                .filter(|r| get(*r).is_none())
                .map(Role::name)
                .collect();
            return Err(format!(
                "matrix columns are incomplete: missing {}",
                missing.join(", ")
            ));
        }
        let missing_t = names(&[Role::X, Role::Y, Role::Z]);
        let missing_q = names(&[Role::Qw, Role::Qx, Role::Qy, Role::Qz]);
        let mut parts = vec![];
        if !missing_t.is_empty() {
            parts.push(format!("position column(s) {}", missing_t.join(", ")));
        }
        if !missing_q.is_empty() {
            let mut s = format!("quaternion column(s) {}", missing_q.join(", "));
            if missing_q == ["qw"] {
                s.push_str(" (three rotation columns without a scalar part look like Euler angles, which are not supported)");
            }
            parts.push(s);
        }
        Err(format!("missing {}", parts.join(" and ")))
    }
}

/// Header cells grouped by prefix (`""` for unprefixed names).
#[derive(Debug, Default)]
pub(crate) struct Header {
    pub groups: BTreeMap<String, Group>,
    pub names: Vec<String>,
    /// The units that column names state, by column.
    pub units: BTreeMap<usize, Unit>,
    /// The line of the file that holds it, where it is read from one.
    pub line: Option<usize>,
}

impl Header {
    /// Classifies every cell; a role named twice for one prefix is an error.
    pub(crate) fn parse<S: AsRef<str>>(cells: &[S]) -> Result<Header, String> {
        let mut header = Header::default();
        for (i, cell) in cells.iter().enumerate() {
            let cell = cell.as_ref();
            header.names.push(cell.trim().trim_matches('"').to_string());
            if let Some((prefix, role, unit)) = classify_with_unit(cell) {
                if let Some(u) = unit {
                    header.units.insert(i, u);
                }
                let group = header.groups.entry(prefix.clone()).or_default();
                if let Some(prev) = group.roles.insert(role, i) {
                    return Err(format!(
                        "columns {} (\"{}\") and {} (\"{}\") both name {}{}",
                        prev + 1,
                        header.names[prev],
                        i + 1,
                        cell.trim(),
                        if prefix.is_empty() {
                            String::new()
                        } else {
                            format!("{prefix} ")
                        },
                        role.name()
                    ));
                }
            }
        }
        Ok(header)
    }

    /// The length unit that the names of a tool's position columns state: `None` when
    /// none states one, an error naming the columns when they disagree.
    pub(crate) fn length_unit(&self, cols: &GroupCols) -> Result<Option<&'static str>, String> {
        let position: Vec<usize> = match &cols.pose {
            PoseCols::Quat { t, .. } => t.to_vec(),
            PoseCols::Matrix(m) => vec![m[3], m[7], m[11]],
        };
        let mut found: Option<(usize, &'static str)> = None;
        for i in position {
            if let Some(Unit::Length(u)) = self.units.get(&i) {
                match found {
                    Some((j, v)) if v != *u => {
                        return Err(format!(
                        "columns {} (\"{}\") and {} (\"{}\") name different units ({v} and {u})",
                        j + 1,
                        self.names[j],
                        i + 1,
                        self.names[i]
                    ))
                    }
                    Some(_) => {}
                    None => found = Some((i, u)),
                }
            }
        }
        Ok(found.map(|(_, u)| u))
    }

    /// Seconds per unit of a time column, from its name (`time_ms`: 0.001; 1 unless the
    /// name states a unit).
    pub(crate) fn time_scale(&self, index: usize) -> f64 {
        match self.units.get(&index) {
            Some(Unit::Time(s)) => *s,
            _ => 1.0,
        }
    }

    /// Prefixes whose columns make a complete pose.
    pub(crate) fn tools(&self) -> Vec<String> {
        self.groups
            .iter()
            .filter(|(_, g)| g.pose().is_ok())
            .map(|(p, _)| p.clone())
            .collect()
    }

    /// Why the header names no complete pose, when it names none.
    pub(crate) fn no_pose(&self) -> Option<String> {
        if !self.tools().is_empty() {
            return None;
        }
        let why = match self.groups.get("") {
            Some(g) => g.pose().err().unwrap_or_default(),
            None => "no pose columns".to_string(),
        };
        Some(format!(
            "the header does not name a pose: {why}. Expected x,y,z with qw,qx,qy,qz (any order; aliases tx, pos_x, q0...), or matrix columns m00..m23 / m00..m33. Header: {}",
            self.names.join(", ")
        ))
    }

    fn group_cols(&self, prefix: &str) -> GroupCols {
        let group = &self.groups[prefix];
        let pose = group
            .pose()
            .expect("a prefix among `tools` has a complete pose");
        let status = group
            .roles
            .get(&Role::Status)
            .or_else(|| self.groups.get("").and_then(|g| g.roles.get(&Role::Status)))
            .copied();
        GroupCols { pose, status }
    }

    /// The time column: unprefixed, else the tool's own.
    pub(crate) fn time(&self, tool_prefix: &str) -> Option<usize> {
        self.groups
            .get("")
            .and_then(|g| g.roles.get(&Role::Time))
            .or_else(|| {
                self.groups
                    .get(tool_prefix)
                    .and_then(|g| g.roles.get(&Role::Time))
            })
            .copied()
    }

    /// Picks the tool (and reference) groups: the tool's prefix and columns, and the
    /// reference's columns. The header must name a pose ([`Self::no_pose`]).
    pub(crate) fn pick(
        &self,
        file: &str,
        opts: &ReadOptions,
    ) -> Result<(String, GroupCols, Option<GroupCols>), ReadError> {
        let tools = self.tools();
        let choice = self.choose(file, opts)?;
        let tool = tools[choice.tool].clone();
        let tool_cols = self.group_cols(&tool);
        let ref_cols = choice.reference.map(|r| self.group_cols(&tools[r]));
        Ok((tool, tool_cols, ref_cols))
    }
}

impl Tools for Header {
    /// Unprefixed columns first, then prefixes.
    fn candidates(&self) -> Vec<Candidate> {
        self.tools()
            .into_iter()
            .map(|p| {
                let (rank, detail) = if p.is_empty() {
                    (0, Some("unprefixed x,y,z,...".to_string()))
                } else {
                    (1, None)
                };
                Candidate {
                    tool: ToolName::new(p, detail),
                    rank,
                }
            })
            .collect()
    }

    /// A prefix in any case, with or without its separator (`Stylus`, `stylus_`).
    fn find(&self, name: &str) -> Result<usize, NoMatch> {
        let want = name.to_ascii_lowercase();
        let want = want.trim_end_matches(['_', '.', ' ', ':', '-', '/']);
        if let Some(i) = self.tools().iter().position(|t| t.as_str() == want) {
            return Ok(i);
        }
        match self.groups.get(want) {
            Some(g) => Err(NoMatch::Incomplete(g.pose().err().unwrap_or_default())),
            None => Err(NoMatch::Absent),
        }
    }

    fn line(&self) -> Option<usize> {
        self.line
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aliases_and_prefixes() {
        assert_eq!(classify("Pos_X"), Some(("".into(), Role::X)));
        assert_eq!(classify(" \"q0\" "), Some(("".into(), Role::Qw)));
        assert_eq!(classify("x (mm)"), Some(("".into(), Role::X)));
        assert_eq!(classify("Time (Seconds)"), Some(("".into(), Role::Time)));
        assert_eq!(classify("M23"), Some(("".into(), Role::M(2, 3))));
        assert_eq!(classify("stylus_qw"), Some(("stylus".into(), Role::Qw)));
        assert_eq!(classify("my_tool_pos_z"), Some(("my_tool".into(), Role::Z)));
        assert_eq!(classify("ref.position.y"), Some(("ref".into(), Role::Y)));
        assert_eq!(classify("m44"), None);
        assert_eq!(classify("frame"), None);
    }

    fn opts(tool: Option<&str>, reference: Option<&str>) -> ReadOptions {
        ReadOptions {
            tool: tool.map(str::to_string),
            reference: reference.map(str::to_string),
            ..ReadOptions::default()
        }
    }

    #[test]
    fn missing_qw_mentions_euler() {
        let h = Header::parse(&["x", "y", "z", "rot_x", "rot_y", "rot_z"]).unwrap();
        let e = h.no_pose().unwrap();
        assert!(e.contains("qw") && e.contains("Euler"), "{e}");
    }

    #[test]
    fn several_prefixed_tools_need_a_choice() {
        let h = Header::parse(&[
            "time",
            "stylus_x",
            "stylus_y",
            "stylus_z",
            "stylus_qw",
            "stylus_qx",
            "stylus_qy",
            "stylus_qz",
            "ref_x",
            "ref_y",
            "ref_z",
            "ref_qw",
            "ref_qx",
            "ref_qy",
            "ref_qz",
        ])
        .unwrap();
        let names = |tools: &[ToolName]| tools.iter().map(|t| t.name.clone()).collect::<Vec<_>>();
        match h.pick("t.csv", &opts(None, None)).unwrap_err() {
            ReadError::SeveralTools { tools, .. } => assert_eq!(names(&tools), ["ref", "stylus"]),
            e => panic!("{e}"),
        }
        let (t, cols, r) = h.pick("t.csv", &opts(Some("Stylus"), None)).unwrap();
        assert_eq!(t, "stylus");
        assert_eq!(
            cols.pose,
            PoseCols::Quat {
                t: [1, 2, 3],
                q: [4, 5, 6, 7]
            }
        );
        assert!(r.is_none());
        let (t, _, r) = h.pick("t.csv", &opts(None, Some("ref"))).unwrap();
        assert_eq!(t, "stylus");
        assert_eq!(
            r.unwrap().pose,
            PoseCols::Quat {
                t: [8, 9, 10],
                q: [11, 12, 13, 14]
            }
        );
        match h.pick("t.csv", &opts(Some("probe"), None)).unwrap_err() {
            ReadError::ToolNotFound {
                wanted, present, ..
            } => assert_eq!(
                (wanted.as_str(), names(&present)),
                ("probe", vec!["ref".to_string(), "stylus".into()])
            ),
            e => panic!("{e}"),
        }
    }
}
