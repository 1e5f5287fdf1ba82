//! PLUS / IGSIO sequence metafile (`.mha`, `.igs.mha`, `.seq.mha`, `.mhd`) and its NRRD
//! variant (`.igs.nrrd`, fields written `key:=value`).
//!
//! The text header holds per-frame fields:
//!
//! ```text
//! Seq_Frame0000_StylusToTrackerTransform = 1 0 0 10.5 0 1 0 -3 0 0 1 -1500 0 0 0 1
//! Seq_Frame0000_StylusToTrackerTransformStatus = OK
//! Seq_Frame0000_Timestamp = 12.345
//! ```
//!
//! Transforms are row-major 4x4 in mm. Reading stops at `ElementDataFile` (MetaIO: the
//! image data follows) or at the blank line ending an NRRD header. Frames are emitted as
//! soon as the next frame's first field is seen, so memory is O(1) in the frame count.

use crate::error::Problem;
use crate::format::FormatInfo;
use crate::lines::{show, trim, FileLines, LineReader};
use crate::reader::{Confidence, Opened, Plan, PoseFormat, Probe, Source};
use crate::record::ToolName;
use crate::tools::{Candidate, NoMatch, Tools};
use crate::{PoseRecord, ReadError, ReadOptions, RecordIter};
use pivotcal_core::SkipReason;
use pivotcal_core::{Frame, Pose, Tracker};

/// A header line split into key and value.
fn key_value(line: &[u8]) -> Option<(&[u8], &[u8])> {
    let eq = memchr::memchr(b'=', line)?;
    let mut key = trim(&line[..eq]);
    if let [k @ .., b':'] = key {
        key = trim(k);
    }
    Some((key, trim(&line[eq + 1..])))
}

/// `Seq_Frame0012_StylusToTrackerTransform` -> `(12, "StylusToTrackerTransform")`.
fn frame_field(key: &[u8]) -> Option<(usize, &[u8])> {
    let rest = key.strip_prefix(b"Seq_Frame")?;
    let us = memchr::memchr(b'_', rest)?;
    let digits = &rest[..us];
    if digits.is_empty() || digits.len() > 12 || !digits.iter().all(u8::is_ascii_digit) {
        return None;
    }
    let n = std::str::from_utf8(digits).ok()?.parse().ok()?;
    Some((n, &rest[us + 1..]))
}

fn is_end(key: &[u8]) -> bool {
    key.eq_ignore_ascii_case(b"ElementDataFile")
}

/// Which transforms to read, chosen when the file is opened.
#[derive(Clone)]
pub(crate) struct PlusPlan {
    tool: String,
    reference: Option<String>,
    nrrd: bool,
    tools: Vec<String>,
}

impl PlusPlan {
    fn description(&self) -> String {
        let mut d = format!(
            "PLUS sequence {}, {}",
            if self.nrrd { "NRRD" } else { "metafile" },
            self.tool
        );
        if let Some(r) = &self.reference {
            d.push_str(&format!(", reference {r}"));
        }
        if self.tools.len() > 1 {
            d.push_str(&format!(" (transforms in file: {})", self.tools.join(", ")));
        }
        d
    }
}

/// Frames span several lines, so a sequence file is read in one part.
impl Plan for PlusPlan {
    fn records(&self, src: Source<'_>) -> Result<RecordIter, ReadError> {
        let display = src.file;
        let reader = LineReader::open(src.path, 0, None, 1)
            .map_err(|e| ReadError::read(display, None, &e))?;
        Ok(Box::new(PlusRecords {
            reader: Some(reader),
            file: display.to_string(),
            tool_key: format!("{}Transform", self.tool).into_bytes(),
            tool_status_key: format!("{}TransformStatus", self.tool).into_bytes(),
            ref_key: self
                .reference
                .as_ref()
                .map(|r| format!("{r}Transform").into_bytes()),
            ref_status_key: self
                .reference
                .as_ref()
                .map(|r| format!("{r}TransformStatus").into_bytes()),
            tool: self.tool.clone(),
            reference: self.reference.clone(),
            nrrd: self.nrrd,
            current: None,
            last_frame: None,
            index: 0,
            seen_header_line: false,
            line: Vec::new(),
        }))
    }
}

/// Fields of one frame gathered so far.
#[derive(Default)]
struct FrameAcc {
    number: usize,
    first_line: usize,
    tool: Option<(usize, [f64; 16], usize)>,
    tool_status: Option<String>,
    reference: Option<(usize, [f64; 16], usize)>,
    reference_status: Option<String>,
    time: Option<f64>,
}

/// Streams the frames of a sequence file.
pub(crate) struct PlusRecords {
    reader: Option<LineReader>,
    file: String,
    tool_key: Vec<u8>,
    tool_status_key: Vec<u8>,
    ref_key: Option<Vec<u8>>,
    ref_status_key: Option<Vec<u8>>,
    tool: String,
    reference: Option<String>,
    nrrd: bool,
    current: Option<FrameAcc>,
    last_frame: Option<usize>,
    index: usize,
    seen_header_line: bool,
    /// The current line, copied (frames span lines; PLUS files are small).
    line: Vec<u8>,
}

/// The 16 numbers of a transform value, and how many were found; else the text that is
/// not a number.
fn parse_matrix(v: &[u8]) -> Result<([f64; 16], usize), String> {
    let mut m = [0.0; 16];
    let mut n = 0;
    for tok in v
        .split(|&b| b == b' ' || b == b'\t')
        .filter(|t| !t.is_empty())
    {
        let x = crate::lines::parse_f64(tok).ok_or_else(|| show(tok))?;
        if n < 16 {
            m[n] = x;
        }
        n += 1;
    }
    Ok((m, n))
}

impl PlusRecords {
    /// Ends reading with `e`.
    fn fail(&mut self, e: ReadError) -> Option<Result<PoseRecord, ReadError>> {
        self.reader = None;
        self.current = None;
        Some(Err(e))
    }

    fn error(&mut self, line: usize, problem: Problem) -> Option<Result<PoseRecord, ReadError>> {
        let e = problem.at(&self.file, line);
        self.fail(e)
    }

    /// The frame being read ends a recording cut mid-write (its last line has no end of
    /// line): left out as a record that says so, and reading ends.
    fn cut(&mut self, line: usize) -> Option<Result<PoseRecord, ReadError>> {
        self.reader = None;
        self.current = None;
        let index = self.index;
        self.index += 1;
        Some(Ok(PoseRecord {
            index,
            line,
            time: None,
            pose: Err(SkipReason::CutShort { line }),
            reference: None,
        }))
    }

    /// [`Self::error`], or [`Self::cut`] for a problem on the unterminated last line.
    fn error_or_cut(
        &mut self,
        line: usize,
        problem: Problem,
        cut: bool,
    ) -> Option<Result<PoseRecord, ReadError>> {
        if cut {
            self.cut(line)
        } else {
            self.error(line, problem)
        }
    }

    fn pose_of<F: Frame>(
        name: &str,
        frame: usize,
        m: &Option<(usize, [f64; 16], usize)>,
        status: &Option<String>,
    ) -> Result<Result<Pose<F, Tracker>, SkipReason>, (usize, Problem)> {
        if let Some(s) = status {
            if !crate::delimited::status_ok(s.as_bytes()) {
                return Ok(Err(SkipReason::Status {
                    tool: Some(name.to_string()),
                    status: s.clone(),
                }));
            }
        }
        let Some((line, m, n)) = m else {
            return Ok(Err(SkipReason::Missing {
                tool: Some(name.to_string()),
            }));
        };
        if *n != 16 {
            return Err((
                *line,
                Problem::syntax(format!(
                    "frame {frame}: {name}Transform has {n} numbers; expected 16 (row-major 4x4)"
                )),
            ));
        }
        Pose::from_row_major_4x4(m).map(Ok).map_err(|error| {
            let subject = Some(format!("frame {frame} {name}Transform"));
            (*line, Problem::InvalidPose { subject, error })
        })
    }

    /// Turns a complete frame into a record.
    fn emit(&mut self, f: FrameAcc) -> Option<Result<PoseRecord, ReadError>> {
        let tool = match Self::pose_of(&self.tool, f.number, &f.tool, &f.tool_status) {
            Ok(p) => p,
            Err((line, m)) => return self.error(line, m),
        };
        let reference = match &self.reference {
            None => None,
            Some(r) => match Self::pose_of(r, f.number, &f.reference, &f.reference_status) {
                Ok(p) => Some(p),
                Err((line, m)) => return self.error(line, m),
            },
        };
        let pose = match (&tool, &reference) {
            (Ok(_), Some(Err(s))) => Err(s.clone()),
            _ => tool,
        };
        let index = self.index;
        self.index += 1;
        Some(Ok(PoseRecord {
            index,
            line: f.tool.as_ref().map_or(f.first_line, |t| t.0),
            time: f.time,
            pose,
            reference,
        }))
    }
}

impl Iterator for PlusRecords {
    type Item = Result<PoseRecord, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let reader = self.reader.as_mut()?;
            let no = reader.line_no() + 1;
            let mut buf = std::mem::take(&mut self.line);
            buf.clear();
            match reader.next_line() {
                Ok(Some(l)) => buf.extend_from_slice(l),
                Ok(None) => {
                    let cut = reader.last_line_unterminated();
                    self.reader = None;
                    let f = self.current.take()?;
                    if cut {
                        return self.cut(no - 1);
                    }
                    return self.emit(f);
                }
                Err(e) => {
                    let e = ReadError::read(&self.file, Some(no), &e);
                    return self.fail(e);
                }
            };
            let cut = reader.last_line_unterminated();
            let line = buf;
            let step = self.read_line(&line, no, cut);
            // The buffer is kept for the next line.
            self.line = line;
            if let Some(next) = step {
                return next;
            }
        }
    }
}

/// What [`Iterator::next`] returns.
type Next = Option<Result<PoseRecord, ReadError>>;

impl PlusRecords {
    /// Reads one header line `line` (number `no`; `cut` when the file ends in it
    /// without a newline): `None` to read on, or what `next` returns.
    fn read_line(&mut self, line: &[u8], no: usize, cut: bool) -> Option<Next> {
        let t = trim(line);
        if t.is_empty() {
            if self.nrrd && self.seen_header_line {
                // The blank line ends an NRRD header; binary data may follow.
                return Some(self.end_of_header());
            }
            return None;
        }
        self.seen_header_line = true;
        let (key, value) = key_value(t)?;
        if is_end(key) {
            return Some(self.end_of_header());
        }
        let (frame, field) = frame_field(key)?;
        let out = match self.start_frame(frame, no, cut) {
            Ok(out) => out,
            Err(next) => return Some(next),
        };
        if let Err(next) = self.store_field(frame, field, value, no, cut) {
            return Some(next);
        }
        out.map(|f| self.emit(f))
    }

    /// The header ended: no more lines are read, and the frame being read is the last.
    fn end_of_header(&mut self) -> Next {
        self.reader = None;
        let f = self.current.take()?;
        self.emit(f)
    }

    /// A field of frame `frame` on line `no`: where the frame number changes, starts
    /// the new frame (frame numbers only rise) and returns the one it ends.
    // The Err is `next`'s own return value, passed straight on (boxing it would
    // allocate on every error).
    #[allow(clippy::result_large_err)]
    fn start_frame(
        &mut self,
        frame: usize,
        no: usize,
        cut: bool,
    ) -> Result<Option<FrameAcc>, Next> {
        if self.current.as_ref().is_some_and(|c| c.number == frame) {
            return Ok(None);
        }
        let latest = self.current.as_ref().map(|c| c.number).or(self.last_frame);
        if let Some(latest) = latest.filter(|&l| frame < l) {
            return Err(self.error_or_cut(no, Problem::syntax(format!("frame {frame} appears after frame {latest}: frame fields must be in frame order")), cut));
        }
        let mut out = None;
        if let Some(prev) = self.current.take() {
            self.last_frame = Some(prev.number);
            out = Some(prev);
        }
        self.current = Some(FrameAcc {
            number: frame,
            first_line: no,
            ..FrameAcc::default()
        });
        Ok(out)
    }

    /// Files the value of one field of the current frame: the tool's or the
    /// reference's matrix or status, or the timestamp; other fields are ignored.
    // The Err is `next`'s own return value, passed straight on (boxing it would
    // allocate on every error).
    #[allow(clippy::result_large_err)]
    fn store_field(
        &mut self,
        frame: usize,
        field: &[u8],
        value: &[u8],
        no: usize,
        cut: bool,
    ) -> Result<(), Next> {
        let value_text = || String::from_utf8_lossy(value).trim().to_string();
        let is_tool = field == self.tool_key.as_slice();
        let is_ref = self.ref_key.as_deref() == Some(field);
        if is_tool || is_ref {
            match parse_matrix(value) {
                Ok((m, n)) => {
                    let c = self.current.as_mut().ok_or(None)?;
                    if is_tool {
                        c.tool = Some((no, m, n));
                    } else {
                        c.reference = Some((no, m, n));
                    }
                }
                Err(text) => {
                    let name = String::from_utf8_lossy(field);
                    let field = format!("{name} of frame {frame}");
                    return Err(self.error_or_cut(no, Problem::NotANumber { field, text }, cut));
                }
            }
        } else if field == self.tool_status_key.as_slice() {
            let v = value_text();
            self.current.as_mut().ok_or(None)?.tool_status = Some(v);
        } else if self.ref_status_key.as_deref() == Some(field) {
            let v = value_text();
            self.current.as_mut().ok_or(None)?.reference_status = Some(v);
        } else if field == b"Timestamp" {
            match crate::lines::parse_f64(value) {
                Some(x) => self.current.as_mut().ok_or(None)?.time = Some(x),
                None => {
                    let field = format!("Timestamp of frame {frame}");
                    let text = show(value);
                    return Err(self.error_or_cut(no, Problem::NotANumber { field, text }, cut));
                }
            }
        }
        Ok(())
    }
}

/// What the header says up to the end of the first frame.
struct Head {
    nrrd: bool,
    /// The transforms of the first frame (`StylusToTracker`), sorted.
    names: Vec<String>,
}

impl Head {
    /// Reads the header up to the end of the first frame, to learn the transforms present.
    fn read(src: Source<'_>) -> Result<Head, ReadError> {
        let display = src.file;
        let mut lines = FileLines::open(src.path, display)?;
        let mut names: Vec<String> = Vec::new();
        let mut first_frame: Option<usize> = None;
        let mut nrrd = false;
        let mut seen = false;
        loop {
            let first = lines.line_no() == 0;
            let Some(line) = lines.next_line()? else {
                break;
            };
            let t = trim(line);
            if first && t.starts_with(b"NRRD") {
                nrrd = true;
            }
            if t.is_empty() {
                if nrrd && seen {
                    break;
                }
                continue;
            }
            seen = true;
            let Some((key, _)) = key_value(t) else {
                continue;
            };
            if is_end(key) {
                break;
            }
            let Some((frame, field)) = frame_field(key) else {
                continue;
            };
            match first_frame {
                None => first_frame = Some(frame),
                Some(f) if f != frame => break,
                _ => {}
            }
            if let Some(name) = field.strip_suffix(b"Transform") {
                let name = String::from_utf8_lossy(name).into_owned();
                if !names.contains(&name) {
                    names.push(name);
                }
            }
        }
        if first_frame.is_none() {
            return Err(ReadError::header(
                display,
                None,
                "no frames: the header has no Seq_FrameNNNN_... fields (a truncated file, or not a tracked sequence)",
            ));
        }
        if names.is_empty() {
            return Err(ReadError::header(
                display,
                None,
                "the first frame has no transform (Seq_Frame0000_<Name>ToTrackerTransform)",
            ));
        }
        names.sort();
        Ok(Head { nrrd, names })
    }
}

impl Tools for Head {
    /// The transforms as tools: `StylusToTracker` is the tool `Stylus`, and is chosen
    /// by default over a transform to another frame.
    fn candidates(&self) -> Vec<Candidate> {
        self.names
            .iter()
            .map(|n| match n.strip_suffix("ToTracker") {
                Some(short) => Candidate {
                    tool: ToolName::new(short, None),
                    rank: 0,
                },
                None => Candidate {
                    tool: ToolName::new(n.clone(), None),
                    rank: 1,
                },
            })
            .collect()
    }

    /// A transform by its name, with or without `Transform`, or a tool by the name
    /// before `ToTracker`; any case.
    fn find(&self, want: &str) -> Result<usize, NoMatch> {
        let w = want.trim();
        let w = w.strip_suffix("Transform").unwrap_or(w);
        let to_tracker = format!("{w}ToTracker");
        self.names
            .iter()
            .position(|n| n.eq_ignore_ascii_case(w))
            .or_else(|| {
                self.names
                    .iter()
                    .position(|n| n.eq_ignore_ascii_case(&to_tracker))
            })
            .ok_or(NoMatch::Absent)
    }

    fn line(&self) -> Option<usize> {
        None
    }
}

/// PLUS / IGSIO sequence files.
pub(crate) struct Plus;

impl FormatInfo for Plus {
    fn name(&self) -> &'static str {
        "plus"
    }

    fn aliases(&self) -> &'static [&'static str] {
        &["mha", "igs", "nrrd", "metafile"]
    }

    fn description(&self) -> &'static str {
        "PLUS / IGSIO sequence file (.mha, .igs.mha, .seq.mha, .mhd, .igs.nrrd)"
    }

    fn reads_reference(&self) -> bool {
        true
    }
}

impl PoseFormat for Plus {
    fn detect(&self, probe: &Probe<'_>) -> Option<Confidence> {
        if probe.starts_with(b"ObjectType")
            || probe.starts_with(b"NDims")
            || probe.starts_with(b"NRRD")
            || (probe.starts_with(b"Seq_Frame") && probe.contains(b"="))
        {
            Some(Confidence::Content)
        } else if probe.has_extension(&[".mha", ".mhd", ".nrrd"]) {
            Some(Confidence::Extension)
        } else {
            None
        }
    }

    fn tools(&self, src: Source<'_>, _opts: &ReadOptions) -> Result<Vec<ToolName>, ReadError> {
        Ok(Head::read(src)?.names())
    }

    /// Reads the header up to the end of the first frame to learn the transforms
    /// present, then chooses the tool (and reference).
    fn open(&self, src: Source<'_>, opts: &ReadOptions) -> Result<Opened, ReadError> {
        let head = Head::read(src)?;
        let choice = head.choose(src.file, opts)?;
        let tool = head.names[choice.tool].clone();
        let reference = choice.reference.map(|r| head.names[r].clone());
        if let Some(r) = &reference {
            let to = |n: &str| n.rsplit_once("To").map(|(_, b)| b.to_string());
            if to(r) != to(&tool) {
                return Err(ReadError::DifferentFrames {
                    file: src.file.to_string(),
                    tool,
                    reference: r.clone(),
                });
            }
        }
        let plan = PlusPlan {
            tool,
            reference,
            nrrd: head.nrrd,
            tools: head.names,
        };
        Ok(Opened {
            description: plan.description(),
            plan: Box::new(plan),
            units: Some("mm".into()),
            has_time: true,
        })
    }
}
