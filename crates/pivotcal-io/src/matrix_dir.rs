//! A directory of text files, one 4x4 matrix each: how scikit-surgerycalibration and
//! NifTK store a tracking recording. Files are taken in file-name order; the "line" of a
//! record is its 1-based position in that order, and errors name the file. Hidden files
//! are skipped, and when some files end in `.txt` only those are read.

use crate::error::Problem;
use crate::{Format, PoseRecord, ReadError};
use pivotcal_core::Pose;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Largest matrix file read: a 4x4 matrix in text is a few hundred bytes.
const MAX_FILE: u64 = 1 << 20;

/// The sorted file list (names only; matrices are read while iterating).
#[derive(Clone)]
pub(crate) struct DirPlan {
    display: String,
    files: Arc<Vec<(String, PathBuf)>>,
}

impl DirPlan {
    pub(crate) fn len(&self) -> usize {
        self.files.len()
    }

    /// Records of files `range` (indices relative to the range start).
    pub(crate) fn records(&self, range: Range<usize>) -> DirRecords {
        DirRecords {
            plan: self.clone(),
            next: range.start,
            end: range.end,
            first: range.start,
            done: false,
        }
    }
}

fn join(display: &str, name: &str) -> String {
    if display.ends_with('/') {
        format!("{display}{name}")
    } else {
        format!("{display}/{name}")
    }
}

pub(crate) fn open(path: &Path, display: &str) -> Result<DirPlan, ReadError> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(path).map_err(|e| ReadError::open(display, &e))? {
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
    if files
        .iter()
        .any(|(n, _)| n.to_ascii_lowercase().ends_with(".txt"))
    {
        files.retain(|(n, _)| n.to_ascii_lowercase().ends_with(".txt"));
    }
    files.sort_by(|a, b| a.0.cmp(&b.0));
    if files.is_empty() {
        return Err(ReadError::Empty {
            file: display.to_string(),
            format: Format::MatrixDir,
        });
    }
    Ok(DirPlan {
        display: display.to_string(),
        files: Arc::new(files),
    })
}

/// Iterator over a range of the directory's files. Stops after the first error.
pub(crate) struct DirRecords {
    plan: DirPlan,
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
        let (name, path) = &self.plan.files[i];
        let file = || join(&self.plan.display, name);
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
            Err(problem) => {
                self.done = true;
                Some(Err(problem.at(&file(), i + 1)))
            }
        }
    }
}
