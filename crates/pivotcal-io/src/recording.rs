//! Opening a recording: the input (a file, a directory, or stdin spooled to a file), its
//! format (forced or detected), and the checks of the options against the format; then
//! the format reads the header and plans the reading.

use crate::formats;
use crate::reader::{Opened, Plan, RecordIter, Source};
use crate::record::{ReadOptions, SourceInfo};
use crate::{Format, ReadError, ToolName};
use std::fmt;
use std::path::PathBuf;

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
            None => formats::detect(self.source(), self.is_dir)?,
        };
        let file = self.display.clone();
        if self.is_dir && !format.reads_directory() {
            return Err(ReadError::IsADirectory {
                file,
                format,
                directory_formats: formats::reading(|f| f.reads_directory()),
            });
        }
        if !self.is_dir && format.reads_directory() {
            return Err(ReadError::NotADirectory { file, format });
        }
        if opts.reference.is_some() && !format.reads_reference() {
            return Err(ReadError::ReferenceNotSupported {
                file,
                format,
                reference_formats: formats::reading(|f| f.reads_reference()),
            });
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
        } = formats::reader(format).open(input.source(), opts)?;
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
    /// [`Self::records`], for parallel parsing, except that [`PoseRecord::index`](crate::PoseRecord::index) is
    /// relative to the part (the first record of each part has index 0; the caller
    /// offsets), and so is [`PoseRecord::line`](crate::PoseRecord::line) in parts after the first (counting the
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
    formats::reader(format).tools(input.source(), &opts)
}
