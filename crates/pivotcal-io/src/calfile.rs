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

/// The calibration file / `--json` object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationFile {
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
    /// Other keys (added by later methods: `shaft`, `tip_transform`, ...), kept on a
    /// round trip.
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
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

    /// Pretty JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("calibration serialises")
    }
}
