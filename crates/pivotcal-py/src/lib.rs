//! The native module `pivotcal._pivotcal` of the `pivotcal` Python package.
//!
//! Every calibration goes through [`pivotcal_engine::calibrate_with_data`], the function
//! the command line calls, so `Calibration.to_json()` is the document `pivotcal calibrate
//! --json` prints and `Calibration.report(path)` writes the page of `--report` (drawn by
//! `pivotcal_report`). The Python layer (`python/pivotcal/__init__.py`) turns what users
//! pass (array-likes, `(R, t)` tuples, paths) into C-contiguous float64 arrays of shape
//! `(N, 4, 4)` or a path string; this module checks them again, so a wrong shape or a
//! NaN is a `ValueError`, never a crash. The solve runs with the GIL released.
#![deny(missing_docs)]

use nalgebra::{Matrix3, Rotation3, Vector3};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray3, PyUntypedArrayMethods};
use pivotcal_core::plan as planning;
use pivotcal_core::{
    Accumulator, Batch, NoiseModel, Pose, Reference, ReferenceMotion, ResidualStats, Simulation,
    SkipReason, Solution, Tool, Tracker,
};
use pivotcal_engine::{
    parts_in_memory, Duplicates, Error, FileSource, Input, Limits, Method, Options, PairingRule,
    PoseSource, Poses, Records, ReferencePairing, Report, ReportData, Robust, UnknownChoice,
};
use pivotcal_io::{Format, PoseRecord, ReadError, ReadOptions, Recording};
use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

create_exception!(
    pivotcal,
    DegenerateError,
    PyValueError,
    "The poses cannot give a calibration (the command line's exit code 3): too few poses, (nearly) one orientation throughout, rotation about a single axis, no consensus. `reason` says why."
);
create_exception!(
    pivotcal,
    FormatError,
    PyValueError,
    "A recording cannot be read: `file` and `line` (None where there is none) say where, the message what."
);

/// The name of arrays handed in, in results and messages.
const IN_MEMORY: &str = "poses";
/// The reference's name for arrays of reference poses.
const ARRAY_REFERENCE: &str = "reference";

fn format_error(py: Python<'_>, e: &ReadError) -> PyErr {
    let err = FormatError::new_err(e.to_string());
    let v = err.value(py);
    let _ = v.setattr("file", e.file());
    let _ = v.setattr("line", e.line());
    err
}

fn engine_error(py: Python<'_>, e: Error) -> PyErr {
    match &e {
        Error::Read(r) => format_error(py, r),
        Error::NoCalibration { source, .. } | Error::NoShaft { source, .. } => {
            let err = DegenerateError::new_err(e.to_string());
            let _ = err.value(py).setattr("reason", source.to_string());
            err
        }
        Error::Spool(_) => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A C-contiguous `(N, 4, 4)` array's numbers, refusing any other shape.
fn slice<'a>(what: &str, a: &'a PyReadonlyArray3<'_, f64>) -> PyResult<&'a [f64]> {
    let shape = a.shape();
    if shape[1] != 4 || shape[2] != 4 {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape (N, 4, 4), not {shape:?}"
        )));
    }
    a.as_slice()
        .map_err(|_| PyValueError::new_err(format!("{what} must be C-contiguous")))
}

/// What the poses argument names: a file, or arrays (tool and, optionally, reference).
enum Given<'py> {
    File(String),
    Arrays(
        PyReadonlyArray3<'py, f64>,
        Option<PyReadonlyArray3<'py, f64>>,
    ),
}

impl<'py> Given<'py> {
    fn new(poses: &Bound<'py, PyAny>, reference: Option<&Bound<'py, PyAny>>) -> PyResult<Self> {
        if let Ok(path) = poses.extract::<String>() {
            return Ok(Given::File(path));
        }
        let tool = poses.extract::<PyReadonlyArray3<'py, f64>>().map_err(|_| {
            PyValueError::new_err("poses must be a float64 array of shape (N, 4, 4) or a path")
        })?;
        let reference = match reference {
            None => None,
            Some(r) => Some(r.extract::<PyReadonlyArray3<'py, f64>>().map_err(|_| {
                PyValueError::new_err(
                    "with poses as an array, reference must be a float64 array of shape (N, 4, 4)",
                )
            })?),
        };
        Ok(Given::Arrays(tool, reference))
    }
}

/// Checks every pose of an `(N, 4, 4)` array's numbers (in parallel parts); the error
/// names the first bad one.
fn check_matrices<F: pivotcal_core::Frame, T: pivotcal_core::Frame>(
    what: &str,
    data: &[f64],
) -> Result<(), String> {
    let n = data.len() / 16;
    let bad = in_parts(n, |a, b| {
        (a..b).find_map(|i| {
            Pose::<F, T>::from_row_major_4x4(&data[16 * i..16 * i + 16])
                .err()
                .map(|e| (i, e))
        })
    })
    .into_iter()
    .flatten()
    .next();
    match bad {
        Some((i, e)) => Err(format!("{what}[{i}] (of {n}): {e}")),
        None => Ok(()),
    }
}

/// Arrays of poses as the engine's source, read in place: each pass makes the records
/// as it goes (no copy of the poses is kept), in parallel parts.
struct ArraySource<'a> {
    tool: &'a [f64],
    reference: Option<&'a [f64]>,
}

impl<'a> ArraySource<'a> {
    /// Checks every pose (and that there is one reference pose per tool pose).
    fn new(tool: &'a [f64], reference: Option<&'a [f64]>) -> Result<Self, String> {
        check_matrices::<Tool, Tracker>("poses", tool)?;
        if let Some(r) = reference {
            if r.len() != tool.len() {
                return Err(format!(
                    "reference holds {} poses and poses {}: one reference pose per tool pose",
                    r.len() / 16,
                    tool.len() / 16
                ));
            }
            check_matrices::<Reference, Tracker>("reference", r)?;
        }
        Ok(ArraySource { tool, reference })
    }

    fn record(&self, i: usize, index: usize) -> PoseRecord {
        PoseRecord {
            index,
            line: i + 1,
            time: None,
            pose: checked(&self.tool[16 * i..16 * i + 16]),
            reference: self.reference.map(|r| checked(&r[16 * i..16 * i + 16])),
        }
    }
}

/// The pose of 16 numbers [`ArraySource::new`] has checked: the rotation is taken as it
/// is (a second orthonormality test per pass would be most of a pass's time).
#[inline]
fn checked<F: pivotcal_core::Frame>(m: &[f64]) -> Result<Pose<F, Tracker>, SkipReason> {
    let r = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    Pose::from_rotation(
        &Rotation3::from_matrix_unchecked(r),
        Vector3::new(m[3], m[7], m[11]),
    )
    .map_err(|e| SkipReason::InvalidPose {
        tool: None,
        problem: e.summary(),
    })
}

impl PoseSource for ArraySource<'_> {
    fn name(&self) -> &str {
        IN_MEMORY
    }

    fn description(&self) -> String {
        "poses in memory".to_string()
    }

    fn units(&self) -> Option<&str> {
        None
    }

    fn pairing(&self) -> Option<ReferencePairing> {
        self.reference.map(|_| ReferencePairing {
            reference: ARRAY_REFERENCE.to_string(),
            rule: PairingRule::SameRow,
            max_gap_s: None,
            largest_gap_s: 0.0,
        })
    }

    fn parts(&self, n: usize) -> Result<Vec<Records<'_>>, Error> {
        Ok(parts_in_memory(self.tool.len() / 16, n, |i, index| {
            self.record(i, index)
        }))
    }

    fn cheap_to_reread(&self) -> bool {
        true
    }
}

/// Poses in memory for the engine (a copy), from an array's numbers.
fn in_memory(tool: &[f64]) -> Result<Poses, String> {
    check_matrices::<Tool, Tracker>("spin", tool)?;
    let poses: Vec<Pose<Tool, Tracker>> = tool
        .chunks_exact(16)
        .filter_map(|m| Pose::from_row_major_4x4(m).ok())
        .collect();
    Ok(Poses::new(IN_MEMORY, &poses))
}

fn read_options(
    tool: Option<String>,
    reference: Option<String>,
    format: Option<&str>,
    columns: Option<Vec<String>>,
) -> PyResult<ReadOptions> {
    let format = match format {
        None => None,
        Some(f) => Some(f.parse::<Format>().map_err(|e| {
            PyValueError::new_err(format!(
                "{e}; formats: {}",
                Format::ALL
                    .iter()
                    .map(|f| f.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?),
    };
    Ok(ReadOptions {
        format,
        columns,
        tool,
        reference,
        // A MAT-file's only variable that holds poses is read.
        ..ReadOptions::default()
    })
}

/// The tracker kind named by `tracker_kind`, or the error naming the choices.
fn kind(name: &str) -> PyResult<pivotcal_core::accuracy::TrackerKind> {
    name.parse()
        .map_err(|e: String| PyValueError::new_err(format!("tracker_kind: {e}")))
}

/// The calibration: tip, pivot, their uncertainty, the error figures and what was left
/// out, as `pivotcal calibrate` reports them.
#[pyclass(frozen, module = "pivotcal", name = "Calibration")]
struct Calibration {
    report: Report,
    /// What the report page draws (binned in one more pass over the poses, bounded in
    /// size), and what it says about the input.
    page: Page,
}

/// What `Calibration.report` needs besides the calibration.
struct Page {
    data: Option<ReportData>,
    input: String,
    description: String,
    tool: Option<String>,
    reference: Option<String>,
    units: Option<String>,
}

impl Page {
    /// What the page says of `source`, read with `read`, and the figures' data.
    fn new(source: &dyn PoseSource, read: &ReadOptions, data: Option<ReportData>) -> Self {
        Page {
            data,
            input: source.name().to_string(),
            description: source.description(),
            tool: read.tool.clone(),
            reference: None,
            units: source.units().map(str::to_string),
        }
    }
}

fn vec3<'py>(py: Python<'py>, v: &Vector3<f64>) -> Bound<'py, PyArray1<f64>> {
    Array1::from_vec(vec![v.x, v.y, v.z]).into_pyarray(py)
}

fn mat3<'py>(py: Python<'py>, m: &Matrix3<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((3, 3), |(r, c)| m[(r, c)]).into_pyarray(py)
}

fn rows<'py, const C: usize>(py: Python<'py>, m: &[[f64; C]]) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.len(), C), |(r, c)| m[r][c]).into_pyarray(py)
}

#[pymethods]
impl Calibration {
    /// The tip in the tool frame, shape (3,), input units.
    #[getter]
    fn tip<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.report.tip)
    }

    /// The pivot in the frame named by `frame`, shape (3,) (with multi_pivot the first
    /// divot's).
    #[getter]
    fn pivot<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.report.pivot)
    }

    /// Covariance of the tip, shape (3, 3), squared input units (NaN where not
    /// estimable).
    #[getter]
    fn tip_covariance<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat3(py, &self.report.tip_covariance)
    }

    /// Covariance of the pivot, shape (3, 3).
    #[getter]
    fn pivot_covariance<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat3(py, &self.report.pivot_covariance)
    }

    /// `sqrt(sum |r|^2 / 3n)`: scikit-surgerycalibration's and MITK's "RMS".
    #[getter]
    fn rms_component(&self) -> f64 {
        self.report.rms_component
    }

    /// `sqrt(sum |r|^2 / n)`: the 3D RMS tip-to-pivot distance.
    #[getter]
    fn rms_distance(&self) -> f64 {
        self.report.rms_distance
    }

    /// `sum |r| / n`: PLUS's "error".
    #[getter]
    fn mean_distance(&self) -> f64 {
        self.report.mean_distance
    }

    /// `max |r|`.
    #[getter]
    fn max_distance(&self) -> f64 {
        self.report.max_distance
    }

    /// Every pose record read.
    #[getter]
    fn poses_total(&self) -> usize {
        self.report.poses_total
    }

    /// Poses in the final solve.
    #[getter]
    fn poses_used(&self) -> usize {
        self.report.poses_used
    }

    /// 0-based input indices of the poses not used, ascending (int64 array).
    #[getter]
    fn outliers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        Array1::from_iter(self.report.outliers.iter().map(|&i| i as i64)).into_pyarray(py)
    }

    /// Poses the robust step rejected.
    #[getter]
    fn poses_rejected(&self) -> usize {
        self.report.poses_rejected
    }

    /// Poses cut away as motion (trim, or between divots).
    #[getter]
    fn poses_trimmed(&self) -> usize {
        self.report.poses_trimmed
    }

    /// Warnings in plain words.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.report.warnings.iter().map(|w| w.to_string()).collect()
    }

    /// The estimator (`one-step`, `weighted`, ..., `multi-pivot`).
    #[getter]
    fn method(&self) -> &'static str {
        self.report.method.name()
    }

    /// The outlier handling (`auto`, `none`, ...).
    #[getter]
    fn robust(&self) -> &'static str {
        self.report.robust.name()
    }

    /// The length unit where the input states it, else None.
    #[getter]
    fn units(&self) -> Option<String> {
        self.report.units.clone()
    }

    /// The pivot's frame: `Tracker` or `Reference`.
    #[getter]
    fn frame(&self) -> &'static str {
        if self.report.in_reference() {
            "Reference"
        } else {
            "Tracker"
        }
    }

    /// TipToTool, shape (4, 4): identity rotation, the tip as translation (the matrix
    /// the `.xml`, `.tfm` and `.txt` outputs and `pivotcal send` carry).
    #[getter]
    fn tip_to_tool<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let t = self.report.tip;
        rows(py, &pivotcal_io::export::tip_to_tool([t.x, t.y, t.z]))
    }

    /// The tip frame (4, 4): origin at the tip, Z along the shaft, or None.
    #[getter]
    fn tip_transform<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.report.tip_transform.as_ref().map(|m| rows(py, m))
    }

    /// Semi-axes (3,) of the tip's 95% ellipsoid, input units, largest first; None
    /// when not estimable.
    #[getter]
    fn tip_ellipsoid_semi_axes<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.report
            .tip_ellipsoid
            .as_ref()
            .map(|e| Array1::from_vec(e.semi_axes.to_vec()).into_pyarray(py))
    }

    /// The ellipsoid's axes (3, 3), row k the unit tool-frame direction of semi-axis k.
    #[getter]
    fn tip_ellipsoid_axes<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.report
            .tip_ellipsoid
            .as_ref()
            .map(|e| rows(py, &e.axes))
    }

    /// Residual variance per coordinate, or None.
    #[getter]
    fn residual_variance(&self) -> Option<f64> {
        self.report.residual_variance
    }

    /// RMS angle of the poses used from their mean orientation (degrees), or None.
    #[getter]
    fn orientation_spread_deg(&self) -> Option<f64> {
        self.report.orientation_spread_deg
    }

    /// With multi_pivot: one pivot per divot, shape (K, 3); else None.
    #[getter]
    fn pivots<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.report.multi_pivot.as_ref().map(|m| {
            let p: Vec<[f64; 3]> = m.pivots.iter().map(|v| [v.x, v.y, v.z]).collect();
            rows(py, &p)
        })
    }

    /// With multi_pivot: the stretches resting in a divot, `(first, last, pivot)`
    /// (input indices, inclusive; an index into `pivots`); else None.
    #[getter]
    fn segments(&self) -> Option<Vec<(usize, usize, usize)>> {
        self.report.multi_pivot.as_ref().map(|m| {
            m.segments
                .iter()
                .map(|s| (s.first, s.last, s.pivot))
                .collect()
        })
    }

    /// With multi_pivot: `(from, to, distance)` for each pair of pivots; else None.
    #[getter]
    fn pivot_distances(&self) -> Option<Vec<(usize, usize, f64)>> {
        self.report.multi_pivot.as_ref().map(|m| {
            m.pivot_distances
                .iter()
                .map(|d| (d.from, d.to, d.distance))
                .collect()
        })
    }

    /// The JSON object of `pivotcal calibrate --json` (the same text, without the
    /// final newline).
    fn to_json(&self) -> String {
        self.report.to_json()
    }

    /// How the covariances were found and what they cover, as the JSON's
    /// `uncertainty`: `method`, `groups`, `correlation_poses`, `tracker_accuracy`
    /// (None when not given) and `covers` (in words); None where not reported.
    #[getter]
    fn uncertainty<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.report.uncertainty)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// The JSON object as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("json")?
            .call_method1("loads", (self.report.to_json(),))
    }

    /// Writes the report page of this calibration to `path`: the page `pivotcal
    /// calibrate --report` writes (one self-contained HTML file), the warnings in the
    /// library's words.
    fn report(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        let data = self.page.data.as_ref().ok_or_else(|| {
            PyValueError::new_err("the poses could not be read again for the report's figures")
        })?;
        let p = &self.page;
        let r = &self.report;
        let ctx = pivotcal_report::Context {
            input: &p.input,
            description: p.description.clone(),
            tool: p.tool.as_deref(),
            reference: p.reference.as_deref(),
            units: p.units.as_deref(),
            method: format!("{} (robust step: {})", r.method.name(), r.robust.name()),
            live: false,
            warning_text: pivotcal_report::plain_warning,
            accuracy_advice: "pass tracker_accuracy=MM to calibrate",
        };
        let html = py
            .allow_threads(|| pivotcal_report::render_calibration(&ctx, r, data))
            .map_err(|e| PyValueError::new_err(format!("cannot draw the report: {e}")))?;
        std::fs::write(&path, html)
            .map_err(|e| PyOSError::new_err(format!("{}: {e}", path.display())))
    }

    fn __repr__(&self) -> String {
        let r = &self.report;
        format!(
            "Calibration(tip=[{:.4}, {:.4}, {:.4}], pivot=[{:.4}, {:.4}, {:.4}], frame={:?}, rms_distance={:.4}, poses_used={} of {}, warnings={})",
            r.tip.x, r.tip.y, r.tip.z, r.pivot.x, r.pivot.y, r.pivot.z,
            self.frame(), r.rms_distance, r.poses_used, r.poses_total, r.warnings.len()
        )
    }
}

/// Runs the engine on `given` with the GIL released, keeping what the report page
/// draws.
fn run(
    py: Python<'_>,
    given: &Given<'_>,
    read: ReadOptions,
    options: Options,
) -> PyResult<(Report, Page)> {
    let layout = pivotcal_report::layout();
    let solve = |source: &dyn PoseSource| {
        let out = pivotcal_engine::calibrate_with_data(source, &options, &layout);
        let page = Page::new(source, &read, out.data.and_then(Result::ok));
        out.result.map(|r| {
            let reference = options.reference.clone();
            (r, Page { reference, ..page })
        })
    };
    match given {
        Given::File(path) => {
            let path = path.clone();
            py.allow_threads(|| {
                let source = FileSource::open(&path, &read)?;
                solve(&source)
            })
            .map_err(|e| engine_error(py, e))
        }
        Given::Arrays(tool, reference) => {
            let tool = slice("poses", tool)?;
            let reference = reference
                .as_ref()
                .map(|r| slice("reference", r))
                .transpose()?;
            let result = py.allow_threads(|| {
                let source = ArraySource::new(tool, reference).map_err(Err)?;
                solve(&source).map_err(Ok)
            });
            result.map_err(|e| match e {
                Ok(e) => engine_error(py, e),
                Err(msg) => PyValueError::new_err(msg),
            })
        }
    }
}

/// The engine's calibration; see `pivotcal.calibrate`.
#[pyfunction]
#[pyo3(signature = (poses, *, method, robust, reference, trim, multi_pivot, keep_duplicates,
    threshold, seed, trans_noise, rot_noise_deg, spin, tool, format, columns, tracker_accuracy, tracker_kind))]
#[allow(clippy::too_many_arguments)]
fn calibrate(
    py: Python<'_>,
    poses: &Bound<'_, PyAny>,
    method: &str,
    robust: &str,
    reference: Option<&Bound<'_, PyAny>>,
    trim: bool,
    multi_pivot: bool,
    keep_duplicates: bool,
    threshold: Option<f64>,
    seed: u64,
    trans_noise: Option<f64>,
    rot_noise_deg: Option<f64>,
    spin: Option<&Bound<'_, PyAny>>,
    tool: Option<String>,
    format: Option<&str>,
    columns: Option<Vec<String>>,
    tracker_accuracy: Option<f64>,
    tracker_kind: &str,
) -> PyResult<Calibration> {
    let tracker_kind = kind(tracker_kind)?;
    let method: Method = method
        .parse()
        .map_err(|e: UnknownChoice| PyValueError::new_err(e.to_string()))?;
    let robust: Robust = robust
        .parse()
        .map_err(|e: UnknownChoice| PyValueError::new_err(e.to_string()))?;
    let file_reference = reference.and_then(|r| r.extract::<String>().ok());
    let given = Given::new(
        poses,
        if file_reference.is_some() {
            None
        } else {
            reference
        },
    )?;
    let noise = match (trans_noise, rot_noise_deg) {
        (Some(t), Some(r)) => Some(NoiseModel::from_degrees(t, r)),
        (None, None) => None,
        _ => {
            return Err(PyValueError::new_err(
                "trans_noise and rot_noise_deg are given together",
            ))
        }
    };
    let read = read_options(tool, file_reference.clone(), format, columns)?;
    let reference_name = match (&given, &file_reference) {
        (Given::File(_), name) => name.clone(),
        (Given::Arrays(_, Some(_)), _) => Some(ARRAY_REFERENCE.to_string()),
        (Given::Arrays(_, None), Some(_)) => {
            return Err(PyValueError::new_err(
                "reference names a tool of a file; with poses as an array give the reference's poses as an array",
            ))
        }
        (Given::Arrays(_, None), None) => None,
    };
    let spin = match spin {
        None => None,
        Some(s) => Some(match s.extract::<String>() {
            Ok(path) => Input::File {
                path,
                read: read.clone(),
            },
            Err(_) => {
                let a = s.extract::<PyReadonlyArray3<'_, f64>>().map_err(|_| {
                    PyValueError::new_err(
                        "spin must be a float64 array of shape (N, 4, 4) or a path",
                    )
                })?;
                let poses = in_memory(slice("spin", &a)?).map_err(PyValueError::new_err)?;
                Input::Memory(poses)
            }
        }),
    };
    let options = Options {
        method,
        robust,
        trim,
        multi_pivot,
        reference: reference_name,
        spin,
        duplicates: if keep_duplicates {
            Duplicates::Keep
        } else {
            Duplicates::Drop
        },
        threshold,
        seed,
        noise,
        tracker_accuracy,
        tracker_kind,
        limits: Limits::default(),
        // The table's and the JSON's TipToTool: identity axes, as the command line.
        ..Options::default()
    };
    let (report, page) = run(py, &given, read, options)?;
    Ok(Calibration { report, page })
}

/// Runs `f` over `n` items split into one consecutive part per core, results in order.
fn in_parts<T: Send>(n: usize, f: impl Fn(usize, usize) -> T + Sync) -> Vec<T> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .clamp(1, 8);
    let parts = threads.min(n / 50_000).max(1);
    if parts == 1 {
        return vec![f(0, n)];
    }
    std::thread::scope(|s| {
        let f = &f;
        let handles: Vec<_> = (0..parts)
            .map(|k| s.spawn(move || f(n * k / parts, n * (k + 1) / parts)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a part does not panic"))
            .collect()
    })
}

/// The least share of `S_tt` (the spread of the translations) the residuals' sum of
/// squares must hold for the sums to give it without a second pass.
///
/// Why: at the solution the sum of squares is `S_tt + tip . S_Rt`, a difference of
/// two sums that nearly cancel when the residuals are small beside the motion. The
/// centred sums carry a relative rounding error near 1e-15 (growing at the very worst
/// with the batches merged, to a few 1e-12 at 10^7 poses), so a share of 1e-5 keeps the
/// figure to about 1e-10 relative (a few 1e-7 at that worst); a recording of 0.2 mm noise over a 150 mm tool holds a share near 2.5e-5.
/// Below it the residuals are summed one by one.
const ONE_PASS_SHARE: f64 = 1e-5;

/// scikit-surgerycalibration's algebraic one-step pivot calibration: least squares over
/// every pose given (none rejected, repeats kept), `(tip, pivot, rms_component)`.
///
/// It is the estimator of the engine's default method (pivotcal-core's streaming
/// `Accumulator` and `Solution::from_accumulator`, with the same refusals of degenerate
/// motion), run straight over the array in parallel parts, without the per-record
/// accounting that `calibrate` reports (skips, duplicates, outliers): with every pose
/// kept there is nothing to account for. One pass when the sums give the residual
/// figure to 1e-10 ([`ONE_PASS_SHARE`]), a second over the residuals otherwise. The
/// tests check that it equals `calibrate(poses, robust="none", keep_duplicates=True)`
/// and that the figure is its definition from small noise to large.
#[pyfunction]
fn pivot_calibration(
    py: Python<'_>,
    matrices: PyReadonlyArray3<'_, f64>,
) -> PyResult<(Vec<f64>, Vec<f64>, f64)> {
    let data = slice("tracking_matrices", &matrices)?;
    let n = data.len() / 16;
    let result = py.allow_threads(|| {
        // Pass 1: check each pose and accumulate it; a part stops at its first bad pose.
        let mut acc = Accumulator::<Tracker>::new();
        for part in in_parts(n, |a, b| {
            let mut acc = Accumulator::<Tracker>::new();
            let mut batch = Batch::<Tracker>::new();
            for i in a..b {
                match Pose::<Tool, Tracker>::from_row_major_4x4(&data[16 * i..16 * i + 16]) {
                    Ok(p) => {
                        if batch.add(&p) {
                            acc.flush(&mut batch);
                        }
                    }
                    Err(e) => return Err(format!("tracking_matrices[{i}] (of {n}): {e}")),
                }
            }
            acc.flush(&mut batch);
            Ok(acc)
        }) {
            acc.merge(&part.map_err(Err)?);
        }
        let solution = Solution::from_accumulator(&acc).map_err(Ok)?;
        if solution.sum_squares >= ONE_PASS_SHARE * acc.s_tt() {
            let rms = (solution.sum_squares / (3.0 * acc.len() as f64)).sqrt();
            return Ok((solution, rms));
        }
        // Pass 2: the residuals of the checked poses, when the sums' figure would have
        // lost too many digits.
        let (tip, pivot) = (solution.tip.coords, solution.pivot.coords);
        let mut stats = ResidualStats::new();
        for part in in_parts(n, |a, b| {
            let mut s = ResidualStats::new();
            for m in data[16 * a..16 * b].chunks_exact(16) {
                let r = Vector3::new(
                    m[0] * tip.x + m[1] * tip.y + m[2] * tip.z + m[3] - pivot.x,
                    m[4] * tip.x + m[5] * tip.y + m[6] * tip.z + m[7] - pivot.y,
                    m[8] * tip.x + m[9] * tip.y + m[10] * tip.z + m[11] - pivot.z,
                );
                s.add(&r);
            }
            s
        }) {
            stats.merge(&part);
        }
        Ok((solution, stats.figures().rms_component))
    });
    match result {
        Ok((s, rms)) => Ok((
            vec![s.tip.coords.x, s.tip.coords.y, s.tip.coords.z],
            vec![s.pivot.coords.x, s.pivot.coords.y, s.pivot.coords.z],
            rms,
        )),
        Err(Err(msg)) => Err(PyValueError::new_err(msg)),
        Err(Ok(e)) => Err(engine_error(
            py,
            Error::NoCalibration {
                input: IN_MEMORY.to_string(),
                used: n,
                total: n,
                source: e,
            },
        )),
    }
}

/// Poses `(N, 4, 4)` and times `(N,)`.
type PosesAndTimes<'py> = (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray1<f64>>);

/// The valid poses of a recording, `(N, 4, 4)`, and their times (NaN where the file
/// has none); with `reference`, in the reference's frame.
#[pyfunction]
#[pyo3(signature = (path, *, tool, reference, format, columns))]
fn read<'py>(
    py: Python<'py>,
    path: String,
    tool: Option<String>,
    reference: Option<String>,
    format: Option<&str>,
    columns: Option<Vec<String>>,
) -> PyResult<PosesAndTimes<'py>> {
    let opts = read_options(tool, reference, format, columns)?;
    let relative = opts.reference.is_some();
    let (m, t) = py
        .allow_threads(move || -> Result<(Vec<f64>, Vec<f64>), ReadError> {
            let rec = Recording::open(&path, &opts)?;
            let (mut m, mut t) = (Vec::new(), Vec::new());
            for r in rec.records()? {
                let r = r?;
                let row = if relative {
                    match r.relative() {
                        Some(Ok(p)) => p.to_row_major_4x4(),
                        _ => continue,
                    }
                } else {
                    match &r.pose {
                        Ok(p) => p.to_row_major_4x4(),
                        Err(_) => continue,
                    }
                };
                m.extend_from_slice(&row);
                t.push(r.time.unwrap_or(f64::NAN));
            }
            Ok((m, t))
        })
        .map_err(|e| format_error(py, &e))?;
    let n = t.len();
    let poses = Array3::from_shape_vec((n, 4, 4), m).expect("16 numbers a pose");
    Ok((poses.into_pyarray(py), Array1::from_vec(t).into_pyarray(py)))
}

/// Tip positions `R tip + t` (N, 3) of `poses` with the calibrated `tip`; with
/// `reference` poses, in the reference's frame.
#[pyfunction]
#[pyo3(signature = (tip, poses, *, reference, tool, format, columns))]
fn digitize<'py>(
    py: Python<'py>,
    tip: [f64; 3],
    poses: &Bound<'py, PyAny>,
    reference: Option<&Bound<'py, PyAny>>,
    tool: Option<String>,
    format: Option<&str>,
    columns: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    if tip.iter().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err("the tip is not finite"));
    }
    let tip = Vector3::from(tip);
    let file_reference = reference.and_then(|r| r.extract::<String>().ok());
    let given = Given::new(
        poses,
        if file_reference.is_some() {
            None
        } else {
            reference
        },
    )?;
    let collect = |source: &dyn PoseSource, in_reference: bool| {
        let mut out: Vec<f64> = Vec::new();
        pivotcal_engine::tip_positions::<Error>(source, &tip, in_reference, |_, p| {
            let p = p.unwrap_or_else(|| Vector3::repeat(f64::NAN));
            out.extend_from_slice(&[p.x, p.y, p.z]);
            Ok(())
        })?;
        Ok::<_, Error>(out)
    };
    let out = match &given {
        Given::File(path) => {
            let read = read_options(tool, file_reference.clone(), format, columns)?;
            let path = path.clone();
            let in_reference = file_reference.is_some();
            py.allow_threads(move || {
                let source = FileSource::open(&path, &read)?;
                collect(&source, in_reference)
            })
            .map_err(|e| engine_error(py, e))?
        }
        Given::Arrays(t, r) => {
            let t = slice("poses", t)?;
            let r = r.as_ref().map(|r| slice("reference", r)).transpose()?;
            let source = ArraySource::new(t, r).map_err(PyValueError::new_err)?;
            py.allow_threads(|| collect(&source, r.is_some()))
                .map_err(|e| engine_error(py, e))?
        }
    };
    let n = out.len() / 3;
    Ok(Array2::from_shape_vec((n, 3), out)
        .expect("3 a row")
        .into_pyarray(py))
}

/// A plan's or a simulation's refused value, worded with its keyword argument:
/// `noise 0: must be a positive number`.
fn worded(e: pivotcal_core::InputError) -> PyErr {
    use pivotcal_core::Param;
    let name = match e.param {
        Param::Noise => "noise",
        Param::RotNoise => "rot_noise",
        Param::Length => "length",
        Param::Cone => "cone",
        Param::Spin => "spin",
        Param::TargetCi => "target_ci",
        Param::Poses => "poses",
        Param::TrackerAccuracy => "tracker_accuracy",
        Param::Outliers => "outliers",
        Param::Tip => "tip",
        Param::Pivot => "pivot",
        Param::ReferenceMotion | Param::ReferenceJitter => "reference_motion",
        _ => "a value",
    };
    PyValueError::new_err(format!("{name} {e}"))
}

/// A simulated recording with a known answer: `(poses (N, 4, 4), tip, pivot, slipped,
/// reference poses or None)`.
#[pyfunction]
#[pyo3(signature = (poses, *, cone, spin, noise, rot_noise, outliers, tip, pivot, seed, reference_motion))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn simulate<'py>(
    py: Python<'py>,
    poses: usize,
    cone: f64,
    spin: f64,
    noise: f64,
    rot_noise: f64,
    outliers: f64,
    tip: Option<[f64; 3]>,
    pivot: Option<[f64; 3]>,
    seed: u64,
    reference_motion: Option<(f64, f64)>,
) -> PyResult<(
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Option<Bound<'py, PyArray3<f64>>>,
)> {
    let defaults = Simulation::default();
    let sim = Simulation {
        poses,
        cone_deg: cone,
        spin_deg: spin,
        noise,
        rot_noise_deg: rot_noise,
        outlier_fraction: outliers,
        seed,
        tip: tip.unwrap_or(defaults.tip),
        pivot: pivot.unwrap_or(defaults.pivot),
        ..defaults
    };
    sim.check().map_err(worded)?;
    let motion = reference_motion.map(|(mm, deg)| ReferenceMotion {
        translation: mm,
        rotation_deg: deg,
        ..ReferenceMotion::default()
    });
    if let Some(m) = &motion {
        m.check().map_err(worded)?;
    }
    let flat = |rows: Vec<[f64; 16]>| {
        let n = rows.len();
        Array3::from_shape_vec((n, 4, 4), rows.concat()).expect("16 a pose")
    };
    let (tool, tip, pivot, slipped, reference) = py.allow_threads(|| match motion {
        None => {
            let rec = sim.generate::<Tracker>();
            let rows = rec.poses.iter().map(|p| p.to_row_major_4x4()).collect();
            (
                flat(rows),
                rec.tip.to_array(),
                rec.pivot.to_array(),
                rec.slipped,
                None,
            )
        }
        Some(motion) => {
            let rec = sim.generate_with_reference(&motion);
            let slipped = sim.generate::<Tracker>().slipped;
            let tool = rec.tool.iter().map(|p| p.to_row_major_4x4()).collect();
            let reference = rec.reference.iter().map(|p| p.to_row_major_4x4()).collect();
            (
                flat(tool),
                rec.tip.to_array(),
                rec.pivot.to_array(),
                slipped,
                Some(flat(reference)),
            )
        }
    });
    Ok((
        tool.into_pyarray(py),
        Array1::from_vec(tip.to_vec()).into_pyarray(py),
        Array1::from_vec(pivot.to_vec()).into_pyarray(py),
        Array1::from_vec(slipped).into_pyarray(py),
        reference.map(|r| r.into_pyarray(py)),
    ))
}

/// `pivotcal plan`: poses, cone or uncertainty from the Cramér–Rao bound, as the
/// dict `plan --json` prints.
#[pyfunction]
#[pyo3(signature = (noise, length, *, rot_noise, cone, spin, target_ci, poses, tracker_accuracy, tracker_kind))]
#[allow(clippy::too_many_arguments)]
fn plan<'py>(
    py: Python<'py>,
    noise: f64,
    length: f64,
    rot_noise: f64,
    cone: Option<f64>,
    spin: f64,
    target_ci: Option<f64>,
    poses: Option<usize>,
    tracker_accuracy: Option<f64>,
    tracker_kind: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let tracker_kind = kind(tracker_kind)?;
    let bad = |m: String| PyValueError::new_err(m);
    let noise_model = NoiseModel::checked_from_degrees(noise, rot_noise).map_err(worded)?;
    let found = planning::plan(&planning::Question {
        target_ci,
        poses,
        cone_deg: cone,
        spin_deg: spin,
        tool_length: length,
        noise: noise_model,
        tracker_accuracy: tracker_accuracy.map(|rms| pivotcal_core::accuracy::Accuracy {
            rms,
            kind: tracker_kind,
        }),
    })
    .map_err(|e| match e {
        planning::PlanError::Input(e) => worded(e),
        planning::PlanError::Incomplete => bad(
            "plan needs cone with target_ci (how many poses) or with poses (what uncertainty), or poses with target_ci (what cone)".into(),
        ),
        other => DegenerateError::new_err(other.to_string()),
    })?;
    let out = PyDict::new(py);
    out.set_item("answer", found.answer.name())?;
    out.set_item("poses", found.poses)?;
    out.set_item("cone_deg", found.cone_deg)?;
    out.set_item("spin_deg", spin)?;
    out.set_item("tool_length", length)?;
    out.set_item("trans_noise", noise)?;
    out.set_item("rot_noise_deg", rot_noise)?;
    out.set_item("rot_noise_at_tip", rot_noise.to_radians() * length)?;
    out.set_item("target_ci", target_ci)?;
    out.set_item("tip_ci95", found.tip_ci95)?;
    out.set_item("tip_rms_bound", found.tip_rms_bound)?;
    out.set_item("tracker_accuracy", tracker_accuracy)?;
    out.set_item(
        "tracker_kind",
        tracker_accuracy.map(|_| tracker_kind.name()),
    )?;
    out.set_item("accuracy_ci95", found.accuracy_ci95)?;
    Ok(out)
}

/// The native module `pivotcal._pivotcal`.
#[pymodule]
fn _pivotcal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("DegenerateError", py.get_type::<DegenerateError>())?;
    m.add("FormatError", py.get_type::<FormatError>())?;
    m.add_class::<Calibration>()?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(pivot_calibration, m)?)?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(digitize, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(plan, m)?)?;
    let formats = PyList::new(py, Format::ALL.iter().map(|f| f.name()))?;
    m.add("FORMATS", formats)?;
    m.add(
        "METHODS",
        PyList::new(py, Method::ALL.iter().map(|f| f.name()))?,
    )?;
    m.add(
        "ROBUST",
        PyList::new(py, Robust::ALL.iter().map(|f| f.name()))?,
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
