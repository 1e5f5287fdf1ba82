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

use crate::error::Problem;
use crate::format::{Confidence, Opened, PoseFormat, Probe, Source};
use crate::lines::{show, trim, FileLines, LinePlan, Row, RowParser, Span};
use crate::table::{split, status_ok, Delim};
use crate::tools::{Candidate, NoMatch, ToolName, Tools};
use crate::{Format, ReadError, ReadOptions};
use pivotcal_core::SkipReason;
use pivotcal_core::{Frame, Pose, Tracker};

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

/// `Port:01` / `01` / `1` -> `1`; other handles lower-cased.
fn norm_port(s: &str) -> String {
    let s = s.trim();
    let s = if s.len() >= 5 && s[..5].eq_ignore_ascii_case("port:") {
        &s[5..]
    } else {
        s
    };
    let s = s.trim().to_ascii_lowercase();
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
    let mut out = Vec::with_capacity(n);
    let mut at = 1;
    for k in 0..n {
        if at + BLOCK > f.len() {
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
        at += BLOCK + 4 * markers;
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
            return Ok(Head { span, tools });
        }
        Err(match header {
            None => ReadError::Empty {
                file: display.to_string(),
                format: Format::NDI,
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
        self.tools
            .iter()
            .map(|(port, info)| Candidate {
                tool: ToolName::new(format!("Port:{port}"), Some(info.clone())),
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

impl PoseFormat for Ndi {
    fn name(&self) -> &'static str {
        "ndi"
    }

    fn description(&self) -> &'static str {
        "NDI Combined API / NDI Track CSV export"
    }

    fn reads_reference(&self) -> bool {
        true
    }

    fn detect(&self, probe: &Probe<'_>) -> Option<Confidence> {
        let yes = probe.starts_with(b"#Tools")
            || (probe.starts_with(b"Tools,") && probe.contains(b"Q0"))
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
