//! NDI CSV, as the Combined API sample application (and NDI Track style tools) write it:
//!
//! ```text
//! #Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers,Marker0.Status,Tx,Ty,Tz,...
//! 2,8700339 s/n:3A1B2C3D,1042,Port:1,0,OK,0.7071,0,0,0.7071,10.5,-20.25,-1500,0.12,3,OK,1,2,3,...
//! ```
//!
//! Each row starts with the number of tools, then one block per tool: tool info, frame
//! number, port handle, face, transform status, `Q0,Qx,Qy,Qz` (scalar first), `Tx,Ty,Tz`
//! (mm), RMS error, then the marker count and four cells per marker. A tool that is not
//! seen is written `Missing,,,,,,,,`. Because the marker count can vary from row to row,
//! rows are walked block by block rather than by header position.
//!
//! NDI ToolBox (NDI Track) exports, comma- or tab-separated (`.tsv`), name each tool
//! block by a `Port N: <tool>  s/n:<serial>` cell:
//!
//! ```text
//! Tools,Port 2: NDI 8700339  s/n:34801403,Frame,Face,State,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,Markers,State,Tx,Ty,Tz,...,Port 3: ...,
//! 2,Port 2: NDI 8700339  s/n:34801403,1042,1,OK,0.7071,0,0,0.7071,10.5,-20.25,-1500,0.12,4,OK,1,2,3,...,Port 3: ...
//! ```
//!
//! The block's columns (`Frame`, optionally `Time [sec]`, `Face`, `State`, `Q0`..`Tz`,
//! `Error`, `Markers`) are named by the header's first block; `Markers` is followed by
//! one `State,Tx,Ty,Tz` group per marker, as many as that row says, so each block is
//! found by its `Port` cell, never by a header position. A tool whose `State` is not
//! `OK` (`Missing`, `Interference`, `Too Few Markers`, ...) holds `-3.697314E+028`
//! placeholders: the row is skipped with that state as the reason.

use crate::delimited::{cells, split, status_ok, Delim};
use crate::error::Problem;
use crate::format::FormatInfo;
use crate::lines::{show, trim, FileLines, LinePlan, Row, RowParser, Span};
use crate::reader::{Confidence, Opened, PoseFormat, Probe, Source};
use crate::record::ToolName;
use crate::tools::{Candidate, NoMatch, Tools};
use crate::{Format, ReadError, ReadOptions};
use pivotcal_core::SkipReason;
use pivotcal_core::{Frame, Pose, Tracker};
use std::collections::BTreeMap;

/// Cells per tool block before the markers: info, frame, port, face, status, 4 q, 3 t,
/// error, marker count.
const BLOCK: usize = 14;

/// Tools to read, by normalised port handle.
#[derive(Clone)]
pub(crate) struct NdiLayout {
    tool: String,
    reference: Option<String>,
    fields: Vec<(usize, usize)>,
}

/// `Port:01` / `Port 1` / `Port 0x01` / `01` / `1` -> `1`; other handles lower-cased.
fn norm_port(s: &str) -> String {
    let s = s.trim();
    let s = if s.len() >= 4 && s.is_char_boundary(4) && s[..4].eq_ignore_ascii_case("port") {
        s[4..].trim_start().strip_prefix(':').unwrap_or(&s[4..])
    } else {
        s
    };
    let s = s.trim().to_ascii_lowercase();
    let s = s.strip_prefix("0x").map(str::to_string).unwrap_or(s);
    let stripped = s.trim_start_matches('0');
    if stripped.is_empty() && !s.is_empty() {
        "0".into()
    } else {
        stripped.into()
    }
}

/// One tool block of a row, as cell ranges.
struct BlockRef {
    start: usize,
}

/// Walks the blocks of a split row.
fn blocks(line: &[u8], f: &[(usize, usize)]) -> Result<Vec<BlockRef>, String> {
    let cell = |i: usize| -> &[u8] { trim(&line[f[i].0..f[i].1]) };
    let n: usize = std::str::from_utf8(cell(0))
        .ok()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| {
            format!(
                "the first cell \"{}\" should be the number of tools",
                show(cell(0))
            )
        })?;
    // The count is the file's: a block takes at least BLOCK cells of this row.
    let mut out = Vec::with_capacity(n.min(f.len() / BLOCK + 1));
    let mut at: usize = 1;
    for k in 0..n {
        if at.saturating_add(BLOCK) > f.len() {
            return Err(format!(
                "the row says {n} tool(s) but ends inside tool block {} (after {} cells): is the line truncated?",
                k + 1,
                f.len()
            ));
        }
        let mc = cell(at + BLOCK - 1);
        let markers: usize = if mc.is_empty() {
            0
        } else {
            std::str::from_utf8(mc)
                .ok()
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| {
                    format!(
                        "tool block {}: the marker count \"{}\" is not a whole number",
                        k + 1,
                        show(mc)
                    )
                })?
        };
        out.push(BlockRef { start: at });
        at = at
            .saturating_add(BLOCK)
            .saturating_add(markers.saturating_mul(4));
        if at > f.len() {
            // Trailing marker cells may be cut by writers that drop empty cells; accept
            // only for the last block.
            if k + 1 < n {
                return Err(format!(
                    "tool block {} has fewer marker cells than its count {markers}",
                    k + 1
                ));
            }
        }
    }
    Ok(out)
}

impl NdiLayout {
    fn pose<F: Frame>(
        &self,
        line: &[u8],
        want: &str,
        label: &str,
        bl: &[BlockRef],
    ) -> Result<Result<Pose<F, Tracker>, SkipReason>, Problem> {
        let f = &self.fields;
        let cell = |i: usize| -> &[u8] { trim(&line[f[i].0..f[i].1]) };
        let Some(b) = bl
            .iter()
            .find(|b| norm_port(&String::from_utf8_lossy(cell(b.start + 2))) == want)
        else {
            return Ok(Err(SkipReason::Missing {
                tool: Some(format!("Port:{want}")),
            }));
        };
        let status = cell(b.start + 4);
        if !status_ok(status) {
            return Ok(Err(SkipReason::Status {
                tool: (!label.is_empty()).then(|| label.to_string()),
                status: show(status),
            }));
        }
        let mut v = [0.0; 7];
        for (k, slot) in v.iter_mut().enumerate() {
            let c = cell(b.start + 5 + k);
            *slot = crate::lines::parse_f64(c).ok_or_else(|| {
                let name = ["Q0", "Qx", "Qy", "Qz", "Tx", "Ty", "Tz"][k];
                let column = b.start + 6 + k;
                Problem::NotANumber {
                    field: match label {
                        "" => format!("{name} (column {column})"),
                        _ => format!("{name} (column {column}) of the {label}"),
                    },
                    text: show(c),
                }
            })?;
        }
        Pose::from_quaternion([v[4], v[5], v[6]], [v[0], v[1], v[2], v[3]])
            .map(Ok)
            .map_err(|error| Problem::InvalidPose {
                subject: (!label.is_empty()).then(|| label.to_string()),
                error,
            })
    }
}

impl RowParser for NdiLayout {
    fn parse(&mut self, line: &[u8]) -> Row {
        let t = trim(line);
        if t.is_empty() || t[0] == b'#' {
            return Row::Ignore;
        }
        let mut fields = std::mem::take(&mut self.fields);
        split(line, Delim::Byte(b','), usize::MAX, &mut fields);
        self.fields = fields;
        let bl = match blocks(line, &self.fields) {
            Ok(b) => b,
            Err(e) => return Row::Error(Problem::Syntax(e)),
        };
        let label = if self.reference.is_some() { "tool" } else { "" };
        let tool = match self.pose(line, &self.tool.clone(), label, &bl) {
            Ok(p) => p,
            Err(e) => return Row::Error(e),
        };
        let reference = match self.reference.clone() {
            None => None,
            Some(r) => match self.pose(line, &r, "reference", &bl) {
                Ok(p) => Some(p),
                Err(e) => return Row::Error(e),
            },
        };
        let pose = match (&tool, &reference) {
            (Ok(_), Some(Err(s))) => Err(s.clone()),
            _ => tool,
        };
        Row::Pose {
            time: None,
            pose,
            reference,
        }
    }
}

/// The header line and the first data row, with the tools that row names.
struct Head {
    /// The first data row: where the data starts.
    span: Span,
    /// `(normalised port handle, tool info)` of each tool block.
    tools: Vec<(String, String)>,
    /// The layout of an NDI ToolBox export (`None`: the Combined API's).
    toolbox: Option<ToolboxHead>,
}

impl Head {
    /// Reads the header and the first row (which names the tools present).
    fn read(src: Source<'_>) -> Result<Head, ReadError> {
        let display = src.file;
        let mut lines = FileLines::open(src.path, display)?;
        let mut header: Option<usize> = None;
        let mut fields = Vec::new();
        loop {
            let (offset, no) = (lines.offset(), lines.line_no() + 1);
            let Some(line) = lines.next_line()? else {
                break;
            };
            let t = trim(line);
            if t.is_empty() {
                continue;
            }
            if header.is_none() {
                if let Some(head) = ToolboxHead::parse(t, display, no)? {
                    return head.finish(lines, display, no);
                }
                let text = String::from_utf8_lossy(t);
                if !(text.contains("Q0") && text.contains("Tx")) {
                    return Err(ReadError::header(
                        display,
                        Some(no),
                        "the header lacks the NDI columns (#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,...)",
                    ));
                }
                header = Some(no);
                continue;
            }
            if t[0] == b'#' {
                continue;
            }
            split(line, Delim::Byte(b','), usize::MAX, &mut fields);
            let bl = blocks(line, &fields).map_err(|m| Problem::Syntax(m).at(display, no))?;
            let cell = |i: usize| {
                String::from_utf8_lossy(trim(&line[fields[i].0..fields[i].1])).into_owned()
            };
            let tools = bl
                .iter()
                .map(|b| (norm_port(&cell(b.start + 2)), cell(b.start)))
                .collect();
            let span = Span {
                start: offset,
                end: None,
                first_line: no,
            };
            return Ok(Head {
                span,
                tools,
                toolbox: None,
            });
        }
        Err(match header {
            None => ReadError::Empty {
                file: display.to_string(),
                format: Format::of(&Ndi),
            },
            Some(line) => ReadError::header(
                display,
                Some(line),
                "the header is not followed by any data row",
            ),
        })
    }
}

impl Tools for Head {
    /// The tools by port handle, with their tool info.
    fn candidates(&self) -> Vec<Candidate> {
        let sep = if self.toolbox.is_some() { " " } else { ":" };
        self.tools
            .iter()
            .map(|(port, info)| Candidate {
                tool: ToolName::new(format!("Port{sep}{port}"), Some(info.clone())),
                rank: 0,
            })
            .collect()
    }

    /// A tool given by port handle (`Port:01`, `1`), by its whole tool info, or by a word
    /// of it (part number, serial number with or without `s/n:`).
    fn find(&self, want: &str) -> Result<usize, NoMatch> {
        let np = norm_port(want);
        let w = want.trim();
        let word = |tok: &str| {
            tok.eq_ignore_ascii_case(w)
                || tok
                    .strip_prefix("s/n:")
                    .is_some_and(|sn| sn.eq_ignore_ascii_case(w))
        };
        let tools = &self.tools;
        tools
            .iter()
            .position(|(p, _)| *p == np)
            .or_else(|| {
                tools
                    .iter()
                    .position(|(_, info)| info.eq_ignore_ascii_case(w))
            })
            .or_else(|| {
                tools
                    .iter()
                    .position(|(_, info)| info.split_whitespace().any(word))
            })
            .ok_or(NoMatch::Absent)
    }

    fn line(&self) -> Option<usize> {
        Some(self.span.first_line)
    }
}

/// NDI CSV exports.
pub(crate) struct Ndi;

impl FormatInfo for Ndi {
    fn name(&self) -> &'static str {
        "ndi"
    }

    fn description(&self) -> &'static str {
        "NDI Combined API / NDI Track CSV export"
    }

    fn reads_reference(&self) -> bool {
        true
    }
}

impl PoseFormat for Ndi {
    fn detect(&self, probe: &Probe<'_>) -> Option<Confidence> {
        let yes = probe.starts_with(b"#Tools")
            || ((probe.starts_with(b"Tools,") || probe.starts_with(b"Tools\t"))
                && (probe.contains(b"Q0") || probe.contains(b"Port ")))
            || (probe.contains(b"ToolInfo") && probe.contains(b"PortHandle"));
        yes.then_some(Confidence::Content)
    }

    fn tools(&self, src: Source<'_>, _opts: &ReadOptions) -> Result<Vec<ToolName>, ReadError> {
        Ok(Head::read(src)?.names())
    }

    /// Reads the header and the first row (to learn the tools present), and chooses the
    /// tool (and reference).
    fn open(&self, src: Source<'_>, opts: &ReadOptions) -> Result<Opened, ReadError> {
        let head = Head::read(src)?;
        let choice = head.choose(src.file, opts)?;
        let (tool, info) = head.tools[choice.tool].clone();
        let reference = choice.reference.map(|r| head.tools[r].0.clone());
        if let Some(tb) = head.toolbox {
            let mut description = format!(
                "NDI ToolBox {}, tool Port {tool}",
                if tb.delim == Delim::Byte(b'\t') {
                    "TSV"
                } else {
                    "CSV"
                }
            );
            if !info.is_empty() {
                description.push_str(&format!(" ({info})"));
            }
            if let Some(r) = &reference {
                description.push_str(&format!(", reference Port {r}"));
            }
            let has_time = tb.cols.time.is_some();
            let layout = ToolboxLayout {
                delim: tb.delim,
                cols: tb.cols,
                tool,
                reference,
                fields: Vec::new(),
                ports: Vec::new(),
            };
            return Ok(Opened {
                plan: LinePlan::boxed(head.span, layout),
                units: Some("mm".into()),
                description,
                has_time,
            });
        }
        let mut description = format!("NDI CSV, tool Port:{tool}");
        if !info.is_empty() {
            description.push_str(&format!(" ({info})"));
        }
        if let Some(r) = &reference {
            description.push_str(&format!(", reference Port:{r}"));
        }
        let layout = NdiLayout {
            tool,
            reference,
            fields: Vec::new(),
        };
        Ok(Opened {
            plan: LinePlan::boxed(head.span, layout),
            units: Some("mm".into()),
            description,
            has_time: false,
        })
    }
}

// ---------------------------------------------------------------- NDI ToolBox

/// The port id and the tool info of a ToolBox `Port N: <tool>  s/n:<serial>` cell
/// (`("2", "NDI 8700339 s/n:34801403")`), or `None` for any other cell.
fn toolbox_port(cell: &[u8]) -> Option<(String, String)> {
    let t = std::str::from_utf8(trim(cell)).ok()?;
    let t = t.trim_matches('"').trim();
    let rest = t.get(..4).filter(|p| p.eq_ignore_ascii_case("port"))?;
    let rest = &t[rest.len()..];
    if !rest.starts_with([' ', '\t']) {
        return None;
    }
    let (id, info) = rest.trim_start().split_once(':')?;
    let id = id.trim();
    if id.is_empty() || id.contains(char::is_whitespace) {
        return None;
    }
    let info = info.split_whitespace().collect::<Vec<_>>().join(" ");
    Some((norm_port(id), info))
}

/// Offsets of a ToolBox block's columns from its `Port` cell.
#[derive(Clone, Debug)]
struct BlockCols {
    time: Option<usize>,
    state: usize,
    /// `Q0, Qx, Qy, Qz` (scalar first, by name).
    q: [usize; 4],
    t: [usize; 3],
    markers: Option<usize>,
    /// Cells from the `Port` cell through the last named column (before the markers).
    len: usize,
}

impl BlockCols {
    /// From the header's first block, `names[0]` its `Port` cell.
    fn from_header(names: &[String]) -> Result<BlockCols, String> {
        let mut found: BTreeMap<&'static str, usize> = BTreeMap::new();
        for (k, n) in names.iter().enumerate().skip(1) {
            let key = match n.to_ascii_lowercase().as_str() {
                "state" => "state",
                "q0" | "qw" | "qs" => "q0",
                "qx" => "qx",
                "qy" => "qy",
                "qz" => "qz",
                "tx" => "tx",
                "ty" => "ty",
                "tz" => "tz",
                "markers" => "markers",
                x if x.starts_with("time") => "time",
                _ => continue,
            };
            found.entry(key).or_insert(k);
            if key == "markers" {
                break;
            }
        }
        let need = ["state", "q0", "qx", "qy", "qz", "tx", "ty", "tz"];
        let missing: Vec<&str> = need
            .iter()
            .filter(|k| !found.contains_key(*k))
            .map(|k| match *k {
                "state" => "State",
                "q0" => "Q0",
                "qx" => "Qx",
                "qy" => "Qy",
                "qz" => "Qz",
                "tx" => "Tx",
                "ty" => "Ty",
                _ => "Tz",
            })
            .collect();
        if !missing.is_empty() {
            return Err(format!(
                "the first tool block of the header lacks the column(s) {}",
                missing.join(", ")
            ));
        }
        let len = found.values().max().copied().unwrap_or(0) + 1;
        Ok(BlockCols {
            time: found.get("time").copied(),
            state: found["state"],
            q: [found["q0"], found["qx"], found["qy"], found["qz"]],
            t: [found["tx"], found["ty"], found["tz"]],
            markers: found.get("markers").copied(),
            len,
        })
    }
}

/// The header of a ToolBox export.
struct ToolboxHead {
    delim: Delim,
    cols: BlockCols,
    tools: Vec<(String, String)>,
}

impl ToolboxHead {
    /// The header line `t` (line `no`) as a ToolBox header: `Tools` then a `Port` cell.
    /// `Ok(None)` when it is another layout.
    fn parse(t: &[u8], display: &str, no: usize) -> Result<Option<ToolboxHead>, ReadError> {
        let delim = if t.starts_with(b"Tools\t") {
            Delim::Byte(b'\t')
        } else if t.starts_with(b"Tools,") {
            Delim::Byte(b',')
        } else {
            return Ok(None);
        };
        let names = cells(t, delim);
        if names
            .get(1)
            .and_then(|c| toolbox_port(c.as_bytes()))
            .is_none()
        {
            return Ok(None);
        }
        let ports: Vec<usize> = (1..names.len())
            .filter(|&i| toolbox_port(names[i].as_bytes()).is_some())
            .collect();
        let end = ports.get(1).copied().unwrap_or(names.len());
        let cols = BlockCols::from_header(&names[1..end])
            .map_err(|problem| ReadError::header(display, Some(no), problem))?;
        let mut tools: Vec<(String, String)> = Vec::new();
        for &i in &ports {
            let tool = toolbox_port(names[i].as_bytes()).expect("a port cell");
            if tools.iter().any(|(p, _)| *p == tool.0) {
                return Err(ReadError::header(
                    display,
                    Some(no),
                    format!("port {} is named twice in the header", tool.0),
                ));
            }
            tools.push(tool);
        }
        Ok(Some(ToolboxHead { delim, cols, tools }))
    }

    /// Finds the first data row after the header (line `header`).
    fn finish(
        self,
        mut lines: FileLines<'_>,
        display: &str,
        header: usize,
    ) -> Result<Head, ReadError> {
        loop {
            let (offset, no) = (lines.offset(), lines.line_no() + 1);
            let Some(line) = lines.next_line()? else {
                return Err(ReadError::header(
                    display,
                    Some(header),
                    "the header is not followed by any data row",
                ));
            };
            let t = trim(line);
            if t.is_empty() || t[0] == b'#' {
                continue;
            }
            return Ok(Head {
                span: Span {
                    start: offset,
                    end: None,
                    first_line: no,
                },
                tools: self.tools.clone(),
                toolbox: Some(self),
            });
        }
    }
}

/// The row reader of a ToolBox export: the tool (and reference) by port id.
#[derive(Clone)]
pub(crate) struct ToolboxLayout {
    delim: Delim,
    cols: BlockCols,
    tool: String,
    reference: Option<String>,
    fields: Vec<(usize, usize)>,
    /// Cell indices of this row's `Port` cells, with their port ids.
    ports: Vec<(usize, String)>,
}

impl ToolboxLayout {
    fn cell<'l>(&self, line: &'l [u8], i: usize) -> &'l [u8] {
        let (a, b) = self.fields[i];
        trim(&line[a..b])
    }

    /// The pose of port `want` in this row, `label` naming it in messages.
    fn pose<F: Frame>(
        &self,
        line: &[u8],
        want: &str,
        label: &str,
    ) -> Result<Result<Pose<F, Tracker>, SkipReason>, Problem> {
        let name = || (!label.is_empty()).then(|| label.to_string());
        let Some(k) = self.ports.iter().position(|(_, p)| p == want) else {
            return Ok(Err(SkipReason::Missing {
                tool: Some(format!("Port {want}")),
            }));
        };
        let start = self.ports[k].0;
        let end = self
            .ports
            .get(k + 1)
            .map(|p| p.0)
            .unwrap_or(self.fields.len());
        let c = &self.cols;
        if end - start < c.len {
            return Err(Problem::Syntax(format!(
                "the block of Port {want} ends after {} of its {} cells: is the line truncated?",
                end - start,
                c.len
            )));
        }
        if let Some(m) = c.markers {
            let mc = self.cell(line, start + m);
            let count: usize = std::str::from_utf8(mc)
                .ok()
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| {
                    Problem::Syntax(format!(
                        "the block of Port {want}: the marker count \"{}\" is not a whole number",
                        show(mc)
                    ))
                })?;
            let need = c.len + 4 * count;
            let last = k + 1 == self.ports.len();
            if end - start < need || (!last && end - start != need) {
                return Err(Problem::Syntax(format!(
                    "the block of Port {want} holds {} cells, but its {count} marker(s) make {need}",
                    end - start
                )));
            }
        }
        let status = self.cell(line, start + c.state);
        if !status_ok(status) {
            return Ok(Err(SkipReason::Status {
                tool: name(),
                status: show(status),
            }));
        }
        let mut v = [0.0; 7];
        let at = [c.q[0], c.q[1], c.q[2], c.q[3], c.t[0], c.t[1], c.t[2]];
        for (k, slot) in v.iter_mut().enumerate() {
            let text = self.cell(line, start + at[k]);
            *slot = crate::lines::parse_f64(text).ok_or_else(|| {
                let column = start + at[k] + 1;
                let col = ["Q0", "Qx", "Qy", "Qz", "Tx", "Ty", "Tz"][k];
                Problem::NotANumber {
                    field: format!("{col} (column {column}) of Port {want}"),
                    text: show(text),
                }
            })?;
        }
        Pose::from_quaternion([v[4], v[5], v[6]], [v[0], v[1], v[2], v[3]])
            .map(Ok)
            .map_err(|error| Problem::InvalidPose {
                subject: Some(label.to_string()).filter(|l| !l.is_empty()),
                error,
            })
    }
}

impl RowParser for ToolboxLayout {
    fn parse(&mut self, line: &[u8]) -> Row {
        let t = trim(line);
        if t.is_empty() || t[0] == b'#' || t.starts_with(b"Tools") {
            return Row::Ignore;
        }
        let mut fields = std::mem::take(&mut self.fields);
        split(line, self.delim, usize::MAX, &mut fields);
        self.fields = fields;
        let first = self.cell(line, 0);
        let Some(n) = std::str::from_utf8(first)
            .ok()
            .and_then(|s| s.parse::<usize>().ok())
        else {
            return Row::Error(Problem::Syntax(format!(
                "the first cell \"{}\" should be the number of tools",
                show(first)
            )));
        };
        let mut ports = std::mem::take(&mut self.ports);
        ports.clear();
        for i in 1..self.fields.len() {
            let c = self.cell(line, i);
            if c.len() > 5 && c[..4].eq_ignore_ascii_case(b"port") {
                if let Some((id, _)) = toolbox_port(c) {
                    ports.push((i, id));
                }
            }
        }
        self.ports = ports;
        if self.ports.len() != n {
            return Row::Error(Problem::Syntax(format!(
                "the row says {n} tool(s) but holds {} \"Port N: ...\" block(s): is the line truncated?",
                self.ports.len()
            )));
        }
        for (k, (start, port)) in self.ports.iter().enumerate() {
            let end = self.ports.get(k + 1).map_or(self.fields.len(), |p| p.0);
            if end - start < self.cols.len {
                return Row::Error(Problem::Syntax(format!(
                    "the block of Port {port} ends after {} of its {} cells: is the line truncated?",
                    end - start,
                    self.cols.len
                )));
            }
        }
        let label = if self.reference.is_some() { "tool" } else { "" };
        let tool = match self.pose(line, &self.tool, label) {
            Ok(p) => p,
            Err(e) => return Row::Error(e),
        };
        let reference = match &self.reference {
            None => None,
            Some(r) => match self.pose(line, r, "reference") {
                Ok(p) => Some(p),
                Err(e) => return Row::Error(e),
            },
        };
        let time = self.cols.time.and_then(|tc| {
            let k = self.ports.iter().position(|(_, p)| *p == self.tool)?;
            let i = self.ports[k].0 + tc;
            (i < self.fields.len())
                .then(|| crate::lines::parse_f64(self.cell(line, i)))
                .flatten()
        });
        let pose = match (&tool, &reference) {
            (Ok(_), Some(Err(s))) => Err(s.clone()),
            _ => tool,
        };
        Row::Pose {
            time,
            pose,
            reference,
        }
    }
}
