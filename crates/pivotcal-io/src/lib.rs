//! # pivotcal-io
//!
//! Streaming readers of pose recordings (the files trackers and toolkits write) and
//! writers of calibration results. Readers never load a whole file: they yield one
//! [`PoseRecord`] at a time, and every problem is a [`ReadError`] naming the file, the
//! line (or frame) and what is wrong.
//!
//! ```
//! use pivotcal_io::{Format, ReadOptions, Recording};
//! # let dir = tempfile::tempdir().unwrap();
//! # let path = dir.path().join("rec.csv");
//! # std::fs::write(&path, "time,x,y,z,qw,qx,qy,qz\n0,1,2,3,1,0,0,0\n0.01,1,2,3,0,1,0,0\n").unwrap();
//! # let path = path.to_str().unwrap();
//! let rec = Recording::open(path, &ReadOptions::default()).unwrap();
//! assert_eq!(rec.info().format, Format::Table);
//! for r in rec.records().unwrap() {
//!     let r = r.unwrap(); // a ReadError names file, line and problem
//!     if let Ok(pose) = &r.pose {
//!         assert_eq!(pose.translation().x, 1.0);
//!     }
//! }
//! // Two parts for two threads; indices restart at 0 in each part.
//! let total: usize = rec.chunks(2).unwrap().into_iter().map(|p| p.count()).sum();
//! assert_eq!(total, 2);
//! ```
//!
//! Formats ([`Format`]), detected from content (and the extension for PLUS and JSONL):
//! text tables (`table`), a directory of 4x4 matrix files (`matrix-dir`), PLUS / IGSIO
//! sequence files (`plus`), NDI CSV (`ndi`), OptiTrack Motive CSV (`motive`), ROS
//! `rostopic echo -p` CSV (`ros`) and JSON Lines (`jsonl`). Where a file holds several
//! tools, [`ReadOptions::tool`] picks one (the error lists those present), and
//! [`ReadOptions::reference`] reads a second one from the same frame, so that the
//! caller can calibrate in the reference's frame ([`PoseRecord::relative`]).
//!
//! The [`export`] module writes the calibrated tip for PLUS, 3D Slicer (ITK `.tfm`)
//! and NifTK / scikit-surgery (4x4 text).
#![deny(missing_docs)]

pub mod calfile;

use pivotcal_core::{Pose, Reference, SkipReason, Tool, Tracker};
use std::fmt;

/// One pose as read from a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseRecord {
    /// 0-based index among all poses read, in input order, including those whose
    /// status marks them invalid (CONVENTIONS.md `outliers` uses these indices).
    pub index: usize,
    /// 1-based line number (or frame number, for formats without lines) for messages.
    pub line: usize,
    /// Timestamp in seconds, when the format has one.
    pub time: Option<f64>,
    /// The pose, or why this row is not usable (status not OK, tool missing, occluded).
    /// When a reference is read ([`ReadOptions::reference`]), this is also `Err` when the
    /// reference is unusable in this frame, so `pose.is_ok()` alone decides whether a
    /// frame is used.
    pub pose: Result<Pose<Tool, Tracker>, SkipReason>,
    /// The reference tool's pose in the same frame (row), when [`ReadOptions::reference`]
    /// names one; `None` otherwise. Always `Some(Ok(_))` when `pose` is `Ok` and a
    /// reference was asked for.
    pub reference: Option<Result<Pose<Reference, Tracker>, SkipReason>>,
}

mod columns;
mod detect;
mod error;
pub mod export;
mod fastrow;
mod jsonl;
mod lines;
mod matrix_dir;
mod motive;
mod ndi;
mod plus;
mod ros;
mod table;
mod tools;

pub use error::{ReadError, ToolRole};
pub use tools::ToolName;

use lines::{LineRecords, Span};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Mutex;

/// A recording's file format. `--format` names: `table`, `matrix-dir`, `plus`, `ndi`,
/// `motive`, `ros`, `jsonl`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    /// Delimited text table with a header (or headerless 12/16-number matrix rows).
    Table,
    /// A directory of text files, one 4x4 matrix each (scikit-surgery, NifTK).
    MatrixDir,
    /// PLUS / IGSIO sequence metafile (`.mha`, `.igs.mha`, `.seq.mha`, `.mhd`, `.igs.nrrd`).
    PlusMetafile,
    /// NDI Combined API / NDI Track CSV export.
    NdiCsv,
    /// OptiTrack Motive CSV export.
    MotiveCsv,
    /// ROS `rostopic echo -p` CSV of `PoseStamped` or `TransformStamped`.
    RosCsv,
    /// JSON Lines, one pose object per line.
    JsonLines,
}

impl Format {
    /// Every format, in the order `--help` lists them.
    pub const ALL: [Format; 7] = [
        Format::Table,
        Format::MatrixDir,
        Format::PlusMetafile,
        Format::NdiCsv,
        Format::MotiveCsv,
        Format::RosCsv,
        Format::JsonLines,
    ];

    /// One line for people: what files the format reads.
    pub fn description(self) -> &'static str {
        match self {
            Format::Table => {
                "delimited text table with a header (or headerless 12/16-number matrix rows)"
            }
            Format::MatrixDir => "a directory of text files, one 4x4 matrix each",
            Format::PlusMetafile => "PLUS / IGSIO sequence metafile",
            Format::NdiCsv => "NDI CSV export",
            Format::MotiveCsv => "OptiTrack Motive CSV export",
            Format::RosCsv => "ROS rostopic echo -p CSV",
            Format::JsonLines => "JSON Lines, one pose object per line",
        }
    }

    /// Whether it reads a directory rather than a file.
    pub(crate) fn reads_directory(self) -> bool {
        self == Format::MatrixDir
    }

    /// Whether its files can hold several tools, so that a reference can be read.
    pub(crate) fn holds_several_tools(self) -> bool {
        matches!(
            self,
            Format::Table | Format::PlusMetafile | Format::NdiCsv | Format::MotiveCsv
        )
    }

    /// The `--format` name.
    pub fn name(self) -> &'static str {
        match self {
            Format::Table => "table",
            Format::MatrixDir => "matrix-dir",
            Format::PlusMetafile => "plus",
            Format::NdiCsv => "ndi",
            Format::MotiveCsv => "motive",
            Format::RosCsv => "ros",
            Format::JsonLines => "jsonl",
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim().to_ascii_lowercase();
        Format::ALL
            .iter()
            .copied()
            .find(|f| f.name() == s)
            .or(match s.as_str() {
                "csv" | "txt" | "tsv" => Some(Format::Table),
                "mha" | "igs" | "nrrd" | "metafile" => Some(Format::PlusMetafile),
                "json" | "ndjson" => Some(Format::JsonLines),
                "optitrack" => Some(Format::MotiveCsv),
                "rostopic" => Some(Format::RosCsv),
                _ => None,
            })
            .ok_or_else(|| {
                format!(
                    "unknown format \"{s}\"; expected one of: {}",
                    Format::ALL
                        .iter()
                        .map(|f| f.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })
    }
}

/// How to read a recording. All fields optional: by default the format is detected,
/// columns are taken from the header and a single tool is expected.
#[derive(Clone, Debug, Default)]
pub struct ReadOptions {
    /// Force a format instead of detecting it (`--format`).
    pub format: Option<Format>,
    /// Column names for a table, acting as its header (`--columns x,y,z,qx,qy,qz,qw`).
    pub columns: Option<Vec<String>>,
    /// Which tool to read where a file holds several (`--tool`): PLUS transform name
    /// (`Stylus`), NDI port handle or tool info, Motive rigid body name, table prefix.
    pub tool: Option<String>,
    /// A second tool read from the same frames as a moving reference (`--reference`,
    /// issue 6); its pose goes to [`PoseRecord::reference`].
    pub reference: Option<String>,
}

/// What was found when opening a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceInfo {
    /// The format read (detected or forced).
    pub format: Format,
    /// Length unit where the format states or implies one (`"mm"` for PLUS and NDI,
    /// the file's for Motive, `"m"` for ROS); `None` for generic tables.
    pub units: Option<String>,
    /// One line for people: format, layout, tool picked.
    pub description: String,
    /// Whether records carry a time.
    pub has_time: bool,
}

/// An iterator of records: each item a record or the error that ends reading.
pub type RecordIter = Box<dyn Iterator<Item = Result<PoseRecord, ReadError>> + Send>;

/// How to produce records, decided once when the header is read.
#[derive(Clone)]
#[allow(clippy::large_enum_variant)] // one per recording
enum Plan {
    /// One record per line from a byte offset on; splittable.
    Lines { span: Span, parser: LineParser },
    /// PLUS sequence metafile: several lines per frame; one part.
    Plus(plus::PlusPlan),
    /// Directory of matrix files; splittable by file.
    Dir(matrix_dir::DirPlan),
}

#[derive(Clone)]
#[allow(clippy::large_enum_variant)] // one per recording
enum LineParser {
    Table(table::RowLayout),
    Ndi(ndi::NdiLayout),
    Jsonl(jsonl::JsonlLayout),
}

/// An opened recording: header read, format and layout known, ready to stream its
/// records (as often as needed) or parts of them in parallel.
pub struct Recording {
    display: String,
    path: PathBuf,
    info: SourceInfo,
    plan: Plan,
    /// Keeps spooled stdin alive as long as the recording.
    _spool: Option<tempfile::NamedTempFile>,
    /// Split points already computed, by part count (two passes ask twice).
    spans: Mutex<HashMap<usize, Vec<Span>>>,
}

impl fmt::Debug for Recording {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Recording")
            .field("file", &self.display)
            .field("info", &self.info)
            .finish()
    }
}

impl Recording {
    /// Opens a recording and reads its header. `path == "-"` reads stdin: it is spooled
    /// to a temporary file on open so it can be read twice.
    pub fn open(path: &str, opts: &ReadOptions) -> Result<Recording, ReadError> {
        let display = path.to_string();
        let (real, spool) = if path == "-" {
            let spool_error = |e: std::io::Error| ReadError::read("-", None, &e);
            let mut tmp = tempfile::NamedTempFile::new().map_err(spool_error)?;
            std::io::copy(&mut std::io::stdin().lock(), tmp.as_file_mut()).map_err(spool_error)?;
            (tmp.path().to_path_buf(), Some(tmp))
        } else {
            (PathBuf::from(path), None)
        };
        let meta = std::fs::metadata(&real).map_err(|e| ReadError::open(&display, &e))?;
        let format = match opts.format {
            Some(f) => f,
            None if meta.is_dir() => Format::MatrixDir,
            None => detect::detect(&real, path).map_err(|e| ReadError::read(&display, None, &e))?,
        };
        let file = || display.clone();
        if meta.is_dir() && !format.reads_directory() {
            return Err(ReadError::IsADirectory {
                file: file(),
                format,
            });
        }
        if !meta.is_dir() && format.reads_directory() {
            return Err(ReadError::NotADirectory {
                file: file(),
                format,
            });
        }
        if opts.reference.is_some() && !format.holds_several_tools() {
            return Err(ReadError::ReferenceNotSupported {
                file: file(),
                format,
            });
        }
        if opts.columns.is_some() && format != Format::Table {
            return Err(ReadError::ColumnsNotSupported {
                file: file(),
                format,
            });
        }
        let (plan, info) = Self::plan(&real, &display, format, opts)?;
        Ok(Recording {
            display,
            path: real,
            info,
            plan,
            _spool: spool,
            spans: Mutex::new(HashMap::new()),
        })
    }

    fn plan(
        real: &Path,
        display: &str,
        format: Format,
        opts: &ReadOptions,
    ) -> Result<(Plan, SourceInfo), ReadError> {
        Ok(match format {
            Format::Table => {
                let t = table::open(real, display, opts)?;
                (
                    Plan::Lines {
                        span: t.span,
                        parser: LineParser::Table(t.layout),
                    },
                    SourceInfo {
                        format,
                        units: None,
                        description: t.description,
                        has_time: t.has_time,
                    },
                )
            }
            Format::RosCsv => {
                let t = ros::open(real, display, opts)?;
                (
                    Plan::Lines {
                        span: t.span,
                        parser: LineParser::Table(t.layout),
                    },
                    SourceInfo {
                        format,
                        units: Some("m".into()),
                        description: t.description,
                        has_time: t.has_time,
                    },
                )
            }
            Format::MotiveCsv => {
                let (t, units) = motive::open(real, display, opts)?;
                (
                    Plan::Lines {
                        span: t.span,
                        parser: LineParser::Table(t.layout),
                    },
                    SourceInfo {
                        format,
                        units,
                        description: t.description,
                        has_time: t.has_time,
                    },
                )
            }
            Format::NdiCsv => {
                let (layout, span, description) = ndi::open(real, display, opts)?;
                (
                    Plan::Lines {
                        span,
                        parser: LineParser::Ndi(layout),
                    },
                    SourceInfo {
                        format,
                        units: Some("mm".into()),
                        description,
                        has_time: false,
                    },
                )
            }
            Format::JsonLines => {
                let (layout, span, has_time) = jsonl::open(real, display)?;
                (
                    Plan::Lines {
                        span,
                        parser: LineParser::Jsonl(layout),
                    },
                    SourceInfo {
                        format,
                        units: None,
                        description: "JSON Lines".into(),
                        has_time,
                    },
                )
            }
            Format::PlusMetafile => {
                let p = plus::open(real, display, opts)?;
                let description = p.description();
                (
                    Plan::Plus(p),
                    SourceInfo {
                        format,
                        units: Some("mm".into()),
                        description,
                        has_time: true,
                    },
                )
            }
            Format::MatrixDir => {
                let d = matrix_dir::open(real, display)?;
                let description = format!("directory of {} matrix files", d.len());
                (
                    Plan::Dir(d),
                    SourceInfo {
                        format,
                        units: None,
                        description,
                        has_time: false,
                    },
                )
            }
        })
    }

    /// What the header said: format, units, description, whether there is time.
    pub fn info(&self) -> &SourceInfo {
        &self.info
    }

    /// The file as the user named it (`-` for stdin).
    pub fn file(&self) -> &str {
        &self.display
    }

    /// The records of one span; `origin` is the whole data's start and first line, for
    /// spans whose first line was not counted (`first_line == 0`).
    fn lines_iter(
        &self,
        span: Span,
        parser: &LineParser,
        origin: (u64, usize),
    ) -> Result<RecordIter, ReadError> {
        fn make<P: lines::RowParser>(
            rec: &Recording,
            span: Span,
            parser: P,
            origin: (u64, usize),
        ) -> Result<RecordIter, ReadError> {
            let it = LineRecords::new(&rec.path, &rec.display, span, parser)?;
            Ok(if span.first_line == 0 {
                Box::new(it.uncounted(&rec.path, span.start, origin))
            } else {
                Box::new(it)
            })
        }
        match parser {
            LineParser::Table(p) => make(self, span, p.clone(), origin),
            LineParser::Ndi(p) => make(self, span, p.clone(), origin),
            LineParser::Jsonl(p) => make(self, span, p.clone(), origin),
        }
    }

    /// Every record in input order. Can be called again for a second pass.
    pub fn records(&self) -> Result<RecordIter, ReadError> {
        match &self.plan {
            Plan::Lines { span, parser } => {
                self.lines_iter(*span, parser, (span.start, span.first_line))
            }
            Plan::Plus(p) => Ok(Box::new(p.records(&self.path, &self.display)?)),
            Plan::Dir(d) => Ok(Box::new(d.records(0..d.len()))),
        }
    }

    /// Up to `n` disjoint consecutive parts whose concatenation equals
    /// [`Self::records`], for parallel parsing, except that [`PoseRecord::index`] is
    /// relative to the part (the first record of each part has index 0; the caller
    /// offsets), and so is [`PoseRecord::line`] in parts after the first (counting the
    /// lines before a cut would be a serial read of the file); a [`ReadError`] always
    /// names the absolute line. Text is split at line boundaries; formats
    /// that cannot split (PLUS) return a single part, and so do small files.
    pub fn chunks(&self, n: usize) -> Result<Vec<RecordIter>, ReadError> {
        match &self.plan {
            Plan::Lines { span, parser } => {
                let spans = {
                    let mut cache = self.spans.lock().unwrap_or_else(|p| p.into_inner());
                    match cache.get(&n) {
                        Some(s) => s.clone(),
                        None => {
                            let s = lines::split_spans(&self.path, span.start, span.first_line, n)
                                .map_err(|e| ReadError::read(&self.display, None, &e))?;
                            cache.insert(n, s.clone());
                            s
                        }
                    }
                };
                let origin = (span.start, span.first_line);
                spans
                    .into_iter()
                    .map(|s| self.lines_iter(s, parser, origin))
                    .collect()
            }
            Plan::Plus(_) => Ok(vec![self.records()?]),
            Plan::Dir(d) => {
                let len = d.len();
                let n = n.clamp(1, len.max(1));
                Ok((0..n)
                    .map(|k| Box::new(d.records(len * k / n..len * (k + 1) / n)) as RecordIter)
                    .collect())
            }
        }
    }
}

impl PoseRecord {
    /// The tool's pose in the reference's frame, `inverse(ReferenceToTracker) *
    /// ToolToTracker`, when a reference was read and both poses are usable.
    pub fn relative(&self) -> Option<Result<Pose<Tool, Reference>, SkipReason>> {
        let reference = self.reference.as_ref()?;
        Some(match (&self.pose, reference) {
            (Ok(tool), Ok(reference)) => Ok(reference.inverse() * *tool),
            (Err(s), _) | (_, Err(s)) => Err(s.clone()),
        })
    }
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_formats;
