//! MATLAB MAT-files of level 5 (`save` as `-v6` or `-v7`, compressed or not; read by
//! the `matfile` crate): one numeric variable holds the poses, tool to tracker, in one
//! of these layouts (MATLAB's sizes, rows x columns):
//!
//! | size | layout |
//! | --- | --- |
//! | `4 x 4 x n` | one 4x4 matrix `[R t; 0 0 0 1]` per page |
//! | `3 x 4 x n` | one 3x4 matrix `[R t]` per page |
//! | `4n x 4` | 4x4 matrices stacked vertically (every fourth row `0 0 0 1`) |
//! | `3n x 4` | 3x4 matrices `[R t]` stacked vertically |
//! | `n x 16` | one 4x4 matrix per row, row-major (`reshape(T', 1, 16)`) or column-major (`T(:)'`), told apart by where the `0 0 0 1` row is |
//! | `n x 7` | position and quaternion per row, in the column order the caller names (`x,y,z,qw,qx,qy,qz` or `x,y,z,qx,qy,qz,qw`, ...): a MAT-file does not say it, and it is never guessed |
//!
//! Without a variable named, the only variable of at least two poses that fits a
//! layout is read; with several, the error lists them. Poses whose numbers are all NaN
//! (how MATLAB code often marks a lost tool) are skipped. v7.3 files are HDF5 and are
//! refused with the way to save them as v7; v4 files are refused. Units are the
//! file's, unstated.

use crate::columns::{classify, Role};
use crate::format::{Format, FormatInfo};
use crate::reader::{Confidence, Opened, Plan, PoseFormat, Probe, Source};
use crate::{PoseRecord, ReadError, ReadOptions, RecordIter};
use nalgebra::{Matrix3, Vector3};
use pivotcal_core::{Pose, SkipReason, Tool, Tracker};
use std::sync::Arc;

/// Tolerance of the `0 0 0 1` row that tells the matrix layouts apart.
const BOTTOM_TOL: f64 = 1e-6;

/// How a variable holds its poses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Layout {
    /// `4 x 4 x n` or `3 x 4 x n`: `rows` is 4 or 3.
    Pages { rows: usize },
    /// `4n x 4` or `3n x 4`.
    Stacked { rows: usize },
    /// `n x 16`, row-major.
    RowMajor16,
    /// `n x 16`, column-major.
    ColMajor16,
    /// `n x 7`, position and quaternion in an order to be named.
    Rows7,
}

impl Layout {
    fn describe(self) -> &'static str {
        match self {
            Layout::Pages { rows: 4 } => "4x4 matrix per page",
            Layout::Pages { .. } => "3x4 matrix per page",
            Layout::Stacked { rows: 4 } => "stacked 4x4 matrices",
            Layout::Stacked { .. } => "stacked 3x4 matrices",
            Layout::RowMajor16 => "4x4 matrix per row, row-major",
            Layout::ColMajor16 => "4x4 matrix per row, column-major",
            Layout::Rows7 => "position and quaternion per row",
        }
    }
}

/// A numeric variable: name, MATLAB size, values in MATLAB's column-major order.
struct Variable {
    name: String,
    size: Vec<usize>,
    data: Option<Vec<f64>>,
}

impl Variable {
    fn size_text(&self) -> String {
        self.size
            .iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join("x")
    }

    fn shown(&self) -> String {
        match self.fit() {
            Ok((layout, n)) => format!(
                "{} ({}, {n} pose(s), {})",
                self.name,
                self.size_text(),
                layout.describe()
            ),
            Err(_) => format!("{} ({})", self.name, self.size_text()),
        }
    }

    /// Element `(i, j)` of a 2-D variable.
    fn at(&self, data: &[f64], i: usize, j: usize) -> f64 {
        data[i + self.size[0] * j]
    }

    /// The layout and the number of poses, or why it holds none.
    fn fit(&self) -> Result<(Layout, usize), String> {
        let Some(data) = &self.data else {
            return Err("complex numbers are not poses".into());
        };
        let dims: Vec<usize> = {
            let mut d = self.size.clone();
            while d.len() > 2 && d.last() == Some(&1) {
                d.pop();
            }
            d
        };
        let nope = || {
            Err(format!(
                "a {} variable is not a pose layout (4x4xn, 3x4xn, 4n x 4, 3n x 4, n x 16 or n x 7)",
                self.size_text()
            ))
        };
        match dims.as_slice() {
            [r @ (3 | 4), 4, n] => Ok((Layout::Pages { rows: *r }, *n)),
            [r, 4] if *r > 0 && r % 4 == 0 && self.bottom_rows(data) => {
                Ok((Layout::Stacked { rows: 4 }, r / 4))
            }
            [r, 4] if *r > 0 && r % 3 == 0 => Ok((Layout::Stacked { rows: 3 }, r / 3)),
            [n, 16] if *n > 0 => {
                let row = |k: usize| -> [f64; 16] { std::array::from_fn(|c| self.at(data, k, c)) };
                let known = |m: &[f64; 16]| !m.iter().all(|v| v.is_nan());
                let is_bottom = |v: [f64; 4]| {
                    v[..3].iter().all(|x| x.abs() < BOTTOM_TOL) && (v[3] - 1.0).abs() < BOTTOM_TOL
                };
                let rows: Vec<[f64; 16]> = (0..*n).map(row).filter(known).collect();
                let row_major = rows.iter().all(|m| is_bottom([m[12], m[13], m[14], m[15]]));
                let col_major = rows.iter().all(|m| is_bottom([m[3], m[7], m[11], m[15]]));
                match (row_major, col_major) {
                    (true, false) => Ok((Layout::RowMajor16, *n)),
                    (false, true) => Ok((Layout::ColMajor16, *n)),
                    (true, true) => Err(format!(
                        "a {} variable whose rows read as 4x4 matrices both row- and column-major (every translation is zero), so the rotation's orientation cannot be told",
                        self.size_text()
                    )),
                    (false, false) => Err(format!(
                        "a {} variable whose rows have no 0 0 0 1 row of a 4x4 matrix, row- or column-major",
                        self.size_text()
                    )),
                }
            }
            [n, 7] if *n > 0 => Ok((Layout::Rows7, *n)),
            _ => nope(),
        }
    }

    /// Every fourth row of a `4n x 4` variable is `0 0 0 1` (or all NaN).
    fn bottom_rows(&self, data: &[f64]) -> bool {
        (0..self.size[0] / 4).all(|k| {
            let i = 4 * k + 3;
            let v: [f64; 4] = std::array::from_fn(|j| self.at(data, i, j));
            v.iter().all(|x| x.is_nan())
                || (v[..3].iter().all(|x| x.abs() < BOTTOM_TOL) && (v[3] - 1.0).abs() < BOTTOM_TOL)
        })
    }
}

/// The MAT-file's numeric variables.
/// The most a MAT-file may hold, as stored and as inflated: the parser keeps the whole
/// file and every inflated variable in memory, so this bounds what a file, hostile or
/// not, can make pivotcal allocate. A gibibyte holds about 8 million poses as 4x4
/// matrices; longer recordings belong in a streamed format (CSV, PLUS).
pub(crate) const MAX_MAT_BYTES: u64 = 1 << 30;

fn variables(src: Source<'_>) -> Result<Vec<Variable>, ReadError> {
    let size = std::fs::metadata(src.path)
        .map_err(|e| ReadError::read(src.file, None, &e))?
        .len();
    if size > MAX_MAT_BYTES {
        return Err(ReadError::header(
            src.file,
            None,
            format!(
                "the MAT-file is {size} bytes, more than the {MAX_MAT_BYTES} a MAT-file may have here (it is read into memory whole); save the poses as CSV for a recording this long"
            ),
        ));
    }
    let bytes = std::fs::read(src.path).map_err(|e| ReadError::read(src.file, None, &e))?;
    if bytes.is_empty() {
        return Err(ReadError::Empty {
            file: src.file.to_string(),
            format: Format::of(&Mat),
        });
    }
    let text = &bytes[..bytes.len().min(116)];
    if text.starts_with(b"MATLAB 7.3 MAT-file") || bytes.get(512..520) == Some(b"\x89HDF\r\n\x1a\n")
    {
        return Err(ReadError::MatVersion73 {
            file: src.file.to_string(),
        });
    }
    if !text.starts_with(b"MATLAB 5.0 MAT-file") || bytes.len() < 128 {
        return Err(ReadError::header(
            src.file,
            None,
            "not a MAT-file of level 5 (its first bytes should read \"MATLAB 5.0 MAT-file\"; v4 files are not read)",
        ));
    }
    check_elements(&bytes).map_err(|problem| ReadError::header(src.file, None, problem))?;
    let mat = matfile::MatFile::parse(&bytes[..]).map_err(|e| {
        ReadError::header(src.file, None, format!("the MAT-file does not parse: {e}"))
    })?;
    Ok(mat
        .arrays()
        .iter()
        .map(|a| Variable {
            name: a.name().to_string(),
            size: a.size().clone(),
            data: real_values(a.data()),
        })
        .collect())
}

/// Walks the top-level data elements of a level-5 file: each must be a variable
/// (`miMATRIX`, or `miCOMPRESSED` in v7) and end within the file, so that a file cut off
/// is refused as such (the parser would drop its last variable without a word).
fn check_elements(bytes: &[u8]) -> Result<(), String> {
    let little = match &bytes[126..128] {
        b"IM" => true,
        b"MI" => false,
        other => {
            return Err(format!(
                "the header's endian indicator is {:?}, not \"IM\" or \"MI\"",
                String::from_utf8_lossy(other)
            ))
        }
    };
    let word = |at: usize| -> u32 {
        let b: [u8; 4] = bytes[at..at + 4].try_into().expect("four bytes");
        if little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        }
    };
    let mut at = 128;
    let mut k = 0;
    let mut inflated = 0u64;
    while at < bytes.len() {
        k += 1;
        if bytes.len() - at < 8 {
            return Err(format!(
                "the file is cut off inside the tag of variable {k}"
            ));
        }
        let (kind, size) = (word(at), word(at + 4) as usize);
        if kind != 14 && kind != 15 {
            return Err(format!(
                "data element {k} (at byte {at}) is of type {kind}, not a variable (miMATRIX 14 or miCOMPRESSED 15)"
            ));
        }
        let end = at + 8 + size;
        if end > bytes.len() {
            return Err(format!(
                "the file is cut off: variable {k} needs {size} bytes from byte {}, the file ends at {}",
                at + 8,
                bytes.len()
            ));
        }
        check_dimensions(&bytes[at + 8..end], kind == 15, little)
            .map_err(|problem| format!("variable {k} (at byte {at}): {problem}"))?;
        if kind == 15 {
            inflated += inflated_size(&bytes[at + 8..end], MAX_MAT_BYTES + 1 - inflated);
            if inflated > MAX_MAT_BYTES {
                return Err(format!(
                    "variable {k} (at byte {at}) inflates past {MAX_MAT_BYTES} bytes (the file's variables together may hold at most that, since they are read into memory whole): a damaged or hostile file, or a recording too long for a MAT-file here (save it as CSV)"
                ));
            }
        }
        at = if kind == 14 { end.div_ceil(8) * 8 } else { end };
    }
    Ok(())
}

/// How many bytes the zlib stream `data` inflates to, counted without keeping them, up to
/// `cap` (a stream that stops inflating early, damaged, is counted to where it stops:
/// the parser reports the damage).
fn inflated_size(data: &[u8], cap: u64) -> u64 {
    use std::io::Read;
    let Ok(decoder) = libflate::zlib::Decoder::new(data) else {
        return 0;
    };
    let mut counted = 0u64;
    let mut buf = vec![0u8; 64 * 1024];
    let mut limited = decoder.take(cap);
    while let Ok(got) = limited.read(&mut buf) {
        if got == 0 {
            break;
        }
        counted += got as u64;
    }
    counted
}

/// Bytes of a compressed variable decompressed to look at its dimensions: its tag, the
/// array flags and the dimensions of up to 1000 axes.
const DIMENSIONS_PREFIX: u64 = 4096;

/// Checks the dimensions of a variable (`data`: the bytes after its tag, zlib data when
/// `compressed`): none may be negative and their product (the element count, a 32-bit
/// number in the format) must not overflow, which the MAT-file parser does not check.
/// Anything else that is wrong is left for the parser to report.
fn check_dimensions(data: &[u8], compressed: bool, little: bool) -> Result<(), String> {
    let inflated;
    let body = if compressed {
        use std::io::Read;
        let mut prefix = Vec::new();
        let Ok(decoder) = libflate::zlib::Decoder::new(data) else {
            return Ok(());
        };
        // A stream that does not inflate is the parser's to report.
        let _ = decoder.take(DIMENSIONS_PREFIX).read_to_end(&mut prefix);
        // The inflated variable is a whole miMATRIX element: its tag first.
        inflated = prefix;
        match inflated.get(8..) {
            Some(b) => b,
            None => return Ok(()),
        }
    } else {
        data
    };
    let word = |at: usize| -> Option<u32> {
        let b: [u8; 4] = body.get(at..at + 4)?.try_into().ok()?;
        Some(if little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    };
    // The array flags (a tag and 8 bytes), then the dimensions: a tag of miINT32 (5)
    // and their bytes, or the small format (size in the upper half of the first word,
    // the data in the second).
    let (Some(first), Some(second)) = (word(16), word(20)) else {
        return Ok(());
    };
    let (kind, size, start) = if first >> 16 != 0 {
        (first & 0xffff, (first >> 16) as usize, 20)
    } else {
        (first, second as usize, 24)
    };
    if kind != 5 || size % 4 != 0 {
        return Ok(());
    }
    let dims: Vec<i32> = (0..size / 4)
        .map_while(|i| word(start + 4 * i).map(|w| w as i32))
        .collect();
    if dims.iter().any(|&d| d < 0) {
        return Err(format!("its dimensions {dims:?} include a negative one"));
    }
    if dims
        .iter()
        .try_fold(1i32, |n, &d| n.checked_mul(d))
        .is_none()
    {
        return Err(format!(
            "its dimensions {dims:?} make more than 2^31 elements, more than a MAT-file holds"
        ));
    }
    Ok(())
}

/// The values as `f64`, `None` for complex data.
fn real_values(d: &matfile::NumericData) -> Option<Vec<f64>> {
    use matfile::NumericData as N;
    fn conv<T: Copy + Into<f64>>(real: &[T], imag: &Option<Vec<T>>) -> Option<Vec<f64>> {
        imag.is_none()
            .then(|| real.iter().map(|&v| v.into()).collect())
    }
    match d {
        N::Double { real, imag } => conv(real, imag),
        N::Single { real, imag } => conv(real, imag),
        N::Int8 { real, imag } => conv(real, imag),
        N::UInt8 { real, imag } => conv(real, imag),
        N::Int16 { real, imag } => conv(real, imag),
        N::UInt16 { real, imag } => conv(real, imag),
        N::Int32 { real, imag } => conv(real, imag),
        N::UInt32 { real, imag } => conv(real, imag),
        N::Int64 { real, imag } => imag
            .is_none()
            .then(|| real.iter().map(|&v| v as f64).collect()),
        N::UInt64 { real, imag } => imag
            .is_none()
            .then(|| real.iter().map(|&v| v as f64).collect()),
    }
}

/// The variable `opts` names, or the only one that fits with at least two poses.
fn choose<'v>(
    vars: &'v [Variable],
    src: Source<'_>,
    opts: &ReadOptions,
) -> Result<(&'v Variable, Layout, usize), ReadError> {
    let present = || vars.iter().map(Variable::shown).collect::<Vec<_>>();
    if let Some(want) = &opts.variable {
        let v = vars
            .iter()
            .find(|v| v.name == *want)
            .or_else(|| vars.iter().find(|v| v.name.eq_ignore_ascii_case(want)))
            .ok_or_else(|| ReadError::VariableNotFound {
                file: src.file.to_string(),
                wanted: Some(want.clone()),
                problem: format!("no numeric variable \"{want}\""),
                present: present(),
            })?;
        let (layout, n) = v.fit().map_err(|why| ReadError::VariableNotFound {
            file: src.file.to_string(),
            wanted: Some(want.clone()),
            problem: format!("variable \"{}\" holds no poses: {why}", v.name),
            present: present(),
        })?;
        return Ok((v, layout, n));
    }
    let fits: Vec<(&Variable, Layout, usize)> = vars
        .iter()
        .filter_map(|v| v.fit().ok().map(|(l, n)| (v, l, n)))
        .filter(|&(_, _, n)| n >= 2)
        .collect();
    match fits.as_slice() {
        [one] => Ok(*one),
        [] => Err(ReadError::VariableNotFound {
            file: src.file.to_string(),
            wanted: None,
            problem: "no variable holds two or more poses (4x4xn, 3x4xn, 4n x 4, 3n x 4, n x 16 or n x 7)".into(),
            present: present(),
        }),
        many => Err(ReadError::SeveralVariables {
            file: src.file.to_string(),
            variables: many.iter().map(|(v, _, _)| v.shown()).collect(),
        }),
    }
}

/// The 7 column names of an `n x 7` variable: where x, y, z, qw, qx, qy, qz are.
fn seven_columns(src: Source<'_>, names: &[String]) -> Result<([usize; 3], [usize; 4]), ReadError> {
    let bad = |problem: String| ReadError::ColumnNames {
        file: src.file.to_string(),
        problem,
    };
    if names.len() != 7 {
        return Err(bad(format!(
            "an n x 7 variable needs 7 names (x, y, z, qw, qx, qy, qz in its order), not {}",
            names.len()
        )));
    }
    let mut at: [Option<usize>; 7] = [None; 7];
    for (i, n) in names.iter().enumerate() {
        let slot = match classify(n) {
            Some((p, role)) if p.is_empty() => match role {
                Role::X => 0,
                Role::Y => 1,
                Role::Z => 2,
                Role::Qw => 3,
                Role::Qx => 4,
                Role::Qy => 5,
                Role::Qz => 6,
                _ => usize::MAX,
            },
            _ => usize::MAX,
        };
        if slot == usize::MAX {
            return Err(bad(format!(
                "\"{}\" is none of x, y, z, qw, qx, qy, qz",
                n.trim()
            )));
        }
        if at[slot].replace(i).is_some() {
            return Err(bad(format!("\"{}\" is named twice", n.trim())));
        }
    }
    let a = at.map(|v| v.expect("seven distinct names fill seven slots"));
    Ok(([a[0], a[1], a[2]], [a[3], a[4], a[5], a[6]]))
}

/// One pose's numbers: a 3x4 `[R t]` row-major, or position and quaternion.
enum Numbers {
    Matrix([f64; 12]),
    Quat([f64; 3], [f64; 4]),
}

/// The poses of the chosen variable, in order.
fn poses(
    v: &Variable,
    layout: Layout,
    n: usize,
    order: Option<([usize; 3], [usize; 4])>,
) -> Vec<Numbers> {
    let data = v.data.as_deref().expect("a fitting variable is real");
    (0..n)
        .map(|k| {
            let m = |r: usize, c: usize| -> f64 {
                match layout {
                    Layout::Pages { rows } => data[r + rows * c + rows * 4 * k],
                    Layout::Stacked { rows } => v.at(data, rows * k + r, c),
                    Layout::RowMajor16 => v.at(data, k, 4 * r + c),
                    Layout::ColMajor16 => v.at(data, k, r + 4 * c),
                    Layout::Rows7 => unreachable!("quaternion rows are read below"),
                }
            };
            match (layout, order) {
                (Layout::Rows7, Some((t, q))) => {
                    Numbers::Quat(t.map(|c| v.at(data, k, c)), q.map(|c| v.at(data, k, c)))
                }
                _ => Numbers::Matrix(std::array::from_fn(|i| m(i / 4, i % 4))),
            }
        })
        .collect()
}

/// The records of a variable, built once at open.
struct MatPlan {
    records: Arc<Vec<Result<PoseRecord, ReadError>>>,
}

impl Plan for MatPlan {
    fn records(&self, _src: Source<'_>) -> Result<RecordIter, ReadError> {
        let all = Arc::clone(&self.records);
        let mut k = 0;
        let mut done = false;
        Ok(Box::new(std::iter::from_fn(move || {
            if done {
                return None;
            }
            let r = all.get(k)?.clone();
            k += 1;
            done = r.is_err();
            Some(r)
        })))
    }
}

/// A pose from its numbers: skipped when all are NaN, an error naming the pose when
/// they do not make one.
fn record(
    file: &str,
    variable: &str,
    k: usize,
    numbers: &Numbers,
) -> Result<PoseRecord, ReadError> {
    let values: Vec<f64> = match numbers {
        Numbers::Matrix(m) => m.to_vec(),
        Numbers::Quat(t, q) => t.iter().chain(q).copied().collect(),
    };
    let pose: Result<Pose<Tool, Tracker>, SkipReason> = if values.iter().all(|v| v.is_nan()) {
        Err(SkipReason::Empty { tool: None })
    } else {
        let made = match numbers {
            Numbers::Matrix(m) => Pose::new(
                Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]),
                Vector3::new(m[3], m[7], m[11]),
            ),
            Numbers::Quat(t, q) => Pose::from_quaternion(*t, *q),
        };
        Ok(made.map_err(|error| ReadError::InvalidPose {
            file: file.to_string(),
            line: k + 1,
            subject: Some(format!("variable {variable}, pose {}", k + 1)),
            error,
        })?)
    };
    Ok(PoseRecord {
        index: k,
        line: k + 1,
        time: None,
        pose,
        reference: None,
    })
}

/// MATLAB MAT-files.
pub(crate) struct Mat;

impl FormatInfo for Mat {
    fn name(&self) -> &'static str {
        "mat"
    }

    fn aliases(&self) -> &'static [&'static str] {
        &["matlab"]
    }

    fn description(&self) -> &'static str {
        "MATLAB MAT-file (v5, v7): a variable of 4x4 or 3x4 poses, or n x 16 / n x 7 rows"
    }

    fn takes_column_names(&self) -> bool {
        true
    }

    fn reads_variables(&self) -> bool {
        true
    }
}

impl PoseFormat for Mat {
    fn detect(&self, probe: &Probe<'_>) -> Option<Confidence> {
        if probe.starts_with(b"MATLAB 5.0 MAT-file") || probe.starts_with(b"MATLAB 7.3 MAT-file") {
            Some(Confidence::Content)
        } else {
            probe
                .has_extension(&[".mat"])
                .then_some(Confidence::Extension)
        }
    }

    /// Reads the variables, chooses one, and builds its poses.
    fn open(&self, src: Source<'_>, opts: &ReadOptions) -> Result<Opened, ReadError> {
        let vars = variables(src)?;
        if let Some(wanted) = &opts.tool {
            // A MAT-file holds variables, not named tools: never ignore the name.
            return Err(ReadError::ToolNotFound {
                file: src.file.to_string(),
                line: None,
                role: crate::ToolRole::Tool,
                wanted: wanted.clone(),
                present: Vec::new(),
            });
        }
        let (v, layout, n) = choose(&vars, src, opts)?;
        let order = match (layout, &opts.columns) {
            (Layout::Rows7, Some(names)) => Some(seven_columns(src, names)?),
            (Layout::Rows7, None) => {
                return Err(ReadError::ColumnOrderNeeded {
                    file: src.file.to_string(),
                    variable: v.name.clone(),
                    rows: n,
                })
            }
            (_, Some(_)) => {
                return Err(ReadError::ColumnNames {
                    file: src.file.to_string(),
                    problem: format!(
                    "variable \"{}\" holds matrices ({}); column names apply to n x 7 rows only",
                    v.name,
                    layout.describe()
                ),
                })
            }
            (_, None) => None,
        };
        let numbers = poses(v, layout, n, order);
        let records: Vec<Result<PoseRecord, ReadError>> = numbers
            .iter()
            .enumerate()
            .map(|(k, p)| record(src.file, &v.name, k, p))
            .collect();
        Ok(Opened {
            plan: Box::new(MatPlan {
                records: Arc::new(records),
            }),
            units: None,
            description: format!(
                "MATLAB MAT-file, variable \"{}\" ({}, {})",
                v.name,
                v.size_text(),
                layout.describe()
            ),
            has_time: false,
        })
    }
}
