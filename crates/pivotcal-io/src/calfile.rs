//! The calibration result as JSON, written by `pivotcal calibrate --json` / `--out
//! cal.json` and read back by `pivotcal digitize`.
//!
//! The keys from `tip` to `frame` are the project's fixed schema and always present; the
//! extra keys below them describe the uncertainty and the motion in more detail. Readers ignore keys they do not know, so
//! files written by later versions still load.

use serde::{Deserialize, Serialize};

/// 95% confidence ellipsoid of the tip in the tool frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EllipsoidJson {
    /// Confidence level (0.95).
    pub level: f64,
    /// Semi-axis lengths, input units, largest first.
    pub semi_axes: [f64; 3],
    /// Unit tool-frame direction of each semi-axis, same order.
    pub axes: [[f64; 3]; 3],
}

/// The calibration file / `--json` object: its fixed keys, typed once here, for the
/// writer (`pivotcal_engine::Report` serialises through it) and the readers alike.
///
/// `E` is what follows the fixed keys: a map of the keys a reader does not know (the
/// default, kept on a round trip), or the writer's own typed keys, in its order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationFile<E = serde_json::Map<String, serde_json::Value>> {
    /// Tip in the tool frame.
    pub tip: [f64; 3],
    /// Pivot in the frame named by `frame`.
    pub pivot: [f64; 3],
    /// Tip covariance, squared input units (null entries when not estimable).
    pub tip_covariance: [[Option<f64>; 3]; 3],
    /// Pivot covariance, squared input units.
    pub pivot_covariance: [[Option<f64>; 3]; 3],
    /// Every pose read.
    pub poses_total: usize,
    /// Poses in the final solve.
    pub poses_used: usize,
    /// 0-based input indices of poses read but not used.
    pub outliers: Vec<usize>,
    /// `sqrt(sum |r|^2 / 3n)`.
    pub rms_component: f64,
    /// `sqrt(sum |r|^2 / n)`.
    pub rms_distance: f64,
    /// `sum |r| / n`.
    pub mean_distance: f64,
    /// `max |r|`.
    pub max_distance: f64,
    /// Estimator, e.g. `one-step`.
    pub method: String,
    /// Outlier handling, e.g. `none`.
    pub robust: String,
    /// Length unit where the input states it (`mm`, `m`), else null.
    pub units: Option<String>,
    /// Warnings in plain words.
    pub warnings: Vec<String>,
    /// Frame of the pivot: `Tracker` or `Reference`.
    #[serde(default = "default_frame")]
    pub frame: String,
    /// 95% ellipsoid of the tip.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip_ellipsoid: Option<EllipsoidJson>,
    /// Residual variance per coordinate (`sum |r|^2 / (3n-6)`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual_variance: Option<f64>,
    /// Orientation spread of the poses used (degrees RMS).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation_spread_deg: Option<f64>,
    /// Tilt of the tool's axis (origin to tip) from its mean direction (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt_deg: Option<f64>,
    /// The largest tilt of any pose used (degrees): the cone's half-angle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt_max_deg: Option<f64>,
    /// Spin about the tool's axis (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spin_deg: Option<f64>,
    /// Tool-frame direction in which the tip is least certain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weakest_direction: Option<[f64; 3]>,
    /// Standard deviation of the tip along `weakest_direction` (input units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weakest_sd: Option<f64>,
    /// Why poses were not used, with counts (e.g. `{"duplicate": 12}`).
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub skipped: std::collections::BTreeMap<String, usize>,
    /// The input file and detected format.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input: Option<String>,
    /// The keys after the fixed ones (`version`, `shaft`, `tip_transform`, ...): read
    /// back, the ones a reader does not know, kept on a round trip.
    #[serde(flatten)]
    pub extra: E,
}

fn default_frame() -> String {
    "Tracker".to_string()
}

/// A 3x3 matrix as nested arrays, NaN as null.
pub fn matrix_json(m: &nalgebra::Matrix3<f64>) -> [[Option<f64>; 3]; 3] {
    let mut out = [[None; 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            let x = m[(r, c)];
            *v = x.is_finite().then_some(x);
        }
    }
    out
}

impl CalibrationFile {
    /// Parses a calibration file's text; the error says what is missing or malformed.
    pub fn from_json(text: &str) -> Result<Self, String> {
        serde_json::from_str(text).map_err(|e| {
            format!(
                "not a pivotcal calibration file (line {}, column {}): {e}",
                e.line(),
                e.column()
            )
        })
    }
}

impl<E: Serialize> CalibrationFile<E> {
    /// Pretty JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("calibration serialises")
    }
}

/// A calibration read back from any file a calibration is saved as: the JSON object,
/// a PLUS device-set `.xml`, a 4x4 `.txt` matrix or an ITK / 3D Slicer `.tfm`
/// ([`crate::export`]). The tip is in every one; the rest only where the file holds it.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredCalibration {
    /// The tip in the tool frame.
    pub tip: [f64; 3],
    /// Which kind of file it was read from.
    pub format: crate::export::OutFormat,
    /// The length unit, where the file states it.
    pub units: Option<String>,
    /// The frame of the pivot (`Tracker`, `Reference`), where the file states it.
    pub frame: Option<String>,
    /// The pivot, where the file holds it (JSON).
    pub pivot: Option<[f64; 3]>,
    /// The tip's covariance, where the file holds a finite one (JSON).
    pub tip_covariance: Option<[[f64; 3]; 3]>,
    /// The pivot's covariance, where the file holds a finite one (JSON).
    pub pivot_covariance: Option<[[f64; 3]; 3]>,
    /// `rms_distance` of the calibration, where the file holds it (JSON).
    pub rms_distance: Option<f64>,
    /// `mean_distance` of the calibration, where the file holds it (JSON, PLUS `Error`,
    /// the `.tfm` note).
    pub mean_distance: Option<f64>,
    /// Poses the calibration used, where the file says (JSON).
    pub poses_used: Option<usize>,
    /// The tracker accuracy the stored covariance already includes (JSON
    /// `uncertainty.tracker_accuracy`), so a check does not add it again.
    pub tracker_accuracy: Option<f64>,
    /// The whole JSON object, for a JSON file.
    pub json: Option<CalibrationFile>,
}

/// Why a calibration file cannot be read back.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalFileError {
    /// The file cannot be read.
    #[error("{file}: cannot read the calibration: {error}")]
    Read {
        /// The file.
        file: String,
        /// What the system said.
        error: std::io::Error,
    },
    /// Not a kind of file a calibration is saved as.
    #[error(
        "{file}: not a calibration file pivotcal reads (it goes by the extension): it reads {}",
        KINDS
    )]
    UnknownKind {
        /// The file.
        file: String,
    },
    /// The file is of a known kind but does not hold a calibration.
    #[error("{file}: not a readable {kind}: {problem}")]
    Malformed {
        /// The file.
        file: String,
        /// What kind of file it was read as.
        kind: &'static str,
        /// What is wrong.
        problem: String,
    },
}

/// The kinds of calibration file read back, for messages.
const KINDS: &str = ".json (pivotcal's calibration object), .xml (PLUS device set, StylusTipToStylus), .txt (4x4 TipToTool matrix) and .tfm (ITK / 3D Slicer transform)";

/// The kind of calibration file a path names, by its extension.
fn kind_of(path: &str) -> Option<crate::export::OutFormat> {
    crate::export::OutFormat::from_extension(std::path::Path::new(path))
}

/// Reads a calibration back from `path`, of the kind its extension names (`.json`,
/// `.xml`, `.txt`, `.tfm`); anything else is refused, naming what is read.
pub fn read_calibration(path: &str) -> Result<StoredCalibration, CalFileError> {
    use crate::export::OutFormat;
    let format = kind_of(path).ok_or_else(|| CalFileError::UnknownKind {
        file: path.to_string(),
    })?;
    let text = std::fs::read_to_string(path).map_err(|error| CalFileError::Read {
        file: path.to_string(),
        error,
    })?;
    let stored = match format {
        OutFormat::Json => stored_from_json(path, &text)?,
        _ => stored_from_matrix(path, &text, format)?,
    };
    if stored.tip.iter().any(|v| !v.is_finite()) {
        return Err(CalFileError::Malformed {
            file: path.to_string(),
            kind: "calibration",
            problem: "the tip is not finite".into(),
        });
    }
    Ok(stored)
}

/// The error of a file of `kind` that does not hold a calibration.
fn malformed<'a>(path: &'a str, kind: &'static str) -> impl Fn(String) -> CalFileError + 'a {
    move |problem: String| CalFileError::Malformed {
        file: path.to_string(),
        kind,
        problem,
    }
}

/// A covariance whose every entry is finite, else none.
fn finite3(m: &[[Option<f64>; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let mut out = [[0.0; 3]; 3];
    for (r, row) in m.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            out[r][c] = v.filter(|x| x.is_finite())?;
        }
    }
    Some(out)
}

/// The JSON object `calibrate` writes: everything it holds, the uncertainty too.
fn stored_from_json(path: &str, text: &str) -> Result<StoredCalibration, CalFileError> {
    let bad = malformed(path, "pivotcal calibration (JSON)");
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| {
        bad(format!(
            "not JSON (line {}, column {}: {e})",
            e.line(),
            e.column()
        ))
    })?;
    if !value.is_object() {
        return Err(bad(format!(
            "a JSON {}, not the calibration object",
            match value {
                serde_json::Value::Array(_) => "array",
                serde_json::Value::Number(_) => "number",
                serde_json::Value::String(_) => "string",
                _ => "value",
            }
        )));
    }
    let cal: CalibrationFile = serde_json::from_value(value).map_err(|e| bad(e.to_string()))?;
    Ok(StoredCalibration {
        tip: cal.tip,
        format: crate::export::OutFormat::Json,
        units: cal.units.clone(),
        frame: Some(cal.frame.clone()),
        pivot: Some(cal.pivot),
        tip_covariance: finite3(&cal.tip_covariance),
        pivot_covariance: finite3(&cal.pivot_covariance),
        rms_distance: Some(cal.rms_distance),
        mean_distance: Some(cal.mean_distance),
        poses_used: Some(cal.poses_used),
        tracker_accuracy: cal
            .extra
            .get("uncertainty")
            .and_then(|u| u.get("tracker_accuracy"))
            .and_then(serde_json::Value::as_f64)
            .filter(|a| a.is_finite() && *a > 0.0),
        json: Some(cal),
    })
}

/// A TipToTool matrix file (PLUS `.xml`, ITK `.tfm`, 4x4 `.txt`): the tip, and the
/// units and mean distance where the file notes them.
fn stored_from_matrix(
    path: &str,
    text: &str,
    format: crate::export::OutFormat,
) -> Result<StoredCalibration, CalFileError> {
    use crate::export::{self, OutFormat};
    type Reader = fn(&str) -> Result<export::ReadBack, String>;
    let (read, kind): (Reader, &'static str) = match format {
        OutFormat::PlusXml => (export::read_plus_xml, "PLUS device set (XML)"),
        OutFormat::ItkTfm => (export::read_itk_tfm, "ITK transform file"),
        _ => (export::read_matrix_txt, "4x4 matrix text file"),
    };
    let back = read(text).map_err(malformed(path, kind))?;
    Ok(StoredCalibration {
        tip: export::tip_of(&back.matrix),
        format,
        units: back.units,
        frame: None,
        pivot: None,
        tip_covariance: None,
        pivot_covariance: None,
        rms_distance: None,
        mean_distance: back.mean_distance,
        poses_used: None,
        tracker_accuracy: None,
        json: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `to_json` writes the fixed schema's keys with the values given (a covariance
    /// entry that is not estimable as `null`), the optional keys only when set, and the
    /// `extra` keys at the top level, as pretty (indented, multi-line) text. The
    /// expected object is written out by hand.
    #[test]
    fn to_json_writes_the_schema_keys_by_hand() {
        let mut extra = serde_json::Map::new();
        extra.insert("tip_axes".into(), serde_json::json!("shaft"));
        let cal = CalibrationFile {
            tip: [1.25, -3.5, -160.125],
            pivot: [10.5, 20.0, -30.25],
            tip_covariance: [
                [Some(0.25), None, Some(0.0)],
                [None, Some(0.5), Some(0.0)],
                [Some(0.0), Some(0.0), Some(1.0)],
            ],
            pivot_covariance: [
                [Some(2.0), Some(0.0), Some(0.0)],
                [Some(0.0), Some(2.0), Some(0.0)],
                [Some(0.0), Some(0.0), Some(4.0)],
            ],
            poses_total: 120,
            poses_used: 117,
            outliers: vec![3, 50, 119],
            rms_component: 0.125,
            rms_distance: 0.25,
            mean_distance: 0.2,
            max_distance: 0.75,
            method: "one-step".into(),
            robust: "none".into(),
            units: Some("mm".into()),
            warnings: vec!["few poses".into()],
            frame: "Reference".into(),
            tip_ellipsoid: None,
            residual_variance: Some(0.0625),
            orientation_spread_deg: None,
            tilt_deg: Some(25.5),
            tilt_max_deg: None,
            spin_deg: None,
            weakest_direction: None,
            weakest_sd: None,
            skipped: [("duplicate".to_string(), 2usize)].into_iter().collect(),
            input: Some("rec.csv (table)".into()),
            extra,
        };
        let text = cal.to_json();
        assert!(text.starts_with("{\n  \"tip\": [\n    1.25,\n"), "{text}");
        let got: serde_json::Value = serde_json::from_str(&text).unwrap();
        let want = serde_json::json!({
            "tip": [1.25, -3.5, -160.125],
            "pivot": [10.5, 20.0, -30.25],
            "tip_covariance": [[0.25, null, 0.0], [null, 0.5, 0.0], [0.0, 0.0, 1.0]],
            "pivot_covariance": [[2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 4.0]],
            "poses_total": 120,
            "poses_used": 117,
            "outliers": [3, 50, 119],
            "rms_component": 0.125,
            "rms_distance": 0.25,
            "mean_distance": 0.2,
            "max_distance": 0.75,
            "method": "one-step",
            "robust": "none",
            "units": "mm",
            "warnings": ["few poses"],
            "frame": "Reference",
            "residual_variance": 0.0625,
            "tilt_deg": 25.5,
            "skipped": {"duplicate": 2},
            "input": "rec.csv (table)",
            "tip_axes": "shaft"
        });
        assert_eq!(got, want, "{text}");
    }

    /// Each kind of file is read by its extension, with the tip written in it by hand:
    /// an ITK transform file (from-parent, LPS: for an identity rotation the tip is
    /// `(t_x, t_y, -t_z)` of its translation), a PLUS device set and a 4x4 matrix text.
    #[test]
    fn each_kind_of_file_is_read_by_its_extension() {
        use crate::export::OutFormat;
        let dir = tempfile::tempdir().unwrap();
        let tip = [1.25, -3.5, -160.125];
        for (name, text, format) in [
            (
                "tip.tfm",
                "#Insight Transform File V1.0\n#Transform 0\nTransform: AffineTransform_double_3_3\n\
                 Parameters: 1 0 0 0 1 0 0 0 1 1.25 -3.5 160.125\nFixedParameters: 0 0 0\n",
                OutFormat::ItkTfm,
            ),
            (
                "tip.xml",
                "<PlusConfiguration><CoordinateDefinitions>\n<Transform From=\"StylusTip\" To=\"Stylus\" \
                 Matrix=\"1 0 0 1.25 0 1 0 -3.5 0 0 1 -160.125 0 0 0 1\"/>\n\
                 </CoordinateDefinitions></PlusConfiguration>\n",
                OutFormat::PlusXml,
            ),
            (
                "tip.txt",
                "1 0 0 1.25\n0 1 0 -3.5\n0 0 1 -160.125\n0 0 0 1\n",
                OutFormat::MatrixTxt,
            ),
        ] {
            let path = dir.path().join(name);
            std::fs::write(&path, text).unwrap();
            let stored = read_calibration(&path.to_string_lossy())
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(stored.tip, tip, "{name}");
            assert_eq!(stored.format, format, "{name}");
        }
    }
}
