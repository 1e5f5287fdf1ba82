//! The `table` format: delimited text tables with a header naming the columns (or
//! headerless rows of 12 or 16 numbers), read through the delimited-row engine
//! ([`crate::delimited`]).

use crate::columns::{Header, PoseCols};
use crate::delimited::{cells, split, Delim, RowLayout, TimeCol};
use crate::format::{Format, FormatInfo};
use crate::lines::{parse_f64, trim, FileLines, LinePlan, Span};
use crate::reader::{Confidence, Opened, PoseFormat, Probe, Source};
use crate::tools::Tools;
use crate::{ReadError, ReadOptions, ToolName};

fn numeric_count(line: &[u8], delim: Delim) -> Option<usize> {
    let mut ranges = Vec::new();
    split(line, delim, usize::MAX, &mut ranges);
    while ranges.len() > 1
        && ranges
            .last()
            .is_some_and(|&(a, b)| trim(&line[a..b]).is_empty())
    {
        ranges.pop();
    }
    if ranges.is_empty() {
        return None;
    }
    let decimal_comma = delim == Delim::Byte(b';');
    for &(a, b) in &ranges {
        let cell = &line[a..b];
        if parse_f64(cell).is_none() {
            let fixed: Vec<u8> = cell
                .iter()
                .map(|&c| if decimal_comma && c == b',' { b'.' } else { c })
                .collect();
            if !decimal_comma || parse_f64(&fixed).is_none() {
                return None;
            }
        }
    }
    Some(ranges.len())
}

/// The first line that is not blank or a `#` comment.
struct FirstLine {
    text: Vec<u8>,
    /// Its number, the offset of its start and of the line after it.
    no: usize,
    offset: u64,
    after: u64,
    /// The last comment before it, without its `#`s.
    comment: Option<String>,
}

impl FirstLine {
    /// Reads up to the first line that is not blank or a comment; `None` when there is none.
    fn read(lines: &mut FileLines<'_>) -> Result<Option<FirstLine>, ReadError> {
        let mut comment = None;
        loop {
            let offset = lines.offset();
            let Some(line) = lines.next_line()? else {
                return Ok(None);
            };
            let t = trim(line);
            if t.is_empty() {
                continue;
            }
            if t[0] == b'#' {
                let text = String::from_utf8_lossy(&t[1..]);
                comment = Some(text.trim_start_matches('#').trim().to_string());
                continue;
            }
            let text = line.to_vec();
            return Ok(Some(FirstLine {
                text,
                no: lines.line_no(),
                offset,
                after: lines.offset(),
                comment,
            }));
        }
    }

    /// The data from this line on.
    fn span_from(&self) -> Span {
        Span {
            start: self.offset,
            end: None,
            first_line: self.no,
        }
    }

    /// The data after this line (it is a header).
    fn span_after(&self) -> Span {
        Span {
            start: self.after,
            end: None,
            first_line: self.no + 1,
        }
    }
}

/// Column names for headerless rows of `n` numbers: a header written as a comment
/// (`# timestamp tx ty tz qx qy qz qw`) that names a pose in as many cells, else matrix
/// elements for 12 or 16 numbers.
fn headerless_names(first: &FirstLine, n: usize, file: &str) -> Result<Vec<String>, ReadError> {
    if let Some(c) = &first.comment {
        let cells = cells(c.as_bytes(), Delim::detect(c.as_bytes()));
        if cells.len() == n && Header::parse(&cells).is_ok_and(|h| h.no_pose().is_none()) {
            return Ok(cells);
        }
    }
    let rows = match n {
        16 => 4,
        12 => 3,
        _ => {
            return Err(ReadError::NeedColumnNames {
                file: file.to_string(),
                line: first.no,
                numbers: n,
            })
        }
    };
    Ok((0..rows)
        .flat_map(|r| (0..4).map(move |c| format!("m{r}{c}")))
        .collect())
}

/// What a table's first lines say.
struct Head {
    delim: Delim,
    /// The header (with its line, where the file has one and it is used).
    header: Header,
    /// The data.
    span: Span,
}

impl Head {
    /// Reads the header of a table: skips blank lines and `#` comments, then takes the
    /// first line as the header unless it is all numbers. [`ReadOptions::columns`], when
    /// given, is the header, and replaces a header line of the file.
    fn read(src: Source<'_>, opts: &ReadOptions) -> Result<Head, ReadError> {
        let file = src.file;
        let mut lines = FileLines::open(src.path, file)?;
        let Some(first) = FirstLine::read(&mut lines)? else {
            return Err(ReadError::Empty {
                file: file.to_string(),
                format: Format::of(&Table),
            });
        };
        let delim = Delim::detect(&first.text);
        let numeric = numeric_count(&first.text, delim);
        let (cells, span, line) = match (&opts.columns, numeric) {
            (Some(cols), Some(_)) => (trimmed(cols), first.span_from(), None),
            (Some(cols), None) => (trimmed(cols), first.span_after(), None),
            (None, None) => (
                cells(&first.text, delim),
                first.span_after(),
                Some(first.no),
            ),
            (None, Some(n)) => (headerless_names(&first, n, file)?, first.span_from(), None),
        };
        let header_error = |problem: String| match opts.columns {
            Some(_) => ReadError::ColumnNames {
                file: file.to_string(),
                problem,
            },
            None => ReadError::header(file, line, problem),
        };
        let mut header = Header::parse(&cells).map_err(header_error)?;
        if let Some(problem) = header.no_pose() {
            return Err(header_error(problem));
        }
        header.line = line;
        Ok(Head {
            delim,
            header,
            span,
        })
    }
}

/// Delimited text tables.
pub(crate) struct Table;

impl FormatInfo for Table {
    fn name(&self) -> &'static str {
        "table"
    }

    fn aliases(&self) -> &'static [&'static str] {
        &["csv", "txt", "tsv"]
    }

    fn description(&self) -> &'static str {
        "delimited text table with a header, or headerless rows of a 3x4 or 4x4 matrix"
    }

    fn reads_reference(&self) -> bool {
        true
    }

    fn takes_column_names(&self) -> bool {
        true
    }
}

impl PoseFormat for Table {
    /// Any file no other format recognises.
    fn detect(&self, _probe: &Probe<'_>) -> Option<Confidence> {
        Some(Confidence::Fallback)
    }

    fn tools(&self, src: Source<'_>, opts: &ReadOptions) -> Result<Vec<ToolName>, ReadError> {
        Ok(Head::read(src, opts)?.header.names())
    }

    fn open(&self, src: Source<'_>, opts: &ReadOptions) -> Result<Opened, ReadError> {
        let Head {
            delim,
            header,
            span,
        } = Head::read(src, opts)?;
        let (tool, tool_cols, ref_cols) = header.pick(src.file, opts)?;
        let unit_error = |problem: String| match opts.columns {
            Some(_) => ReadError::ColumnNames {
                file: src.file.to_string(),
                problem,
            },
            None => ReadError::header(src.file, header.line, problem),
        };
        let mut units = header.length_unit(&tool_cols).map_err(unit_error)?;
        if let Some(r) = &ref_cols {
            match (units, header.length_unit(r).map_err(unit_error)?) {
                (Some(a), Some(b)) if a != b => {
                    return Err(unit_error(format!(
                        "the tool's positions are in {a} and the reference's in {b}"
                    )))
                }
                (None, b) => units = b,
                _ => {}
            }
        }
        let time = header.time(&tool).map(|index| TimeCol {
            index,
            fallback: None,
            scale: header.time_scale(index),
        });
        let has_time = time.is_some();
        let kind = match &tool_cols.pose {
            PoseCols::Quat { .. } => "position + quaternion",
            PoseCols::Matrix(m) if m.len() == 16 => "4x4 matrix",
            PoseCols::Matrix(_) => "3x4 matrix",
        };
        let mut description = format!("{} table, {kind}", delim.describe());
        if !tool.is_empty() {
            description.push_str(&format!(", tool \"{tool}\""));
        }
        if let Some(r) = &opts.reference {
            description.push_str(&format!(", reference \"{r}\""));
        }
        if header.line.is_none() && opts.columns.is_none() {
            description.push_str(", no header");
        }
        let tool_label = match opts.reference {
            Some(_) => "tool".to_string(),
            None => String::new(),
        };
        let layout = RowLayout::new(
            delim,
            tool_cols,
            ref_cols,
            time,
            header.names,
            tool_label,
            "reference".into(),
        );
        Ok(Opened {
            plan: LinePlan::boxed(span, layout),
            units: units.map(str::to_string),
            description,
            has_time,
        })
    }
}

fn trimmed(names: &[String]) -> Vec<String> {
    names.iter().map(|c| c.trim().to_string()).collect()
}
