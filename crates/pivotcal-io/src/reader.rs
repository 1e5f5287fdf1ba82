//! How a recording format reads ([`PoseFormat`]): detection, the tools a file holds,
//! and the opening that plans the reading. The registry of every format is
//! [`crate::formats`]; this module names no reader, so that every reader can use it.
//!
//! A format is used at open time only: it reads the header, chooses the tool, and hands
//! back a [`Plan`] that makes the record iterators. Rows are then parsed by the plan's
//! own concrete parser (for line formats, [`crate::lines::LinePlan`] over a
//! [`crate::lines::RowParser`]), so the trait objects here cost nothing per row.
//!
//! # How to add a format
//!
//! 1. Write one module, `src/formats/myformat.rs`, with a unit struct that implements
//!    [`crate::format::FormatInfo`] and [`PoseFormat`]:
//!    - `name` (the value that selects it, the CLI's `--format`), `aliases`, a
//!      one-line `description` (the CLI's `--help` shows it), and which options apply
//!      (`reads_reference`, `takes_column_names`, ...);
//!    - `detect`: look at the [`Probe`] (the path as given and the first line) and say
//!      how sure you are: [`Confidence::Content`] or [`Confidence::Extension`];
//!    - `open`: read the header (with [`crate::lines::FileLines`]), and return an
//!      [`Opened`] whose plan yields the records: for one record per line, implement
//!      [`crate::lines::RowParser`] (or use the delimited-row engine,
//!      [`crate::delimited::RowLayout`]) and use [`crate::lines::LinePlan::boxed`];
//!      otherwise implement [`Plan`]; errors about the file carry its handle,
//!      `Format::of(&MyFormat)`;
//!    - where a file holds several tools: implement [`crate::tools::Tools`] for the
//!      header (the tools and how a name matches one), call its `choose` in `open`,
//!      return its `names` from `tools`, and say `reads_reference` if a second tool
//!      can be read from the same row as a reference.
//! 2. Register it in `src/formats/mod.rs`, the one file that names every reader: its
//!    `mod` line, its constant, and its line in `READERS` (the constant and the reader),
//!    where `--help` should list it ([`crate::Format::ALL`] is made from that list).
//!    Detection, parsing a format's name, the CLI's `--format` values and help, and
//!    Python's `FORMATS` follow from the list; the `registries` test of the `pivotcal`
//!    crate then names the docs/formats.md row and the fuzz target still missing.
//!
//! Errors are [`ReadError`]s: header problems through `ReadError::header` (or a variant
//! with the problem's data), row problems as a [`crate::error::Problem`] that the line
//! reader turns into the error of its file and line.

use crate::format::FormatInfo;
use crate::{PoseRecord, ReadError, ReadOptions, ToolName};
use std::path::Path;

/// An iterator of records: each item a record or the error that ends reading.
pub type RecordIter = Box<dyn Iterator<Item = Result<PoseRecord, ReadError>> + Send>;

/// How surely a format recognises a file; the surest wins.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Confidence {
    /// Read as this format when nothing else recognises the file.
    Fallback,
    /// The file name's extension is the format's.
    Extension,
    /// The first line is the format's.
    Content,
}

/// What detection looks at.
pub(crate) struct Probe<'a> {
    /// The path as the caller gave it, lower-cased (`-` has no extension).
    pub name: String,
    /// Whether it is a directory (then `first_line` is empty).
    pub is_dir: bool,
    /// The first line that is not blank, trimmed, without a byte-order mark.
    pub first_line: &'a [u8],
}

impl Probe<'_> {
    /// The first line starts with `prefix`, in any case.
    pub fn starts_with(&self, prefix: &[u8]) -> bool {
        let l = self.first_line;
        l.len() >= prefix.len() && l[..prefix.len()].eq_ignore_ascii_case(prefix)
    }

    /// The first line contains `needle`.
    pub fn contains(&self, needle: &[u8]) -> bool {
        memchr::memmem::find(self.first_line, needle).is_some()
    }

    /// The name ends with one of `extensions` (given lower-case, with their dot).
    pub fn has_extension(&self, extensions: &[&str]) -> bool {
        extensions.iter().any(|e| self.name.ends_with(e))
    }
}

/// The file a format reads: the real path, and its name for messages.
#[derive(Clone, Copy)]
pub(crate) struct Source<'a> {
    pub path: &'a Path,
    pub file: &'a str,
}

/// What a format found when opening a file.
pub(crate) struct Opened {
    /// How to produce the records.
    pub plan: Box<dyn Plan>,
    /// See [`crate::SourceInfo::units`].
    pub units: Option<String>,
    /// See [`crate::SourceInfo::description`].
    pub description: String,
    /// See [`crate::SourceInfo::has_time`].
    pub has_time: bool,
}

/// How to produce the records of an opened file, decided once from its header.
pub(crate) trait Plan: Send + Sync {
    /// Every record in input order.
    fn records(&self, src: Source<'_>) -> Result<RecordIter, ReadError>;

    /// Up to `n` consecutive parts (see [`crate::Recording::chunks`]); one part unless
    /// the format can split.
    fn chunks(&self, src: Source<'_>, _n: usize) -> Result<Vec<RecordIter>, ReadError> {
        Ok(vec![self.records(src)?])
    }
}

/// What a recording format provides. See the module documentation for how to add one.
pub(crate) trait PoseFormat: FormatInfo {
    /// How surely this is a file (or directory) of the format; `None` when it is not.
    fn detect(&self, probe: &Probe<'_>) -> Option<Confidence>;

    /// The tools the file holds, for the caller to choose from; empty where a file holds
    /// one pose per frame.
    fn tools(&self, _src: Source<'_>, _opts: &ReadOptions) -> Result<Vec<ToolName>, ReadError> {
        Ok(Vec::new())
    }

    /// Reads the header, chooses the tool (and reference), and plans the reading.
    fn open(&self, src: Source<'_>, opts: &ReadOptions) -> Result<Opened, ReadError>;
}
