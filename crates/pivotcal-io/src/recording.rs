//! Opening a recording: the input (a file, a directory, or stdin spooled to a file), its
//! format (forced or detected), and the checks of the options against the format; then
//! the format reads the header and plans the reading.

use crate::format::{self, Opened, Plan, Source};
use crate::{Format, ReadError, ToolName};
use pivotcal_core::{Pose, Reference, SkipReason, Tool, Tracker};
use std::fmt;
use std::path::PathBuf;

/// One pose as read from a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseRecord {
    /// 0-based index among all poses read, in input order, including those whose
    /// status marks them invalid (the calibration's `outliers` list uses these indices).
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

/// How to read a recording. All fields optional: by default the format is detected,
/// columns are taken from the header and a single tool is expected.
#[derive(Clone, Debug, Default)]
pub struct ReadOptions {
    /// Force a format instead of detecting it.
    pub format: Option<Format>,
    /// Column names for a table, acting as its header (`x,y,z,qx,qy,qz,qw`); for an
    /// `n x 7` MAT-file variable, the order of its columns.
    pub columns: Option<Vec<String>>,
    /// Which tool to read where a file holds several: PLUS transform name (`Stylus`),
    /// NDI port handle or tool info, Motive rigid body name, table column prefix.
    pub tool: Option<String>,
    /// A second tool read from the same frames as a moving reference; its pose goes to
    /// [`PoseRecord::reference`].
    pub reference: Option<String>,
    /// MAT-files: the variable that holds the poses, where several do.
    pub variable: Option<String>,
    /// The file holds every transform the other way round (`TrackerToTool`, a common
    /// export mistake): each pose, the tool's and the reference's, is inverted as read.
    pub invert: bool,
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

/// An opened recording: header read, format and layout known, ready to stream its
/// records (as often as needed) or parts of them in parallel.
pub struct Recording {
    input: Input,
    info: SourceInfo,
    plan: Box<dyn Plan>,
    invert: bool,
}

impl fmt::Debug for Recording {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Recording")
            .field("file", &self.input.display)
            .field("info", &self.info)
            .finish()
    }
}

/// The input as the caller named it, and where it is read from.
struct Input {
    display: String,
    path: PathBuf,
    is_dir: bool,
    /// Keeps spooled stdin alive as long as the recording.
    _spool: Option<tempfile::NamedTempFile>,
}

impl Input {
    /// `path == "-"` is stdin, spooled to a temporary file so that it can be read twice.
    fn open(path: &str) -> Result<Input, ReadError> {
        let (real, spool) = if path == "-" {
            let spool_error = |e: std::io::Error| ReadError::read("-", None, &e);
            let mut tmp = tempfile::NamedTempFile::new().map_err(spool_error)?;
            std::io::copy(&mut std::io::stdin().lock(), tmp.as_file_mut()).map_err(spool_error)?;
            (tmp.path().to_path_buf(), Some(tmp))
        } else {
            (PathBuf::from(path), None)
        };
        let meta = std::fs::metadata(&real).map_err(|e| ReadError::open(path, &e))?;
        Ok(Input {
            display: path.to_string(),
            path: real,
            is_dir: meta.is_dir(),
            _spool: spool,
        })
    }

    fn source(&self) -> Source<'_> {
        Source {
            path: &self.path,
            file: &self.display,
        }
    }

    /// The format forced by `opts`, or detected; checked against the input and the
    /// options.
    fn format(&self, opts: &ReadOptions) -> Result<Format, ReadError> {
        let format = match opts.format {
            Some(f) => f,
            None => format::detect(self.source(), self.is_dir)?,
        };
        let file = self.display.clone();
        if self.is_dir && !format.reads_directory() {
            return Err(ReadError::IsADirectory { file, format });
        }
        if !self.is_dir && format.reads_directory() {
            return Err(ReadError::NotADirectory { file, format });
        }
        if opts.reference.is_some() && !format.reads_reference() {
            return Err(ReadError::ReferenceNotSupported { file, format });
        }
        if opts.columns.is_some() && !format.0.takes_column_names() {
            return Err(ReadError::ColumnsNotSupported { file, format });
        }
        if opts.variable.is_some() && !format.0.reads_variables() {
            return Err(ReadError::VariableNotSupported { file, format });
        }
        Ok(format)
    }
}

impl Recording {
    /// Opens a recording and reads its header. `path == "-"` reads stdin: it is spooled
    /// to a temporary file on open so it can be read twice.
    pub fn open(path: &str, opts: &ReadOptions) -> Result<Recording, ReadError> {
        let input = Input::open(path)?;
        let format = input.format(opts)?;
        let Opened {
            plan,
            units,
            description,
            has_time,
        } = format.0.open(input.source(), opts)?;
        let info = SourceInfo {
            format,
            units,
            description,
            has_time,
        };
        Ok(Recording {
            input,
            info,
            plan,
            invert: opts.invert,
        })
    }

    /// What the header said: format, units, description, whether there is time.
    pub fn info(&self) -> &SourceInfo {
        &self.info
    }

    /// The file as the user named it (`-` for stdin).
    pub fn file(&self) -> &str {
        &self.input.display
    }

    /// Every record in input order. Can be called again for a second pass.
    pub fn records(&self) -> Result<RecordIter, ReadError> {
        Ok(self.inverting(self.plan.records(self.input.source())?))
    }

    /// The records as [`ReadOptions::invert`] says.
    fn inverting(&self, it: RecordIter) -> RecordIter {
        if !self.invert {
            return it;
        }
        Box::new(it.map(|r| {
            r.map(|mut rec| {
                rec.pose = rec.pose.map(|p| p.inverted());
                rec.reference = rec.reference.map(|r| r.map(|p| p.inverted()));
                rec
            })
        }))
    }

    /// Up to `n` disjoint consecutive parts whose concatenation equals
    /// [`Self::records`], for parallel parsing, except that [`PoseRecord::index`] is
    /// relative to the part (the first record of each part has index 0; the caller
    /// offsets), and so is [`PoseRecord::line`] in parts after the first (counting the
    /// lines before a cut would be a serial read of the file); a [`ReadError`] always
    /// names the absolute line. Text is split at line boundaries; formats
    /// that cannot split (PLUS) return a single part, and so do small files.
    pub fn chunks(&self, n: usize) -> Result<Vec<RecordIter>, ReadError> {
        Ok(self
            .plan
            .chunks(self.input.source(), n)?
            .into_iter()
            .map(|it| self.inverting(it))
            .collect())
    }
}

/// The tools a recording holds, as [`ReadOptions::tool`] and [`ReadOptions::reference`]
/// name them; empty for formats that hold one pose per frame. `opts` may force the
/// format and name a table's columns; its tool and reference are not looked at.
pub fn list_tools(path: &str, opts: &ReadOptions) -> Result<Vec<ToolName>, ReadError> {
    let opts = ReadOptions {
        tool: None,
        reference: None,
        ..opts.clone()
    };
    let input = Input::open(path)?;
    let format = input.format(&opts)?;
    format.0.tools(input.source(), &opts)
}
