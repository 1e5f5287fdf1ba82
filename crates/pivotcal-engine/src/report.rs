//! The result of a calibration: everything the JSON object and the table show, typed.
//! Its `Serialize` form is the JSON of `pivotcal calibrate --json` and of the
//! calibration file (described key by key in `docs/calibration.schema.json`).

use crate::options::{Method, Robust};
use crate::source::ReferencePairing;
use nalgebra::{Matrix3, Vector3};
use pivotcal_core::{NoiseModel, SkipReason, Warning};
use pivotcal_io::calfile::{matrix_json, CalibrationFile};
use serde::{Serialize, Serializer};
use std::collections::BTreeMap;

/// The frame the pivot is expressed in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum FrameName {
    /// The tracker's frame.
    Tracker,
    /// The frame of a tracked reference that carries the divot.
    Reference,
}

/// A confidence ellipsoid of the tip, in the tool frame: the type that readers of the
/// calibration file parse, so that what is written is what is read back.
pub type EllipsoidReport = pivotcal_io::calfile::EllipsoidJson;

/// How a live stream went, beyond the poses it delivered: a calibration from a stream
/// that dropped messages (damaged, forged, out of time order) or reconnected is worth
/// knowing about in the saved result, not only on the terminal.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LiveReport {
    /// Times the source connected (1 without a reconnection).
    pub connections: u32,
    /// Messages, datagrams or reports dropped before they could be used, by what they
    /// were (`"message(s) failing their CRC check"`, ...). Empty when none was.
    pub dropped: BTreeMap<String, u64>,
}

/// The fitted tracker noise.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct NoiseReport {
    /// Translation noise, standard deviation per coordinate (input units).
    pub trans_sd: f64,
    /// Rotation noise, standard deviation per axis (degrees).
    pub rot_sd_deg: f64,
}

impl From<&NoiseModel> for NoiseReport {
    fn from(m: &NoiseModel) -> Self {
        NoiseReport {
            trans_sd: m.trans_sd,
            rot_sd_deg: m.rot_sd_deg(),
        }
    }
}

/// How the covariance was found, and what it covers.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct UncertaintyReport {
    /// `block-jackknife` (the recording's own scatter, stretches in time left out in
    /// turn), `noise-model` (the fitted tracker noise), `least-squares` (the textbook
    /// `s^2 (A^T A)^-1`) or `joint-least-squares` (several divots).
    pub method: &'static str,
    /// Stretches of consecutive poses the jackknife left out in turn.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub groups: Option<usize>,
    /// Poses over which the residuals stay correlated (1 for independent poses).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub correlation_poses: Option<f64>,
    /// Degrees of freedom of the ellipsoid's radius `3 F(3, dof)` (for the jackknife,
    /// `groups - 3`; for least squares, `3n - 6`).
    pub dof: usize,
    /// The tracker's stated RMS accuracy included (input units), or `None`.
    pub tracker_accuracy: Option<f64>,
    /// The kind of tracker that accuracy belongs to (`optical`, `electromagnetic`),
    /// present with it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tracker_kind: Option<&'static str>,
    /// What the covariance covers, in words.
    pub covers: &'static str,
}

/// The distance between two divots' pivots.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PivotDistance {
    /// First pivot's index.
    pub from: usize,
    /// Second pivot's index.
    pub to: usize,
    /// Distance (input units).
    pub distance: f64,
    /// Its standard deviation, from the joint covariance of the two pivots (input
    /// units; `None` without residual degrees of freedom).
    pub distance_sd: Option<f64>,
}

/// One stretch of a recording resting in one divot.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SegmentReport {
    /// Input index of its first pose.
    pub first: usize,
    /// Input index of its last pose.
    pub last: usize,
    /// Which pivot.
    pub pivot: usize,
}

/// What a multi-pivot calibration found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MultiPivotReport {
    /// One pivot per divot; `pivot` is the first.
    #[serde(serialize_with = "vectors")]
    pub pivots: Vec<Vector3<f64>>,
    /// Poses used per pivot.
    pub pivot_poses: Vec<usize>,
    /// Covariance of each pivot (squared input units).
    #[serde(serialize_with = "matrices")]
    pub pivot_covariances: Vec<Matrix3<f64>>,
    /// Distances between the pivots.
    pub pivot_distances: Vec<PivotDistance>,
    /// The stretches resting in each divot.
    pub segments: Vec<SegmentReport>,
}

/// The shaft direction from a spin recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ShaftReport {
    /// Unit shaft direction in the tool frame.
    #[serde(rename = "shaft", serialize_with = "vector")]
    pub direction: Vector3<f64>,
    /// Its covariance.
    #[serde(rename = "shaft_covariance", serialize_with = "matrix")]
    pub covariance: Matrix3<f64>,
    /// Its angular standard deviation (degrees).
    #[serde(rename = "shaft_sd_deg")]
    pub sd_deg: f64,
    /// How far the tool spun about it (degrees).
    #[serde(rename = "shaft_spin_deg")]
    pub spin_deg: f64,
    /// Angle between the shaft and the tip offset (degrees).
    #[serde(rename = "shaft_to_tip_deg")]
    pub to_tip_deg: f64,
}

/// The motion cut away by trimming.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TrimReport {
    /// Poses cut before the pivoting.
    pub before: usize,
    /// Poses cut after it.
    pub after: usize,
    /// Input index of the first pose kept.
    pub first_kept: usize,
    /// Input index of the last pose kept.
    pub last_kept: usize,
}

/// A limit the result fails.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[non_exhaustive]
pub enum LimitFailure {
    /// `rms_distance` above the limit.
    RmsDistance {
        /// The value.
        value: f64,
        /// The limit.
        limit: f64,
    },
}

/// The result of a calibration. Its JSON is [`CalibrationFile`]'s: the fixed keys the
/// readers share, then [`EngineKeys`], the keys only the engine writes (see
/// [`Report::to_file`]).
#[derive(Clone, Debug)]
pub struct Report {
    /// The tip in the tool frame.
    pub tip: Vector3<f64>,
    /// The pivot in [`Report::frame`] (the first divot's, for multi-pivot).
    pub pivot: Vector3<f64>,
    /// Covariance of the tip (squared input units).
    pub tip_covariance: Matrix3<f64>,
    /// Covariance of the pivot.
    pub pivot_covariance: Matrix3<f64>,
    /// Cross-covariance `cov(pivot, tip)`.
    pub pivot_tip_covariance: Matrix3<f64>,
    /// Every record read.
    pub poses_total: usize,
    /// Poses in the final solve.
    pub poses_used: usize,
    /// Input indices of the records read but not used, ascending: skipped, rejected
    /// and trimmed.
    pub outliers: Vec<usize>,
    /// `sqrt(sum |r|^2 / 3n)`.
    pub rms_component: f64,
    /// `sqrt(sum |r|^2 / n)`.
    pub rms_distance: f64,
    /// `sum |r| / n`.
    pub mean_distance: f64,
    /// `max |r|`.
    pub max_distance: f64,
    /// The estimator.
    pub method: Method,
    /// The outlier handling.
    pub robust: Robust,
    /// Length unit, where the source states it.
    pub units: Option<String>,
    /// What the user should know.
    pub warnings: Vec<Warning>,
    /// The pivot's frame.
    pub frame: FrameName,
    /// 95% ellipsoid of the tip (`None` without residual degrees of freedom).
    pub tip_ellipsoid: Option<EllipsoidReport>,
    /// Residual variance per coordinate.
    pub residual_variance: Option<f64>,
    /// Degrees of freedom of the residual variance.
    pub dof: usize,
    /// The overall spread of the orientations used, tilt and spin together: roughly the
    /// RMS rotation angle from their mean orientation (degrees).
    pub orientation_spread_deg: Option<f64>,
    /// Tilt of the tool's axis (origin to tip) from its mean direction,
    /// `acos(mean cos)` (degrees; see `pivotcal_core::tilt`).
    pub tilt_deg: Option<f64>,
    /// The largest tilt of any pose used (degrees): the cone's half-angle.
    pub tilt_max_deg: Option<f64>,
    /// Spin about the tool's axis, `acos(|mean (cos, sin)|)` (degrees).
    pub spin_deg: Option<f64>,
    /// Tool-frame direction in which the tip is least certain.
    pub weakest_direction: Option<[f64; 3]>,
    /// Standard deviation of the tip along it.
    pub weakest_sd: Option<f64>,
    /// Records not used, by reason.
    pub skipped: BTreeMap<SkipReason, usize>,
    /// The input and how it was read.
    pub input: Option<String>,
    /// The tool calibrated, as the source names it, where it holds several (set by the
    /// caller, which chose it).
    pub tool: Option<String>,
    /// The pivotcal version that computed this.
    pub version: String,
    /// Poses the robust step rejected.
    pub poses_rejected: usize,
    /// Poses cut away as motion (trimming, or between divots).
    pub poses_trimmed: usize,
    /// The tracker noise fitted to the poses used, where the method fits one.
    pub noise_model: Option<NoiseReport>,
    /// Several divots.
    pub multi_pivot: Option<MultiPivotReport>,
    /// Trimming.
    pub trimmed: Option<TrimReport>,
    /// The shaft, from a spin recording.
    pub shaft: Option<ShaftReport>,
    /// TipToTool: tip-frame coordinates to tool coordinates (4x4, row-major), the
    /// transform every saved form of the calibration holds: origin at the tip, axes as
    /// [`Report::tip_axes`] says (`None` for axes along the shaft when the tip is at the
    /// tool origin).
    pub tip_transform: Option<[[f64; 4]; 4]>,
    /// The rotation convention of `tip_transform`: the identity, or Z along the shaft.
    pub tip_axes: pivotcal_io::export::TipAxes,
    /// How the reference's poses were paired with the tool's.
    pub reference_pairing: Option<ReferencePairing>,
    /// How the covariance was found and what it covers.
    pub uncertainty: Option<UncertaintyReport>,
    /// A live run: what the stream lost on the way.
    pub live: Option<LiveReport>,
    /// Limits the result fails (checked by the caller's [`crate::Limits`]).
    pub limit_failures: Vec<LimitFailure>,
    /// Input indices of the used poses that the robust step rejected or trimming cut
    /// (ascending), for the residuals.
    pub rejected: Vec<usize>,
}

impl Report {
    /// The JSON object, pretty-printed.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a report serialises")
    }

    /// The report as the calibration file's model: its fixed keys filled in, then the
    /// engine's own keys in the order the JSON has them.
    pub fn to_file(&self) -> CalibrationFile<EngineKeys<'_>> {
        let v = |v: &Vector3<f64>| [v.x, v.y, v.z];
        CalibrationFile {
            tip: v(&self.tip),
            pivot: v(&self.pivot),
            tip_covariance: matrix_json(&self.tip_covariance),
            pivot_covariance: matrix_json(&self.pivot_covariance),
            poses_total: self.poses_total,
            poses_used: self.poses_used,
            outliers: self.outliers.clone(),
            rms_component: self.rms_component,
            rms_distance: self.rms_distance,
            mean_distance: self.mean_distance,
            max_distance: self.max_distance,
            method: self.method.to_string(),
            robust: self.robust.to_string(),
            units: self.units.clone(),
            warnings: self.warnings.iter().map(|w| w.to_string()).collect(),
            frame: match self.frame {
                FrameName::Tracker => "Tracker",
                FrameName::Reference => "Reference",
            }
            .to_string(),
            tip_ellipsoid: self.tip_ellipsoid.clone(),
            residual_variance: self.residual_variance,
            orientation_spread_deg: self.orientation_spread_deg,
            tilt_deg: self.tilt_deg,
            tilt_max_deg: self.tilt_max_deg,
            spin_deg: self.spin_deg,
            weakest_direction: self.weakest_direction,
            weakest_sd: self.weakest_sd,
            skipped: reasons(&self.skipped),
            input: self.input.clone(),
            extra: EngineKeys {
                tool: self.tool.as_ref(),
                version: &self.version,
                poses_rejected: self.poses_rejected,
                poses_trimmed: self.poses_trimmed,
                noise_model: self.noise_model.as_ref(),
                multi_pivot: self.multi_pivot.as_ref(),
                trimmed: self.trimmed.as_ref(),
                shaft: self.shaft.as_ref(),
                tip_transform: self.tip_transform.as_ref(),
                tip_axes: self.tip_axes,
                reference_pairing: self.reference_pairing.as_ref(),
                uncertainty: self.uncertainty.as_ref(),
                live: self.live.as_ref(),
            },
        }
    }

    /// Whether the pivot is in a reference's frame.
    pub fn in_reference(&self) -> bool {
        self.frame == FrameName::Reference
    }
}

fn vector<S: Serializer>(v: &Vector3<f64>, s: S) -> Result<S::Ok, S::Error> {
    [v.x, v.y, v.z].serialize(s)
}

fn vectors<S: Serializer>(v: &[Vector3<f64>], s: S) -> Result<S::Ok, S::Error> {
    v.iter()
        .map(|v| [v.x, v.y, v.z])
        .collect::<Vec<_>>()
        .serialize(s)
}

/// A matrix as the calibration file's readers parse it (NaN as null).
fn matrix<S: Serializer>(m: &Matrix3<f64>, s: S) -> Result<S::Ok, S::Error> {
    matrix_json(m).serialize(s)
}

fn matrices<S: Serializer>(m: &[Matrix3<f64>], s: S) -> Result<S::Ok, S::Error> {
    m.iter().map(matrix_json).collect::<Vec<_>>().serialize(s)
}

/// The skipped records by reason in words: two reasons may read the same (say, a
/// status for two tools of one name), so their counts add up.
fn reasons(m: &BTreeMap<SkipReason, usize>) -> BTreeMap<String, usize> {
    let mut words: BTreeMap<String, usize> = BTreeMap::new();
    for (k, v) in m {
        *words.entry(k.to_string()).or_default() += v;
    }
    words
}

/// The JSON of a report is that of its calibration file model.
impl Serialize for Report {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.to_file().serialize(s)
    }
}

/// The keys of a report's JSON after the calibration file's fixed ones: what only the
/// engine knows, which a reader finds in [`CalibrationFile::extra`].
#[derive(Debug, Serialize)]
pub struct EngineKeys<'a> {
    /// [`Report::tool`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tool: Option<&'a String>,
    /// [`Report::version`].
    pub version: &'a str,
    /// [`Report::poses_rejected`].
    pub poses_rejected: usize,
    /// [`Report::poses_trimmed`].
    pub poses_trimmed: usize,
    /// [`Report::noise_model`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_model: Option<&'a NoiseReport>,
    /// [`Report::multi_pivot`].
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub multi_pivot: Option<&'a MultiPivotReport>,
    /// [`Report::trimmed`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trimmed: Option<&'a TrimReport>,
    /// [`Report::shaft`].
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub shaft: Option<&'a ShaftReport>,
    /// [`Report::tip_transform`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tip_transform: Option<&'a [[f64; 4]; 4]>,
    /// [`Report::tip_axes`].
    pub tip_axes: pivotcal_io::export::TipAxes,
    /// [`Report::reference_pairing`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference_pairing: Option<&'a ReferencePairing>,
    /// [`Report::uncertainty`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<&'a UncertaintyReport>,
    /// [`Report::live`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live: Option<&'a LiveReport>,
}
