//! The errors of reading a recording. Each variant carries where the problem is (the
//! file, and the line or frame where there is one) and the data of the problem, so that
//! a caller can tell problems apart without reading words, and add its own advice (the
//! CLI names its flags). The [`Display`](std::fmt::Display) form is a sentence that
//! starts with `file:line:`, as compilers write it, and names no caller's options.

use crate::{Format, ToolName};
use pivotcal_core::PoseError;
use std::fmt;
use std::io;

/// Which of the two tools a caller can ask for: the one calibrated, or the reference
/// read from the same frames ([`crate::ReadOptions::tool`], [`crate::ReadOptions::reference`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ToolRole {
    /// The tool whose poses are read.
    Tool,
    /// The reference tool read from the same frames.
    Reference,
}

impl fmt::Display for ToolRole {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ToolRole::Tool => "tool",
            ToolRole::Reference => "reference tool",
        })
    }
}

/// A problem with the input: it cannot be opened or read, or it does not hold what its
/// format says, or the options do not fit it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ReadError {
    /// The path cannot be opened: it does not exist, is not readable, or leads through a
    /// file.
    #[error("{file}: cannot open: {reason}")]
    Open {
        /// The file as the caller named it (`-` for stdin).
        file: String,
        /// The kind of I/O error.
        kind: io::ErrorKind,
        /// The I/O error in words.
        reason: String,
    },
    /// Reading failed after opening: an I/O error, or a line too long to be text.
    #[error("{}: cannot read: {reason}", At(file, *line))]
    Read {
        /// The file as the caller named it.
        file: String,
        /// The line being read, where known.
        line: Option<usize>,
        /// The kind of I/O error.
        kind: io::ErrorKind,
        /// The I/O error in words.
        reason: String,
    },
    /// The path is a directory, and the format reads a file.
    #[error(
        "{file}: is a directory, but the format {format} reads a file (a directory is read as {})",
        names(directory_formats)
    )]
    IsADirectory {
        /// The directory.
        file: String,
        /// The format asked for.
        format: Format,
        /// The formats that read a directory.
        directory_formats: Vec<Format>,
    },
    /// The path is a file, and the format reads a directory.
    #[error("{file}: is a file, but the format {format} reads a directory")]
    NotADirectory {
        /// The file.
        file: String,
        /// The format asked for.
        format: Format,
    },
    /// Nothing to read: the file is empty (or blank lines and comments only), or the
    /// directory holds no file of the format.
    #[error("{file}: {}", if format.reads_directory() { "the directory holds no files to read" } else { "the file is empty: no header and no data" })]
    Empty {
        /// The file or directory.
        file: String,
        /// The format it was read as.
        format: Format,
    },
    /// The header (the lines before the data) does not describe a recording that the
    /// format can read; `problem` says what is missing or wrong.
    #[error("{}: {problem}", At(file, *line))]
    Header {
        /// The file.
        file: String,
        /// The header line at fault, where there is one.
        line: Option<usize>,
        /// What is wrong, in words.
        problem: String,
    },
    /// The column names given in [`crate::ReadOptions::columns`] do not describe a pose.
    #[error("{file}: the column names given do not fit: {problem}")]
    ColumnNames {
        /// The file they were given for.
        file: String,
        /// What is wrong with them.
        problem: String,
    },
    /// Rows of numbers without a header, whose count does not tell what they are: the
    /// columns need names ([`crate::ReadOptions::columns`]).
    #[error("{file}:{line}: {}", Headerless(*numbers))]
    NeedColumnNames {
        /// The file.
        file: String,
        /// The first row.
        line: usize,
        /// How many numbers each row holds.
        numbers: usize,
    },
    /// The file holds several tools and none was chosen ([`crate::ReadOptions::tool`]).
    #[error("{}: the file has several tools and none was chosen: {}", At(file, *line), names(tools))]
    SeveralTools {
        /// The file.
        file: String,
        /// Where the tools are named (header or first row), where there is such a line.
        line: Option<usize>,
        /// The tools that could be chosen.
        tools: Vec<ToolName>,
    },
    /// The tool (or reference) asked for is not in the file.
    #[error("{}: no {role} \"{wanted}\" in this file; tools present: {}", At(file, *line), names_or_none(present))]
    ToolNotFound {
        /// The file.
        file: String,
        /// Where the tools are named, where there is such a line.
        line: Option<usize>,
        /// Which of the two was asked for.
        role: ToolRole,
        /// The name asked for, as given.
        wanted: String,
        /// The tools the file holds.
        present: Vec<ToolName>,
    },
    /// The tool (or reference) asked for is named in the file, but not all the columns
    /// of its pose are.
    #[error("{}: the {role} \"{wanted}\" has incomplete columns: {problem}", At(file, *line))]
    IncompleteTool {
        /// The file.
        file: String,
        /// The header line.
        line: Option<usize>,
        /// Which of the two was asked for.
        role: ToolRole,
        /// The name asked for, as given.
        wanted: String,
        /// Which columns are missing.
        problem: String,
    },
    /// A reference was chosen and no other tool is left to calibrate.
    #[error("{}: the file has no tool besides the reference \"{reference}\"", At(file, *line))]
    OnlyReference {
        /// The file.
        file: String,
        /// Where the tools are named, where there is such a line.
        line: Option<usize>,
        /// The reference, as the file names it.
        reference: String,
    },
    /// The tool and the reference asked for are the same one.
    #[error("{}: the tool and the reference are the same (\"{tool}\")", At(file, *line))]
    SameToolAndReference {
        /// The file.
        file: String,
        /// Where the tools are named, where there is such a line.
        line: Option<usize>,
        /// The tool, as the file names it.
        tool: String,
    },
    /// The tool's and the reference's poses are relative to different frames, so the
    /// tool cannot be expressed in the reference's frame.
    #[error("{file}: {tool} and {reference} are not relative to the same frame, so they cannot be composed")]
    DifferentFrames {
        /// The file.
        file: String,
        /// The tool's transform.
        tool: String,
        /// The reference's transform.
        reference: String,
    },
    /// A reference was asked for in a format that reads one pose per frame.
    #[error("{file}: a reference tool can be read from the formats {} only; this file is read as {format}", names(reference_formats))]
    ReferenceNotSupported {
        /// The file.
        file: String,
        /// Its format.
        format: Format,
        /// The formats that read a reference tool.
        reference_formats: Vec<Format>,
    },
    /// Column names were given for a format whose files name their own columns.
    #[error("{file}: column names apply to text tables; this file is read as {format}")]
    ColumnsNotSupported {
        /// The file.
        file: String,
        /// Its format.
        format: Format,
    },
    /// A MATLAB v7.3 MAT-file: an HDF5 file, which is not read.
    #[error("{file}: a MATLAB v7.3 MAT-file (HDF5), which is not read: save the variable again in MATLAB as version 7 (save(FILE, NAME, '-v7')), or export it as a text table")]
    MatVersion73 {
        /// The file.
        file: String,
    },
    /// The MAT-file holds several variables of poses and none was chosen
    /// ([`crate::ReadOptions::variable`]).
    #[error(
        "{file}: several variables hold poses and none was chosen: {}",
        names(variables)
    )]
    SeveralVariables {
        /// The file.
        file: String,
        /// The variables that fit a pose layout, each with its size and layout.
        variables: Vec<String>,
    },
    /// The variable asked for is not in the MAT-file, or holds no poses.
    #[error(
        "{file}: {problem}; variables in the file: {}",
        names_or_none_str(present)
    )]
    VariableNotFound {
        /// The file.
        file: String,
        /// The name asked for (`None`: none was, and no variable holds poses).
        wanted: Option<String>,
        /// What is wrong with it, in words.
        problem: String,
        /// Every numeric variable, with its size.
        present: Vec<String>,
    },
    /// An n x 7 variable of positions and quaternions, whose column order the file does
    /// not state: the columns need names ([`crate::ReadOptions::columns`]).
    #[error("{file}: variable \"{variable}\" holds {rows} x 7 rows of position and quaternion, whose column order a MAT-file does not state: the quaternion order cannot be guessed (x,y,z,qw,qx,qy,qz is scalar first; x,y,z,qx,qy,qz,qw is scalar last), so the 7 columns need names")]
    ColumnOrderNeeded {
        /// The file.
        file: String,
        /// The variable.
        variable: String,
        /// Its number of rows.
        rows: usize,
    },
    /// A variable was named for a format that has no variables.
    #[error("{file}: variables apply to MAT-files; this file is read as {format}")]
    VariableNotSupported {
        /// The file.
        file: String,
        /// Its format.
        format: Format,
    },
    /// A row, frame or file of data does not read as its format says.
    #[error("{file}:{line}: {problem}")]
    Parse {
        /// The file (for a directory of matrix files, the file in it).
        file: String,
        /// The line (or frame, or file number in a directory).
        line: usize,
        /// What is wrong, in words.
        problem: String,
    },
    /// A cell that holds a number in this format holds something else.
    #[error("{file}:{line}: \"{text}\" in {field} is not a number")]
    NotANumber {
        /// The file.
        file: String,
        /// The line (or frame, or file number).
        line: usize,
        /// Where in the line: a column, a field of a frame.
        field: String,
        /// The text found, shortened.
        text: String,
    },
    /// The numbers read do not make a valid pose.
    #[error("{file}:{line}: {}{error}", Subject(subject.as_deref()))]
    InvalidPose {
        /// The file.
        file: String,
        /// The line (or frame, or file number).
        line: usize,
        /// Whose pose it is (a tool, a frame's transform), where the format names it.
        subject: Option<String>,
        /// What is wrong with it.
        error: PoseError,
    },
}

impl ReadError {
    /// The file as the caller named it (for a directory of matrix files, the file in it
    /// where the problem is in one).
    pub fn file(&self) -> &str {
        match self {
            ReadError::Open { file, .. }
            | ReadError::Read { file, .. }
            | ReadError::IsADirectory { file, .. }
            | ReadError::NotADirectory { file, .. }
            | ReadError::Empty { file, .. }
            | ReadError::Header { file, .. }
            | ReadError::ColumnNames { file, .. }
            | ReadError::NeedColumnNames { file, .. }
            | ReadError::SeveralTools { file, .. }
            | ReadError::ToolNotFound { file, .. }
            | ReadError::IncompleteTool { file, .. }
            | ReadError::OnlyReference { file, .. }
            | ReadError::SameToolAndReference { file, .. }
            | ReadError::DifferentFrames { file, .. }
            | ReadError::ReferenceNotSupported { file, .. }
            | ReadError::ColumnsNotSupported { file, .. }
            | ReadError::MatVersion73 { file }
            | ReadError::SeveralVariables { file, .. }
            | ReadError::VariableNotFound { file, .. }
            | ReadError::ColumnOrderNeeded { file, .. }
            | ReadError::VariableNotSupported { file, .. }
            | ReadError::Parse { file, .. }
            | ReadError::NotANumber { file, .. }
            | ReadError::InvalidPose { file, .. } => file,
        }
    }

    /// The 1-based line (or frame) where the problem is, when it is at one place.
    pub fn line(&self) -> Option<usize> {
        match self {
            ReadError::Read { line, .. }
            | ReadError::Header { line, .. }
            | ReadError::SeveralTools { line, .. }
            | ReadError::ToolNotFound { line, .. }
            | ReadError::IncompleteTool { line, .. }
            | ReadError::OnlyReference { line, .. }
            | ReadError::SameToolAndReference { line, .. } => *line,
            ReadError::NeedColumnNames { line, .. }
            | ReadError::Parse { line, .. }
            | ReadError::NotANumber { line, .. }
            | ReadError::InvalidPose { line, .. } => Some(*line),
            ReadError::Open { .. }
            | ReadError::IsADirectory { .. }
            | ReadError::NotADirectory { .. }
            | ReadError::Empty { .. }
            | ReadError::ColumnNames { .. }
            | ReadError::DifferentFrames { .. }
            | ReadError::ReferenceNotSupported { .. }
            | ReadError::ColumnsNotSupported { .. }
            | ReadError::MatVersion73 { .. }
            | ReadError::SeveralVariables { .. }
            | ReadError::VariableNotFound { .. }
            | ReadError::ColumnOrderNeeded { .. }
            | ReadError::VariableNotSupported { .. } => None,
        }
    }

    /// The path could not be opened.
    pub(crate) fn open(file: &str, e: &io::Error) -> ReadError {
        let reason = match e.kind() {
            io::ErrorKind::NotFound => "no such file or directory".to_string(),
            io::ErrorKind::PermissionDenied => "permission denied".to_string(),
            _ => e.to_string(),
        };
        ReadError::Open {
            file: file.to_string(),
            kind: e.kind(),
            reason,
        }
    }

    /// Reading failed at `line` (where known).
    pub(crate) fn read(file: &str, line: Option<usize>, e: &io::Error) -> ReadError {
        ReadError::Read {
            file: file.to_string(),
            line,
            kind: e.kind(),
            reason: e.to_string(),
        }
    }

    /// The header does not describe a readable recording.
    pub(crate) fn header(file: &str, line: Option<usize>, problem: impl Into<String>) -> Self {
        ReadError::Header {
            file: file.to_string(),
            line,
            problem: problem.into(),
        }
    }
}

/// What is wrong with one line (row, frame, file) of data. Readers produce it where the
/// file name is not at hand; [`Problem::at`] makes it the [`ReadError`] of a place.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Problem {
    /// Anything else, in words.
    Syntax(String),
    /// See [`ReadError::NotANumber`].
    NotANumber { field: String, text: String },
    /// See [`ReadError::InvalidPose`].
    InvalidPose {
        subject: Option<String>,
        error: PoseError,
    },
}

impl Problem {
    /// A problem in words.
    pub(crate) fn syntax(words: impl Into<String>) -> Problem {
        Problem::Syntax(words.into())
    }

    /// The error of this problem at `file:line`.
    pub(crate) fn at(self, file: &str, line: usize) -> ReadError {
        let file = file.to_string();
        match self {
            Problem::Syntax(problem) => ReadError::Parse {
                file,
                line,
                problem,
            },
            Problem::NotANumber { field, text } => ReadError::NotANumber {
                file,
                line,
                field,
                text,
            },
            Problem::InvalidPose { subject, error } => ReadError::InvalidPose {
                file,
                line,
                subject,
                error,
            },
        }
    }
}

/// `file` or `file:line`.
struct At<'a>(&'a str, Option<usize>);

impl fmt::Display for At<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.1 {
            Some(line) => write!(f, "{}:{line}", self.0),
            None => f.write_str(self.0),
        }
    }
}

/// `subject: ` before a pose error, or nothing.
struct Subject<'a>(Option<&'a str>);

impl fmt::Display for Subject<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(s) if !s.is_empty() => write!(f, "{s}: "),
            _ => Ok(()),
        }
    }
}

/// Why headerless rows of `n` numbers cannot be read without names.
struct Headerless(usize);

impl fmt::Display for Headerless {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.0;
        write!(f, "{n} numbers per row and no header: ")?;
        f.write_str(match n {
            7 => "the quaternion order cannot be guessed (x,y,z,qw,qx,qy,qz is scalar first, \
                  NDI style; x,y,z,qx,qy,qz,qw is scalar last, ROS/OptiTrack style); the columns need names",
            8 => "the columns need names (time,x,y,z then the quaternion; its order is taken \
                  from names, never guessed)",
            _ => "only 16 (4x4 matrix, row-major) and 12 (3x4) are recognised without names; \
                  the columns need names",
        })
    }
}

/// Items joined with commas.
fn names<T: fmt::Display>(items: impl IntoIterator<Item = T>) -> String {
    items
        .into_iter()
        .map(|t| t.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

fn names_or_none_str(items: &[String]) -> String {
    if items.is_empty() {
        "none".to_string()
    } else {
        names(items)
    }
}

fn names_or_none(items: &[ToolName]) -> String {
    if items.is_empty() {
        "none".to_string()
    } else {
        names(items)
    }
}
