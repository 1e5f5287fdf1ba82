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

use crate::lines::{show, trim, LineReader, Row, RowParser, Span};
use crate::table::{split, status_ok, Delim};
use crate::{ReadError, ReadOptions};
use pivotcal_core::SkipReason;
use pivotcal_core::{Frame, Pose, Tracker};
use std::path::Path;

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
    ) -> Result<Result<Pose<F, Tracker>, SkipReason>, String> {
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
                tool: (!label.is_empty()).then(|| label.trim_end_matches(": ").to_string()),
                status: show(status),
            }));
        }
        let mut v = [0.0; 7];
        for (k, slot) in v.iter_mut().enumerate() {
            let c = cell(b.start + 5 + k);
            *slot = crate::lines::parse_f64(c).ok_or_else(|| {
                let name = ["Q0", "Qx", "Qy", "Qz", "Tx", "Ty", "Tz"][k];
                format!(
                    "{label}\"{}\" in {name} (column {}) is not a number",
                    show(c),
                    b.start + 6 + k
                )
            })?;
        }
        Pose::from_quaternion([v[4], v[5], v[6]], [v[0], v[1], v[2], v[3]])
            .map(Ok)
            .map_err(|e| format!("{label}{e}"))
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
            Err(e) => return Row::Error(e),
        };
        let label = if self.reference.is_some() {
            "tool: "
        } else {
            ""
        };
        let tool = match self.pose(line, &self.tool.clone(), label, &bl) {
            Ok(p) => p,
            Err(e) => return Row::Error(e),
        };
        let reference = match self.reference.clone() {
            None => None,
            Some(r) => match self.pose(line, &r, "reference: ", &bl) {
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

/// Reads the header and the first row (to learn the tools present).
pub(crate) fn open(
    path: &Path,
    display: &str,
    opts: &ReadOptions,
) -> Result<(NdiLayout, Span, String), ReadError> {
    let err = |line: Option<usize>, m: String| ReadError {
        file: display.to_string(),
        line,
        message: m,
    };
    let io_err = |e: std::io::Error| err(None, format!("cannot read: {e}"));
    let mut reader = LineReader::open(path, 0, None, 1).map_err(io_err)?;
    let mut header: Option<usize> = None;
    let mut span = None;
    let mut tools: Vec<(String, String)> = Vec::new();
    let mut fields = Vec::new();
    loop {
        let offset = reader.offset();
        let no = reader.line_no() + 1;
        let Some(line) = reader.next_line().map_err(io_err)? else {
            break;
        };
        let t = trim(line);
        if t.is_empty() {
            continue;
        }
        if header.is_none() {
            let text = String::from_utf8_lossy(t);
            if !(text.contains("Q0") && text.contains("Tx")) {
                return Err(err(
                    Some(no),
                    "the header lacks the NDI columns (#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,...)"
                        .into(),
                ));
            }
            header = Some(no);
            continue;
        }
        if t[0] == b'#' {
            continue;
        }
        split(line, Delim::Byte(b','), usize::MAX, &mut fields);
        let bl = blocks(line, &fields).map_err(|m| err(Some(no), m))?;
        for b in &bl {
            let cell = |i: usize| {
                String::from_utf8_lossy(trim(&line[fields[i].0..fields[i].1])).into_owned()
            };
            tools.push((norm_port(&cell(b.start + 2)), cell(b.start)));
        }
        span = Some(Span {
            start: offset,
            end: None,
            first_line: no,
        });
        break;
    }
    let header_line = header.ok_or_else(|| {
        err(
            None,
            "the file is empty: expected the NDI header #Tools,ToolInfo,...".into(),
        )
    })?;
    let span = span.ok_or_else(|| {
        err(
            Some(header_line),
            "the header is not followed by any data row".into(),
        )
    })?;
    let list = || {
        tools
            .iter()
            .map(|(p, info)| {
                if info.is_empty() {
                    format!("Port:{p}")
                } else {
                    format!("Port:{p} ({info})")
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let find = |want: &str, what: &str| -> Result<String, ReadError> {
        let np = norm_port(want);
        tools
            .iter()
            .find(|(p, _)| *p == np)
            .or_else(|| tools.iter().find(|(_, info)| info.eq_ignore_ascii_case(want.trim())))
            .or_else(|| {
                // A whole word of the tool info: the part number or the serial number.
                let w = want.trim();
                tools.iter().find(|(_, info)| {
                    info.split_whitespace()
                        .any(|tok| tok.eq_ignore_ascii_case(w) || tok.strip_prefix("s/n:").is_some_and(|sn| sn.eq_ignore_ascii_case(w)))
                })
            })
            .map(|(p, _)| p.clone())
            .ok_or_else(|| err(Some(span.first_line), format!("no {what} \"{want}\" in this file (by port handle or tool info); tools present: {}", list())))
    };
    let reference = opts
        .reference
        .as_deref()
        .map(|r| find(r, "reference tool"))
        .transpose()?;
    let tool = match &opts.tool {
        Some(t) => find(t, "tool")?,
        None => {
            let rest: Vec<&(String, String)> = tools
                .iter()
                .filter(|(p, _)| Some(p) != reference.as_ref())
                .collect();
            match rest.as_slice() {
                [one] => one.0.clone(),
                [] => return Err(err(Some(span.first_line), "no tool besides the reference in this file".into())),
                _ => {
                    return Err(err(
                        Some(span.first_line),
                        format!("the file has several tools: {}; pick one with --tool PORT or --tool TOOLINFO", list()),
                    ))
                }
            }
        }
    };
    if reference.as_ref() == Some(&tool) {
        return Err(err(
            Some(span.first_line),
            format!("the tool and the reference are the same port ({tool})"),
        ));
    }
    let info = tools
        .iter()
        .find(|(p, _)| *p == tool)
        .map(|(_, i)| i.clone())
        .unwrap_or_default();
    let mut description = format!("NDI CSV, tool Port:{tool}");
    if !info.is_empty() {
        description.push_str(&format!(" ({info})"));
    }
    if let Some(r) = &reference {
        description.push_str(&format!(", reference Port:{r}"));
    }
    Ok((
        NdiLayout {
            tool,
            reference,
            fields: Vec::new(),
        },
        span,
        description,
    ))
}
