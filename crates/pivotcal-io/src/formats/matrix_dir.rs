//! A directory of text files, one 4x4 matrix each: how scikit-surgerycalibration and
//! NifTK store a tracking recording. Files are taken in file-name order; the "line" of a
//! record is its 1-based position in that order, and errors name the file. Hidden files
//! are skipped, and when some files end in `.txt` only those are read.

use crate::error::Problem;
use crate::format::FormatInfo;
use crate::reader::{Confidence, Opened, Plan, PoseFormat, Probe, Source};
use crate::{Format, PoseRecord, ReadError, ReadOptions, RecordIter};
use pivotcal_core::Pose;
use std::ops::Range;
use std::path::PathBuf;
use std::sync::Arc;

/// Largest matrix file read: a 4x4 matrix in text is a few hundred bytes.
const MAX_FILE: u64 = 1 << 20;

/// The sorted file list (names only; matrices are read while iterating).
struct DirPlan {
    files: Arc<Vec<(String, PathBuf)>>,
}

impl DirPlan {
    /// Records of files `range` (indices relative to the range start).
    fn part(&self, display: &str, range: Range<usize>) -> RecordIter {
        Box::new(DirRecords {
            display: display.to_string(),
            files: Arc::clone(&self.files),
            next: range.start,
            end: range.end,
            first: range.start,
            done: false,
        })
    }
}

/// Splittable by file.
impl Plan for DirPlan {
    fn records(&self, src: Source<'_>) -> Result<RecordIter, ReadError> {
        Ok(self.part(src.file, 0..self.files.len()))
    }

    fn chunks(&self, src: Source<'_>, n: usize) -> Result<Vec<RecordIter>, ReadError> {
        let len = self.files.len();
        let n = n.clamp(1, len.max(1));
        Ok((0..n)
            .map(|k| self.part(src.file, len * k / n..len * (k + 1) / n))
            .collect())
    }
}

fn join(display: &str, name: &str) -> String {
    if display.ends_with('/') {
        format!("{display}{name}")
    } else {
        format!("{display}/{name}")
    }
}

/// Directories of matrix files.
pub(crate) struct MatrixDir;

impl FormatInfo for MatrixDir {
    fn name(&self) -> &'static str {
        "matrix-dir"
    }

    fn description(&self) -> &'static str {
        "a directory of text files, one 4x4 matrix each (scikit-surgery, NifTK)"
    }

    fn reads_directory(&self) -> bool {
        true
    }
}

impl PoseFormat for MatrixDir {
    /// Every directory: it is the only format that reads one.
    fn detect(&self, _probe: &Probe<'_>) -> Option<Confidence> {
        Some(Confidence::Content)
    }

    /// Lists the matrix files.
    fn open(&self, src: Source<'_>, _opts: &ReadOptions) -> Result<Opened, ReadError> {
        let display = src.file;
        let mut files = Vec::new();
        for entry in std::fs::read_dir(src.path).map_err(|e| ReadError::open(display, &e))? {
            let entry = entry.map_err(|e| ReadError::read(display, None, &e))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') {
                continue;
            }
            let p = entry.path();
            if p.is_file() {
                files.push((name, p));
            }
        }
        // Where matrix files are `.txt` (scikit-surgery, NifTK), other files (a README,
        // `.DS_Store`, a results file of another extension) are not frames.
        let txt = |n: &str| n.to_ascii_lowercase().ends_with(".txt");
        if files.iter().any(|(n, _)| txt(n)) {
            files.retain(|(n, _)| txt(n));
        }
        files.sort_by(|a, b| a.0.cmp(&b.0));
        if files.is_empty() {
            return Err(ReadError::Empty {
                file: display.to_string(),
                format: Format::of(&MatrixDir),
            });
        }
        Ok(Opened {
            description: format!("directory of {} matrix files", files.len()),
            plan: Box::new(DirPlan {
                files: Arc::new(files),
            }),
            units: None,
            has_time: false,
        })
    }
}

/// Iterator over a range of the directory's files. Stops after the first error.
struct DirRecords {
    display: String,
    files: Arc<Vec<(String, PathBuf)>>,
    next: usize,
    end: usize,
    first: usize,
    done: bool,
}

/// The 16 (or 12) numbers of a matrix file: separated by blanks, commas or semicolons,
/// with `#` comments and brackets (`[[1, 0, ...]]`, as numpy prints) ignored.
fn parse_matrix(text: &str) -> Result<Vec<f64>, Problem> {
    let mut values = Vec::with_capacity(16);
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("");
        for tok in line.split(|c: char| c.is_whitespace() || matches!(c, ',' | ';' | '[' | ']')) {
            if tok.is_empty() {
                continue;
            }
            let v: f64 = tok.parse().map_err(|_| Problem::NotANumber {
                field: "the matrix".to_string(),
                text: crate::lines::show(tok.as_bytes()),
            })?;
            values.push(v);
            if values.len() > 16 {
                return Err(Problem::syntax(
                    "more than 16 numbers: expected one 4x4 matrix per file",
                ));
            }
        }
    }
    Ok(values)
}

impl Iterator for DirRecords {
    type Item = Result<PoseRecord, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done || self.next >= self.end {
            return None;
        }
        let i = self.next;
        self.next += 1;
        let (name, path) = &self.files[i];
        let file = || join(&self.display, name);
        let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        if size > MAX_FILE {
            self.done = true;
            let problem = format!("file of {size} bytes is too large to be one matrix");
            return Some(Err(Problem::syntax(problem).at(&file(), i + 1)));
        }
        let text = match std::fs::read(path) {
            Ok(b) => String::from_utf8_lossy(&b).into_owned(),
            Err(e) => {
                self.done = true;
                return Some(Err(ReadError::read(&file(), Some(i + 1), &e)));
            }
        };
        let invalid = |error| Problem::InvalidPose {
            subject: None,
            error,
        };
        let pose = parse_matrix(&text).and_then(|v| match v.len() {
            16 => Pose::from_row_major_4x4(&v).map_err(invalid),
            12 => Pose::from_row_major_3x4(&v).map_err(invalid),
            n => Err(Problem::syntax(format!(
                "{n} numbers: expected a 4x4 matrix (16 numbers, row-major)"
            ))),
        });
        match pose {
            Ok(p) => Some(Ok(PoseRecord {
                index: i - self.first,
                line: i + 1,
                time: None,
                pose: Ok(p),
                reference: None,
            })),
            // The directory's last file, cut short (no end of line) while the
            // recorder wrote it: left out, and said so by the caller.
            Err(_) if i + 1 == self.files.len() && !text.ends_with('\n') => {
                self.done = true;
                Some(Ok(PoseRecord {
                    index: i - self.first,
                    line: i + 1,
                    time: None,
                    pose: Err(pivotcal_core::SkipReason::CutShort { line: i + 1 }),
                    reference: None,
                }))
            }
            Err(problem) => {
                self.done = true;
                Some(Err(problem.at(&file(), i + 1)))
            }
        }
    }
}
