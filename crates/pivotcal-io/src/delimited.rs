//! The delimited-row engine: splitting a text line into fields ([`Delim`], [`split`],
//! [`cells`]) and parsing the fields of a pose row by their column positions
//! ([`RowLayout`]). The `table` format and the NDI, Motive and ROS readers use it once
//! they have found their columns.
//!
//! The hot path ([`RowLayout::parse`]) splits a borrowed line into field ranges in a
//! reused vector and parses only the columns it needs, with no allocation per line.

use crate::columns::{GroupCols, PoseCols};
use crate::error::Problem;
use crate::fastrow::{FastRow, Sep};
use crate::lines::{parse_f64, show, trim, Row, RowParser};
use pivotcal_core::SkipReason;
use pivotcal_core::{Frame, Pose, PoseError, Tracker};

/// How fields are separated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Delim {
    /// One byte (`,` or `;`); fields are trimmed of spaces.
    Byte(u8),
    /// Runs of spaces and tabs; leading and trailing blanks ignored.
    Whitespace,
}

impl Delim {
    /// Comma if the line has one, then semicolon, else runs of blanks (tab or space);
    /// but semicolon for a line of numbers with decimal commas (`1,5;-2,25;3`), whose
    /// commas are points.
    pub(crate) fn detect(line: &[u8]) -> Delim {
        if memchr::memchr(b';', line).is_some() && decimal_comma_numbers(line) {
            Delim::Byte(b';')
        } else if memchr::memchr(b',', line).is_some() {
            Delim::Byte(b',')
        } else if memchr::memchr(b';', line).is_some() {
            Delim::Byte(b';')
        } else {
            Delim::Whitespace
        }
    }

    pub(crate) fn describe(self) -> &'static str {
        match self {
            Delim::Byte(b',') => "comma-separated",
            Delim::Byte(b';') => "semicolon-separated",
            Delim::Byte(_) => "delimited",
            Delim::Whitespace => "blank-separated",
        }
    }
}

/// Splits `line` into field ranges, at most `max` of them (the rest of the line is not
/// looked at). Double quotes protect delimiters inside a field.
#[inline]
pub(crate) fn split(line: &[u8], delim: Delim, max: usize, out: &mut Vec<(usize, usize)>) {
    out.clear();
    match delim {
        Delim::Byte(d) => {
            if memchr::memchr(b'"', line).is_some() {
                split_quoted(line, d, max, out);
                return;
            }
            // A plain byte loop: fields are short, so memchr's per-call setup costs
            // more than it saves here (measured with callgrind on 1M-line files).
            let mut start = 0;
            for (i, &c) in line.iter().enumerate() {
                if c == d {
                    out.push((start, i));
                    if out.len() >= max {
                        return;
                    }
                    start = i + 1;
                }
            }
            out.push((start, line.len()));
        }
        Delim::Whitespace => {
            let mut i = 0;
            let n = line.len();
            while i < n && out.len() < max {
                while i < n && (line[i] == b' ' || line[i] == b'\t') {
                    i += 1;
                }
                if i == n {
                    break;
                }
                let start = i;
                while i < n && line[i] != b' ' && line[i] != b'\t' {
                    i += 1;
                }
                out.push((start, i));
            }
        }
    }
}

fn split_quoted(line: &[u8], d: u8, max: usize, out: &mut Vec<(usize, usize)>) {
    let mut start = 0;
    let mut quoted = false;
    for (i, &b) in line.iter().enumerate() {
        if b == b'"' {
            quoted = !quoted;
        } else if b == d && !quoted {
            out.push((start, i));
            if out.len() >= max {
                return;
            }
            start = i + 1;
        }
    }
    out.push((start, line.len()));
}

/// Splits a line into owned, trimmed, unquoted cells (header lines only).
pub(crate) fn cells(line: &[u8], delim: Delim) -> Vec<String> {
    let mut ranges = Vec::new();
    split(line, delim, usize::MAX, &mut ranges);
    let mut v: Vec<String> = ranges
        .iter()
        .map(|&(a, b)| {
            let s = String::from_utf8_lossy(trim(&line[a..b])).into_owned();
            s.trim_matches('"').trim().to_string()
        })
        .collect();
    while v.last().is_some_and(|s| s.is_empty()) && v.len() > 1 {
        v.pop();
    }
    v
}

/// True for a status cell that marks a usable pose.
#[inline]
pub(crate) fn status_ok(cell: &[u8]) -> bool {
    let mut s = trim(cell);
    if let [b'"', inner @ .., b'"'] = s {
        s = trim(inner);
    }
    s.eq_ignore_ascii_case(b"ok")
        || s.eq_ignore_ascii_case(b"valid")
        || s == b"1"
        || s.eq_ignore_ascii_case(b"true")
}

/// The time column and how to turn it into seconds.
#[derive(Clone, Debug)]
pub(crate) struct TimeCol {
    pub index: usize,
    /// Used when the main column is empty or zero (ROS: header stamp, then `%time`).
    pub fallback: Option<usize>,
    /// Multiplier to seconds (1e-9 for nanoseconds).
    pub scale: f64,
}

/// Where everything is in a row, for one file.
#[derive(Clone, Debug)]
pub(crate) struct RowLayout {
    pub delim: Delim,
    pub tool: GroupCols,
    pub reference: Option<GroupCols>,
    pub time: Option<TimeCol>,
    /// Column names for messages (may be shorter than a row).
    pub names: Vec<String>,
    /// Labels for the two tools in skip reasons.
    pub tool_label: String,
    pub reference_label: String,
    /// Accept `1,5` as 1.5 (semicolon files written with a decimal comma).
    pub decimal_comma: bool,
    /// Number of fields a row needs (largest used column + 1).
    need: usize,
    fields: Vec<(usize, usize)>,
    /// The fused one-pass parser for the ordinary row.
    fast: Option<FastRow>,
    /// Its outputs, by column.
    values: Vec<f64>,
    ranges: Vec<(usize, usize)>,
}

enum Cell {
    Value(f64),
    Empty,
}

impl RowLayout {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        delim: Delim,
        tool: GroupCols,
        reference: Option<GroupCols>,
        time: Option<TimeCol>,
        names: Vec<String>,
        tool_label: String,
        reference_label: String,
    ) -> RowLayout {
        let mut cols: Vec<usize> = tool.pose.columns();
        cols.extend(tool.status);
        if let Some(r) = &reference {
            cols.extend(r.pose.columns());
            cols.extend(r.status);
        }
        if let Some(t) = &time {
            cols.push(t.index);
            cols.extend(t.fallback);
        }
        let need = cols.iter().max().map_or(0, |m| m + 1);
        let mut text: Vec<usize> = tool.status.into_iter().collect();
        text.extend(reference.as_ref().and_then(|r| r.status));
        let num: Vec<usize> = cols.iter().copied().filter(|c| !text.contains(c)).collect();
        let sep = match delim {
            Delim::Byte(d) => Sep::Byte(d),
            Delim::Whitespace => Sep::Blanks,
        };
        let fast = (!num.is_empty()).then(|| FastRow::new(sep, &num, &text));
        RowLayout {
            fast,
            values: vec![0.0; need],
            ranges: vec![(0, 0); need],
            decimal_comma: delim == Delim::Byte(b';'),
            delim,
            tool,
            reference,
            time,
            names,
            tool_label,
            reference_label,
            need,
            fields: Vec::with_capacity(need + 1),
        }
    }

    fn col_name(&self, i: usize) -> String {
        match self.names.get(i) {
            Some(n) if !n.is_empty() => format!("column {} (\"{}\")", i + 1, n),
            _ => format!("column {}", i + 1),
        }
    }

    #[inline]
    fn cell(&self, line: &[u8], i: usize) -> Result<Cell, Problem> {
        let (a, b) = self.fields[i];
        let raw = &line[a..b];
        if let Some(v) = parse_f64(raw) {
            return Ok(Cell::Value(v));
        }
        let t = trim(raw);
        if t.is_empty() || t == b"\"\"" {
            return Ok(Cell::Empty);
        }
        if self.decimal_comma {
            // On the stack for any number a tracker writes; a longer cell (still a
            // number) in a buffer of its own.
            let mut stack = [0u8; 64];
            let mut heap = Vec::new();
            let buf: &mut [u8] = if t.len() <= stack.len() {
                &mut stack[..t.len()]
            } else {
                heap.resize(t.len(), 0);
                &mut heap
            };
            for (o, &c) in buf.iter_mut().zip(t) {
                *o = if c == b',' { b'.' } else { c };
            }
            if let Some(v) = parse_f64(buf) {
                return Ok(Cell::Value(v));
            }
        }
        Err(Problem::NotANumber {
            field: self.col_name(i),
            text: show(raw),
        })
    }

    /// Reads one tool's pose from the current fields.
    #[inline]
    fn pose<F: Frame>(
        &self,
        line: &[u8],
        cols: &GroupCols,
        label: &str,
    ) -> Result<Result<Pose<F, Tracker>, SkipReason>, Problem> {
        if let Some(s) = cols.status {
            let (a, b) = self.fields[s];
            if !status_ok(&line[a..b]) {
                let reason = SkipReason::Status {
                    tool: None,
                    status: show(&line[a..b]),
                };
                return Ok(Err(with_label(label, reason)));
            }
        }
        let mut vals = [0.0f64; 16];
        let idx: &[usize] = match &cols.pose {
            PoseCols::Quat { t, q } => {
                let mut tmp = [0usize; 7];
                tmp[..3].copy_from_slice(t);
                tmp[3..].copy_from_slice(q);
                return self.finish(line, &tmp, &mut vals, label, |v| {
                    Pose::from_quaternion([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]])
                });
            }
            PoseCols::Matrix(m) => m,
        };
        if idx.len() == 16 {
            self.finish(line, idx, &mut vals, label, Pose::from_row_major_4x4)
        } else {
            self.finish(line, idx, &mut vals, label, Pose::from_row_major_3x4)
        }
    }

    #[inline]
    fn finish<F: Frame>(
        &self,
        line: &[u8],
        idx: &[usize],
        vals: &mut [f64; 16],
        label: &str,
        build: impl Fn(&[f64]) -> Result<Pose<F, Tracker>, PoseError>,
    ) -> Result<Result<Pose<F, Tracker>, SkipReason>, Problem> {
        let mut empty = 0;
        for (k, &i) in idx.iter().enumerate() {
            match self.cell(line, i)? {
                Cell::Value(v) => vals[k] = v,
                Cell::Empty => empty += 1,
            }
        }
        if empty == idx.len() {
            return Ok(Err(with_label(label, SkipReason::Empty { tool: None })));
        }
        if empty > 0 {
            let missing: Vec<String> = idx
                .iter()
                .filter(|&&i| matches!(self.cell(line, i), Ok(Cell::Empty)))
                .map(|&i| self.col_name(i))
                .collect();
            return Err(Problem::syntax(format!(
                "empty cell(s) in {}",
                missing.join(", ")
            )));
        }
        build(&vals[..idx.len()])
            .map(Ok)
            .map_err(|error| Problem::InvalidPose {
                subject: (!label.is_empty()).then(|| label.to_string()),
                error,
            })
    }
}

fn with_label(label: &str, reason: SkipReason) -> SkipReason {
    if label.is_empty() {
        reason
    } else {
        reason.for_tool(label)
    }
}

/// A pose from values by column (fast path); `None` on any invalid pose, which the
/// general path then reports.
#[inline]
fn pose_from_values<F: Frame>(pose: &PoseCols, v: &[f64]) -> Option<Pose<F, Tracker>> {
    match pose {
        PoseCols::Quat { t, q } => Pose::from_quaternion(
            [v[t[0]], v[t[1]], v[t[2]]],
            [v[q[0]], v[q[1]], v[q[2]], v[q[3]]],
        )
        .ok(),
        PoseCols::Matrix(m) => {
            let mut a = [0.0; 16];
            for (k, &c) in m.iter().enumerate() {
                a[k] = v[c];
            }
            if m.len() == 16 {
                Pose::from_row_major_4x4(&a).ok()
            } else {
                Pose::from_row_major_3x4(&a[..12]).ok()
            }
        }
    }
}

impl RowLayout {
    /// The ordinary row in one pass: all needed cells are numbers, statuses OK, poses
    /// valid. `None` hands the line to the general path.
    #[inline]
    fn parse_fast(&mut self, line: &[u8]) -> Option<Row> {
        let fast = self.fast.as_ref()?;
        fast.parse(line, &mut self.values, &mut self.ranges)?;
        for status in [
            self.tool.status,
            self.reference.as_ref().and_then(|r| r.status),
        ]
        .into_iter()
        .flatten()
        {
            let (a, b) = self.ranges[status];
            if !status_ok(&line[a..b]) {
                return None;
            }
        }
        let tool = pose_from_values(&self.tool.pose, &self.values)?;
        let reference = match &self.reference {
            Some(r) => Some(Ok(pose_from_values(&r.pose, &self.values)?)),
            None => None,
        };
        let time = self.time.as_ref().map(|tc| {
            let mut v = self.values[tc.index];
            if let Some(fb) = tc.fallback {
                if v == 0.0 {
                    v = self.values[fb];
                }
            }
            v * tc.scale
        });
        Some(Row::Pose {
            time,
            pose: Ok(tool),
            reference,
        })
    }
}

impl RowParser for RowLayout {
    #[inline]
    fn parse(&mut self, line: &[u8]) -> Row {
        if let Some(row) = self.parse_fast(line) {
            return row;
        }
        let t = trim(line);
        if t.is_empty() || t[0] == b'#' {
            return Row::Ignore;
        }
        let mut fields = std::mem::take(&mut self.fields);
        split(line, self.delim, self.need, &mut fields);
        self.fields = fields;
        if self.fields.len() < self.need {
            let missing = self.col_name(self.need - 1);
            return Row::Error(Problem::syntax(format!(
                "the row has {} field(s) but {} is needed: is the line truncated, or is it not {}?",
                self.fields.len(),
                missing,
                self.delim.describe()
            )));
        }
        let tool = match self.pose(line, &self.tool, &self.tool_label) {
            Ok(p) => p,
            Err(e) => return Row::Error(e),
        };
        let reference = match &self.reference {
            None => None,
            Some(cols) => match self.pose(line, cols, &self.reference_label) {
                Ok(p) => Some(p),
                Err(e) => return Row::Error(e),
            },
        };
        let time = match &self.time {
            None => None,
            Some(tc) => {
                let mut v = match self.cell(line, tc.index) {
                    Ok(Cell::Value(v)) => Some(v),
                    Ok(Cell::Empty) => None,
                    Err(e) => return Row::Error(e),
                };
                if let Some(fb) = tc.fallback {
                    if v.is_none_or(|x| x == 0.0) {
                        if let Ok(Cell::Value(x)) = self.cell(line, fb) {
                            v = Some(x);
                        }
                    }
                }
                v.map(|x| x * tc.scale)
            }
        };
        // A frame where the reference is unusable is unusable.
        let pose = match (&tool, &reference) {
            (Ok(_), Some(Err(skip))) => Err(skip.clone()),
            _ => tool,
        };
        Row::Pose {
            time,
            pose,
            reference,
        }
    }
}

/// True when every `;`-separated field of `line` (trailing empty fields aside) is a
/// number once its commas are read as points.
fn decimal_comma_numbers(line: &[u8]) -> bool {
    let mut ranges = Vec::new();
    split(line, Delim::Byte(b';'), usize::MAX, &mut ranges);
    while ranges.len() > 1
        && ranges
            .last()
            .is_some_and(|&(a, b)| trim(&line[a..b]).is_empty())
    {
        ranges.pop();
    }
    !ranges.is_empty()
        && ranges.iter().all(|&(a, b)| {
            let fixed: Vec<u8> = line[a..b]
                .iter()
                .map(|&c| if c == b',' { b'.' } else { c })
                .collect();
            parse_f64(&fixed).is_some()
        })
}

#[cfg(test)]
mod fast_path_tests {
    //! The fused fast path and the general path read every row alike, bit for bit: rows
    //! the fast path takes give the general path's record, and it hands on the others.
    use super::*;
    use proptest::prelude::*;

    /// A layout (time in the first column, unless the pose starts there or after the
    /// second) and the same layout without its fast path.
    fn layouts(delim: Delim, pose: PoseCols, status: Option<usize>) -> (RowLayout, RowLayout) {
        let first = *pose.columns().iter().min().unwrap_or(&0);
        let time = (first == 1).then_some(TimeCol {
            index: 0,
            fallback: None,
            scale: 1.0,
        });
        let tool = GroupCols { pose, status };
        let fast = RowLayout::new(
            delim,
            tool,
            None,
            time,
            Vec::new(),
            String::new(),
            "r".into(),
        );
        assert!(fast.fast.is_some());
        let mut general = fast.clone();
        general.fast = None;
        (fast, general)
    }

    /// Everything a row reads as, with the numbers' exact bits.
    fn key(row: Row) -> String {
        match row {
            Row::Ignore => "ignore".into(),
            Row::Error(p) => format!("error {p:?}"),
            Row::Pose {
                time,
                pose,
                reference,
            } => {
                let pose = pose.map(|p| {
                    let bits: Vec<u64> = p
                        .rotation()
                        .iter()
                        .chain(p.translation().iter())
                        .map(|x| x.to_bits())
                        .collect();
                    bits
                });
                format!("pose {:?} {pose:?} {reference:?}", time.map(f64::to_bits))
            }
        }
    }

    /// Both paths read `line`, and the line made a comment, alike.
    fn same(layouts: &mut (RowLayout, RowLayout), line: &str) -> Result<(), TestCaseError> {
        for line in [line.to_string(), format!("#{line}")] {
            let fast = key(layouts.0.parse(line.as_bytes()));
            let general = key(layouts.1.parse(line.as_bytes()));
            prop_assert_eq!(fast, general, "line {:?}", line);
        }
        Ok(())
    }

    /// A cell: mostly a number as trackers write it, sometimes something else.
    fn cell() -> impl Strategy<Value = String> {
        prop_oneof![
            6 => (-1e4f64..1e4, 0usize..12).prop_map(|(x, d)| format!("{x:.d$}")),
            1 => (-1f64..1.0).prop_map(|x| format!("{x:e}")),
            1 => prop::sample::select(vec![
                "", "abc", "\"1.5\"", "nan", "1,5", "#", "OK", "-", ".", "1e", "+.5", "007",
                "1.2.3", "12345678901234567890", "0.100000000000000005551",
            ])
            .prop_map(str::to_string),
        ]
    }

    /// A row of a unit quaternion's pose (time, x, y, z, qw, qx, qy, qz) at `digits`
    /// decimals, so that most rows are valid and take the fast path.
    fn pose_row() -> impl Strategy<Value = Vec<String>> {
        (
            prop::array::uniform3(-2e3f64..2e3),
            prop::array::uniform4(-1f64..1.0),
            3usize..12,
        )
            .prop_map(|(t, q, digits)| {
                let n = q.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-3);
                let mut v = vec![format!("{:.3}", t[0].abs())];
                v.extend(t.iter().map(|x| format!("{x:.digits$}")));
                v.extend(q.iter().map(|x| format!("{:.digits$}", x / n)));
                v
            })
    }

    /// Joins cells with runs of blanks (and blanks before and after).
    fn blank_join(cells: &[String], gaps: &[u8]) -> String {
        let gap = |k: usize| match gaps.get(k).copied().unwrap_or(0) % 4 {
            0 => " ",
            1 => "\t",
            2 => "  ",
            _ => " \t ",
        };
        let mut s = String::new();
        if gaps.first().is_some_and(|g| g % 5 == 0) {
            s.push(' ');
        }
        for (k, c) in cells.iter().enumerate() {
            if k > 0 {
                s.push_str(gap(k));
            }
            s.push_str(c);
        }
        if gaps.last().is_some_and(|g| g % 3 == 0) {
            s.push('\t');
        }
        s
    }

    /// Joins cells with `d`, some with spaces around.
    fn byte_join(cells: &[String], gaps: &[u8], d: char) -> String {
        let mut s = String::new();
        for (k, c) in cells.iter().enumerate() {
            if k > 0 {
                s.push(d);
            }
            let pad = gaps.get(k).copied().unwrap_or(0) % 6;
            if pad == 1 {
                s.push(' ');
            }
            s.push_str(c);
            if pad == 2 {
                s.push(' ');
            }
        }
        s
    }

    /// A row: a valid pose with some cells replaced, or cells at random; as many cells
    /// as needed, more, or fewer.
    fn row() -> impl Strategy<Value = Vec<String>> {
        prop_oneof![
            (
                pose_row(),
                prop::collection::vec((0usize..10, cell()), 0..3)
            )
                .prop_map(|(mut v, swaps)| {
                    for (k, c) in swaps {
                        match v.get_mut(k) {
                            Some(x) => *x = c,
                            None => v.push(c),
                        }
                    }
                    v
                }),
            prop::collection::vec(cell(), 0..18),
        ]
    }

    fn quat() -> PoseCols {
        PoseCols::Quat {
            t: [1, 2, 3],
            q: [4, 5, 6, 7],
        }
    }

    /// A pose from the third column on, after two columns not read.
    fn later_quat() -> PoseCols {
        PoseCols::Quat {
            t: [2, 3, 4],
            q: [5, 6, 7, 8],
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 2000, .. ProptestConfig::default() })]

        #[test]
        fn blank_separated_rows(cells in row(), gaps in prop::collection::vec(any::<u8>(), 0..20)) {
            let line = blank_join(&cells, &gaps);
            same(&mut layouts(Delim::Whitespace, quat(), None), &line)?;
            // The same cells as a 3x4 matrix (12 numbers), and with a status column.
            same(&mut layouts(Delim::Whitespace, PoseCols::Matrix((0..12).collect()), None), &line)?;
            same(&mut layouts(Delim::Whitespace, quat(), Some(8)), &line)?;
            // A first column that is not read (a frame name): a comment is still one.
            same(&mut layouts(Delim::Whitespace, later_quat(), None), &line)?;
        }

        #[test]
        fn byte_separated_rows(cells in row(), gaps in prop::collection::vec(any::<u8>(), 0..20)) {
            same(&mut layouts(Delim::Byte(b','), quat(), None), &byte_join(&cells, &gaps, ','))?;
            same(&mut layouts(Delim::Byte(b','), quat(), Some(8)), &byte_join(&cells, &gaps, ','))?;
            same(&mut layouts(Delim::Byte(b';'), quat(), None), &byte_join(&cells, &gaps, ';'))?;
            same(&mut layouts(Delim::Byte(b','), later_quat(), None), &byte_join(&cells, &gaps, ','))?;
        }
    }

    /// Rows both paths must read: the fast path takes the plain ones.
    #[test]
    fn the_fast_path_takes_plain_rows() {
        let (mut fast, _) = layouts(Delim::Whitespace, quat(), None);
        for line in [
            "0.01 1.5 -2.25 3 1 0 0 0",
            "  0.01\t1.5  -2.25 3 1 0 0 0 extra cells\t",
            "1e-2 1.5 -2.25 3 1.0e0 0 0 0",
        ] {
            assert!(fast.parse_fast(line.as_bytes()).is_some(), "{line}");
        }
        for line in [
            "# 0.01 1.5 -2.25 3 1 0 0 0",
            "",
            "   ",
            "0.01 1.5 -2.25 3 1 0 0",
        ] {
            assert!(fast.parse_fast(line.as_bytes()).is_none(), "{line}");
        }
    }
}
