//! What the figures of a calibration report need, gathered in one more pass over the
//! poses in bounded memory: per-pose quantities are binned (by columns of input index,
//! by residual distance, on a grid of directions), so the data are the same size for a
//! hundred poses and for a million.
//!
//! The pass runs after the calibration, over the binary copy of the used poses that
//! pass 1 kept (parallel, no parsing), or, in a moving reference's frame, over the
//! records again (they hold the reference's own poses). When the calibration is
//! refused, what the poses can still show is gathered: their orientations, and the
//! residuals of the plain least-squares fit where there is one.

use crate::pipeline::{self, Scan, Select};
use crate::source::PoseSource;
use crate::Error;
use nalgebra::{Matrix3, Vector3};
use pivotcal_core::motion::Motion;
use pivotcal_core::{Frame, NoiseModel, Pose, Reference, SkipReason, Tool, Tracker};
use std::collections::BTreeMap;

/// Bins of the spin histogram over `[-180, 180)` degrees.
pub const SPIN_BINS: usize = 36;
/// Azimuth sectors of the coverage check.
pub const SECTORS: usize = 12;
/// The tilt a sector of azimuth should reach to count as covered (degrees).
pub const TILT_TARGET_DEG: f64 = 15.0;
/// The level of the residual limit drawn from the noise model.
pub const LIMIT_LEVEL: f64 = 0.999;
/// A sector counts as covered when at least this fraction of the poses (and at least
/// one) reach [`TILT_TARGET_DEG`] in it.
pub const SECTOR_MIN_FRACTION: f64 = 0.002;

/// How finely the data are binned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Columns of the plots over time (one per pixel column of the plot).
    pub columns: usize,
    /// Bins of the residual histogram.
    pub histogram_bins: usize,
    /// Cells across the square grid of the orientation coverage (odd: the mean
    /// direction is a cell's middle).
    pub grid: usize,
}

impl Default for Layout {
    fn default() -> Self {
        Layout {
            columns: 800,
            histogram_bins: 50,
            grid: 121,
        }
    }
}

/// The count, lowest, highest and sum of squares of some values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    /// Values added.
    pub count: u64,
    /// The lowest (`+inf` when empty).
    pub min: f64,
    /// The highest (`-inf` when empty).
    pub max: f64,
    /// Sum of the squares.
    pub sum_squares: f64,
}

impl Default for Span {
    fn default() -> Self {
        Span {
            count: 0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            sum_squares: 0.0,
        }
    }
}

impl Span {
    /// Adds a value.
    #[inline]
    pub fn add(&mut self, x: f64) {
        self.count += 1;
        self.min = self.min.min(x);
        self.max = self.max.max(x);
        self.sum_squares += x * x;
    }

    /// Adds another span's values.
    pub fn merge(&mut self, o: &Span) {
        self.count += o.count;
        self.min = self.min.min(o.min);
        self.max = self.max.max(o.max);
        self.sum_squares += o.sum_squares;
    }

    /// Whether no value was added.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Root mean square of the values (NaN when empty).
    pub fn rms(&self) -> f64 {
        (self.sum_squares / self.count as f64).sqrt()
    }
}

/// The poses of one column of a plot over time (consecutive input indices), by what
/// became of them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Column {
    /// Residual distances of the poses in the final solve.
    pub used: Span,
    /// Residual distances of the poses the robust step rejected.
    pub rejected: Span,
    /// Residual distances of the poses cut away as motion.
    pub trimmed: Span,
    /// Records not used before solving (invalid status, repeats).
    pub skipped: u64,
}

impl Column {
    fn merge(&mut self, o: &Column) {
        self.used.merge(&o.used);
        self.rejected.merge(&o.rejected);
        self.trimmed.merge(&o.trimmed);
        self.skipped += o.skipped;
    }
}

/// The column of input index `index` among `columns` columns over `total` records.
#[inline]
pub fn column_of(index: usize, columns: usize, total: usize) -> usize {
    ((index as f64 * (columns as f64 / total.max(1) as f64)) as usize).min(columns.max(1) - 1)
}

/// The distribution of the residual distance `|r|` under a Gaussian noise model whose
/// residual covariance has one eigenvalue `along` (along `R tip`: translation noise
/// only) and two eigenvalues `across` (translation plus rotation noise carried to the
/// tip): `|r|^2 = along * X1 + across * X2`, `X1 ~ chi2(1)`, `X2 ~ chi2(2)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DistanceModel {
    /// Residual variance along `R tip` (squared input units).
    pub along: f64,
    /// Residual variance in each direction across it.
    pub across: f64,
    /// Whether it is the noise model fitted to the residuals (else the isotropic
    /// residual variance).
    pub fitted: bool,
}

impl DistanceModel {
    /// From the fitted noise model and the tip.
    pub fn from_noise(noise: &NoiseModel, tip: &Vector3<f64>) -> Self {
        let t2 = noise.trans_sd.powi(2);
        DistanceModel {
            along: t2,
            across: t2 + noise.rot_sd.powi(2) * tip.norm_squared(),
            fitted: true,
        }
    }

    /// Isotropic: variance `sigma2` per coordinate.
    pub fn isotropic(sigma2: f64) -> Self {
        DistanceModel {
            along: sigma2,
            across: sigma2,
            fitted: false,
        }
    }

    /// `P(|r| <= d)`.
    pub fn cdf(&self, d: f64) -> f64 {
        if d <= 0.0 {
            return 0.0;
        }
        let q = d * d;
        let (a, b) = (self.along, self.across.max(self.along));
        if a <= b * 1e-12 {
            // No noise along R tip: two-dimensional.
            return 1.0 - (-q / (2.0 * b)).exp();
        }
        let k = 0.5 * (1.0 - a / b);
        let x = (q / a).sqrt();
        // E[exp(a X1 / 2b); X1 <= q/a] = erf(sqrt(k q / a)) / sqrt(2k), which tends to
        // x sqrt(2/pi) as k -> 0 (the isotropic, Maxwell case).
        let tail = if k < 1e-8 {
            x * (2.0 / std::f64::consts::PI).sqrt() * (1.0 + k * x * x / 3.0)
        } else {
            statrs::function::erf::erf((k * q / a).sqrt()) / (2.0 * k).sqrt()
        };
        let p = statrs::function::erf::erf((q / (2.0 * a)).sqrt()) - (-q / (2.0 * b)).exp() * tail;
        p.clamp(0.0, 1.0)
    }

    /// The distance below which a fraction `p` of the residuals fall.
    pub fn quantile(&self, p: f64) -> f64 {
        let (mut lo, mut hi) = (0.0, (self.across.max(self.along) * 60.0).sqrt());
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if self.cdf(mid) < p {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

/// A histogram of residual distances over `[0, width * bins)`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Histogram {
    /// Bin width (input units).
    pub width: f64,
    /// Poses in the final solve, per bin.
    pub used: Vec<u64>,
    /// Poses rejected or cut away, per bin.
    pub not_used: Vec<u64>,
    /// Poses in the final solve beyond the last bin.
    pub used_beyond: u64,
    /// Poses rejected or cut away beyond the last bin.
    pub not_used_beyond: u64,
    inverse_width: f64,
}

impl Histogram {
    fn new(width: f64, bins: usize) -> Self {
        Histogram {
            width,
            used: vec![0; bins],
            not_used: vec![0; bins],
            used_beyond: 0,
            not_used_beyond: 0,
            inverse_width: 1.0 / width,
        }
    }

    #[inline]
    fn add(&mut self, d: f64, used: bool) {
        let k = (d * self.inverse_width) as usize;
        match (k < self.used.len(), used) {
            (true, true) => self.used[k] += 1,
            (true, false) => self.not_used[k] += 1,
            (false, true) => self.used_beyond += 1,
            (false, false) => self.not_used_beyond += 1,
        }
    }

    fn merge(&mut self, o: &Histogram) {
        for (a, b) in self.used.iter_mut().zip(&o.used) {
            *a += b;
        }
        for (a, b) in self.not_used.iter_mut().zip(&o.not_used) {
            *a += b;
        }
        self.used_beyond += o.used_beyond;
        self.not_used_beyond += o.not_used_beyond;
    }
}

/// What the residuals are measured against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Basis {
    /// The calibration reported.
    Calibration,
    /// The plain least-squares fit of every pose, which the chosen estimator then
    /// refused (no consensus, two divots).
    RefusedLeastSquares,
    /// A stored calibration's tip, which a check recording is measured against: from
    /// the stored pivot (a check in the same divot) or from the point the stored tip
    /// fits best.
    StoredTip {
        /// Measured from the stored pivot.
        from_stored_pivot: bool,
    },
}

/// The residuals of every used pose, binned.
#[derive(Clone, Debug, PartialEq)]
pub struct Residuals {
    /// What they are measured against.
    pub basis: Basis,
    /// The columns over input index (`columns.len()` of them over `total` records).
    pub columns: Vec<Column>,
    /// The distribution of the distance under the noise model, where one is known.
    pub model: Option<DistanceModel>,
    /// The distance below which the model puts [`LIMIT_LEVEL`] of the residuals.
    pub limit: Option<f64>,
    /// The histogram of distances.
    pub histogram: Histogram,
}

/// Which tool-frame direction the coverage figure follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum AxisKind {
    /// The direction of the calibrated tip from the tool's origin (the shaft, for a
    /// stylus whose markers sit behind its tip).
    Tip,
    /// The shaft measured by a spin recording.
    Shaft,
    /// The single axis the tool rotated about (a refused recording).
    RotationAxis,
    /// The direction the motion determines worst (a refused recording).
    Weakest,
}

/// The orientations of the poses: one tool-frame direction followed over the recording,
/// on an equal-area (Lambert azimuthal) projection of the hemisphere around its mean
/// direction, and the spin of the tool about it.
#[derive(Clone, Debug, PartialEq)]
pub struct Coverage {
    /// The followed direction, a unit tool-frame vector.
    pub axis: [f64; 3],
    /// What it is.
    pub axis_kind: AxisKind,
    /// Cells across the grid.
    pub grid: usize,
    /// Poses per cell, row-major from `(-sqrt 2, -sqrt 2)`: cell `(i, j)` covers
    /// projected `x` in `[-sqrt2 + i h, -sqrt2 + (i+1) h)` and `y` likewise with `j`,
    /// `h = 2 sqrt2 / grid`, index `j * grid + i`. A direction at tilt `theta` and
    /// azimuth `phi` projects to `2 sin(theta/2) (cos phi, sin phi)`.
    pub cells: Vec<u32>,
    /// Poses tilted more than 90 degrees from the mean direction (not on the grid).
    pub beyond_horizon: u64,
    /// Poses per spin bin over `[-180, 180)` degrees ([`SPIN_BINS`] bins): rotation
    /// about the followed direction relative to the mean orientation.
    pub spin: Vec<u64>,
    /// Poses tilted at least [`TILT_TARGET_DEG`], per azimuth sector (sector `k` covers
    /// azimuth `[k, k+1) * 360 / SECTORS` degrees).
    pub sectors: [u64; SECTORS],
    /// Poses counted.
    pub poses: u64,
    /// The largest tilt seen (degrees).
    pub max_tilt_deg: f64,
    /// The motion of the poses (the rotation seen by each tool-frame direction).
    pub motion: Motion,
    /// Tool-frame unit vector of azimuth 0 (perpendicular to `axis`), seen from the mean
    /// orientation; azimuth 90 is `axis x azimuth0`.
    pub azimuth_zero: [f64; 3],
}

impl Coverage {
    /// The sectors that no pose (or too few) tilted to [`TILT_TARGET_DEG`]: the
    /// directions still to tilt towards.
    pub fn needs_tilt(&self) -> Vec<usize> {
        let min = (self.poses as f64 * SECTOR_MIN_FRACTION).max(1.0);
        (0..SECTORS)
            .filter(|&k| (self.sectors[k] as f64) < min)
            .collect()
    }
}

/// The moving reference's own motion over one column of input index, relative to its
/// first pose.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReferenceColumn {
    /// Distance of its origin from where it started (input units).
    pub displacement: Span,
    /// Rotation angle from its first orientation (degrees).
    pub angle_deg: Span,
}

/// Everything a report's figures draw, in bounded size.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportData {
    /// Records read.
    pub total: usize,
    /// Records holding a usable pose (before any rejection).
    pub usable: usize,
    /// Records not used before solving, by reason.
    pub skipped: BTreeMap<SkipReason, usize>,
    /// Time of the first and the last record that carry one (seconds).
    pub time_span: Option<(f64, f64)>,
    /// The time of the first and the last record of each column of the plots over time
    /// (seconds, on the recording's clock), when every record carries a time and the
    /// times do not run backwards; else the plots are drawn against the input index.
    pub column_times: Option<Vec<(f64, f64)>>,
    /// The residuals, when there is a fit to measure them against.
    pub residuals: Option<Residuals>,
    /// The orientations.
    pub coverage: Coverage,
    /// A moving reference's motion over time, columns as for the residuals.
    pub reference: Option<Vec<ReferenceColumn>>,
}

impl ReportData {
    /// Columns of the plots over time.
    pub fn columns(&self) -> usize {
        self.residuals
            .as_ref()
            .map(|r| r.columns.len())
            .or_else(|| self.reference.as_ref().map(|r| r.len()))
            .unwrap_or_else(|| self.total.clamp(1, Layout::default().columns))
    }

    /// The time of the record of input index `index` (seconds), when the columns have
    /// times: linear between the first and the last record of its column.
    pub fn time_of(&self, index: usize) -> Option<f64> {
        let times = self.column_times.as_ref()?;
        let columns = times.len();
        let c = column_of(index, columns, self.total);
        let (first, last) = column_bounds(c, columns, self.total);
        let (t0, t1) = times[c];
        if last <= first {
            return Some(t0);
        }
        let f = (index.clamp(first, last) - first) as f64 / (last - first) as f64;
        Some(t0 + (t1 - t0) * f)
    }
}

/// The input indices of the first and the last record of column `c` (of `columns` over
/// `total` records, `columns <= total`: every column holds one at least).
pub fn column_bounds(c: usize, columns: usize, total: usize) -> (usize, usize) {
    let first_of = |c: usize| -> usize {
        if c == 0 {
            return 0;
        }
        // The first index whose column is at least c.
        let mut i = ((c as f64 * total as f64 / columns.max(1) as f64).floor() as usize)
            .saturating_sub(2)
            .min(total);
        while i < total && column_of(i, columns, total) < c {
            i += 1;
        }
        i
    };
    let first = first_of(c);
    let end = if c + 1 >= columns {
        total
    } else {
        first_of(c + 1)
    };
    (first, end.saturating_sub(1).max(first))
}

/// The time of each column's first and last record from the samples of pass 1 (linear
/// between samples), or `None` unless every record has a time and they never decrease.
fn column_times(
    times: &[(usize, f64)],
    timed: usize,
    columns: usize,
    total: usize,
) -> Option<Vec<(f64, f64)>> {
    if total == 0 || timed < total || times.is_empty() {
        return None;
    }
    if !times.iter().all(|(_, t)| t.is_finite())
        || times
            .windows(2)
            .any(|w| w[1].1 < w[0].1 || w[1].0 <= w[0].0)
    {
        return None;
    }
    let at = |i: usize| -> f64 {
        let k = times.partition_point(|&(j, _)| j <= i);
        if k == 0 {
            return times[0].1;
        }
        if k == times.len() {
            return times[k - 1].1;
        }
        let (i0, t0) = times[k - 1];
        let (i1, t1) = times[k];
        t0 + (t1 - t0) * (i - i0) as f64 / (i1 - i0) as f64
    };
    Some(
        (0..columns)
            .map(|c| {
                let (first, last) = column_bounds(c, columns, total);
                (at(first), at(last.max(first)))
            })
            .collect(),
    )
}

/// What the residuals are measured against, as the run knows it.
pub(crate) struct Fit {
    pub basis: Basis,
    pub tip: Vector3<f64>,
    /// One centre per divot (one for a single pivot).
    pub centres: Vec<Vector3<f64>>,
    /// Input indices, sorted.
    pub rejected: Vec<usize>,
    /// Input indices, sorted.
    pub trimmed: Vec<usize>,
    pub model: Option<DistanceModel>,
    /// Histogram range (input units).
    pub range: f64,
}

impl Fit {
    #[inline]
    fn kind(&self, index: usize) -> Kind {
        if !self.rejected.is_empty() && self.rejected.binary_search(&index).is_ok() {
            Kind::Rejected
        } else if !self.trimmed.is_empty() && self.trimmed.binary_search(&index).is_ok() {
            Kind::Trimmed
        } else {
            Kind::Used
        }
    }

    #[inline]
    fn residual(&self, r: &Matrix3<f64>, t: &Vector3<f64>) -> f64 {
        let q = r * self.tip + t;
        if self.centres.len() == 1 {
            return (q - self.centres[0]).norm();
        }
        self.centres
            .iter()
            .map(|c| (q - c).norm())
            .fold(f64::INFINITY, f64::min)
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Used,
    Rejected,
    Trimmed,
}

/// The fixed frame of the coverage projection.
struct Projection {
    /// Tool-frame followed direction.
    s: Vector3<f64>,
    /// Nearest rotation to the mean orientation.
    r0: Matrix3<f64>,
    /// Tracker-frame (or reference-frame) mean direction and the azimuth basis.
    m: Vector3<f64>,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    /// Cosine of the target tilt.
    target_cos: f64,
    /// `W` with `sum(W .* R) = vee(R0^T R) . s`.
    spin_weights: Matrix3<f64>,
}

impl Projection {
    fn new(s: Vector3<f64>, mean_r: &Matrix3<f64>) -> (Self, Vector3<f64>) {
        let r0 = nearest_rotation(mean_r);
        // Azimuth 0: the tool axis most perpendicular to s, made perpendicular.
        let pick = [Vector3::x(), Vector3::y(), Vector3::z()]
            .into_iter()
            .min_by(|a, b| a.dot(&s).abs().total_cmp(&b.dot(&s).abs()))
            .expect("three axes");
        let a0 = (pick - s * pick.dot(&s)).normalize();
        // The mean direction itself (the mean rotation's polar factor is poorly
        // determined when the tool spun all round); azimuth 0 from the polar factor.
        let mean = mean_r * s;
        let m = if mean.norm() > 1e-6 {
            mean.normalize()
        } else {
            r0 * s
        };
        let b = r0 * a0;
        let e1 = (b - m * m.dot(&b)).try_normalize(1e-9).unwrap_or_else(|| {
            m.cross(&Vector3::x())
                .try_normalize(1e-9)
                .unwrap_or(Vector3::y())
        });
        let e2 = m.cross(&e1);
        let mut spin_weights = Matrix3::zeros();
        spin_weights.set_column(0, &(r0.column(1) * s.z - r0.column(2) * s.y));
        spin_weights.set_column(1, &(r0.column(2) * s.x - r0.column(0) * s.z));
        spin_weights.set_column(2, &(r0.column(0) * s.y - r0.column(1) * s.x));
        (
            Projection {
                s,
                r0,
                m,
                e1,
                e2,
                target_cos: TILT_TARGET_DEG.to_radians().cos(),
                spin_weights,
            },
            a0,
        )
    }
}

/// The rotation nearest to `m` (polar decomposition), or the identity.
fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => {
            let mut r = u * v_t;
            if r.determinant() < 0.0 {
                let mut u = u;
                u.column_mut(2).neg_mut();
                r = u * v_t;
            }
            if r.iter().all(|x| x.is_finite()) {
                r
            } else {
                Matrix3::identity()
            }
        }
        _ => Matrix3::identity(),
    }
}

/// One chunk's bins.
pub(crate) struct State {
    columns: Vec<Column>,
    histogram: Histogram,
    cells: Vec<u32>,
    beyond_horizon: u64,
    spin: Vec<u64>,
    sectors: [u64; SECTORS],
    poses: u64,
    /// The lowest cosine of the tilt.
    min_z: f64,
    reference: Vec<ReferenceColumn>,
    reference0: Option<Pose<Reference, Tracker>>,
}

impl State {
    pub(crate) fn merge(&mut self, o: State) {
        for (a, b) in self.columns.iter_mut().zip(&o.columns) {
            a.merge(b);
        }
        self.histogram.merge(&o.histogram);
        for (a, b) in self.cells.iter_mut().zip(&o.cells) {
            *a += b;
        }
        self.beyond_horizon += o.beyond_horizon;
        for (a, b) in self.spin.iter_mut().zip(&o.spin) {
            *a += b;
        }
        for (a, b) in self.sectors.iter_mut().zip(&o.sectors) {
            *a += b;
        }
        self.poses += o.poses;
        self.min_z = self.min_z.min(o.min_z);
    }
}

pub(crate) struct Gatherer<'a> {
    fit: Option<&'a Fit>,
    proj: &'a Projection,
    columns: usize,
    /// Columns per input index.
    column_scale: f64,
    /// Grid cells per unit of the projection.
    cell_scale: f64,
    grid: usize,
    bins: usize,
    range: f64,
}

impl Gatherer<'_> {
    #[inline]
    fn column(&self, index: usize) -> usize {
        ((index as f64 * self.column_scale) as usize).min(self.columns - 1)
    }

    pub(crate) fn state(&self) -> State {
        let range = self.range;
        State {
            columns: vec![Column::default(); self.columns],
            histogram: Histogram::new(range / self.bins as f64, self.bins),
            cells: vec![0; self.grid * self.grid],
            beyond_horizon: 0,
            spin: vec![0; SPIN_BINS],
            sectors: [0; SECTORS],
            poses: 0,
            min_z: 1.0,
            reference: Vec::new(),
            reference0: None,
        }
    }

    #[inline]
    pub(crate) fn visit(&self, st: &mut State, index: usize, r: &Matrix3<f64>, t: &Vector3<f64>) {
        let col = self.column(index);
        let mut in_solve = true;
        if let Some(fit) = self.fit {
            let d = fit.residual(r, t);
            let kind = fit.kind(index);
            let c = &mut st.columns[col];
            match kind {
                Kind::Used => c.used.add(d),
                Kind::Rejected => c.rejected.add(d),
                Kind::Trimmed => c.trimmed.add(d),
            }
            in_solve = kind == Kind::Used;
            st.histogram.add(d, in_solve);
        }
        if !in_solve {
            return;
        }
        // Coverage of the poses in the solve. For unit d and m the chord is
        // sqrt(2 - 2z) and its ratio to the in-plane length sqrt(1 - z^2) is
        // sqrt(2 / (1 + z)): one square root.
        let p = self.proj;
        st.poses += 1;
        let d = r * p.s;
        let (x, y, z) = (d.dot(&p.e1), d.dot(&p.e2), d.dot(&p.m));
        st.min_z = st.min_z.min(z);
        if z < 0.0 {
            st.beyond_horizon += 1;
        } else {
            let f = (2.0 / (1.0 + z)).sqrt();
            let cell = |v: f64| {
                (((v + std::f64::consts::SQRT_2) * self.cell_scale) as usize).min(self.grid - 1)
            };
            st.cells[cell(y * f) * self.grid + cell(x * f)] += 1;
        }
        if z <= p.target_cos {
            st.sectors[sector(x, y)] += 1;
        }
        // Spin: the twist about s of R0^T R, 2 atan2(vee(R0^T R) . s, 1 + trace(R0^T R));
        // both are linear in R: sums of R weighted elementwise.
        let twist = 2.0 * fast_atan2(p.spin_weights.dot(r), 1.0 + p.r0.dot(r));
        // twist is within (-360, 360] degrees: wrap to [0, 360) from -180.
        let mut wrapped = twist.to_degrees() + 180.0;
        if wrapped < 0.0 {
            wrapped += 360.0;
        } else if wrapped >= 360.0 {
            wrapped -= 360.0;
        }
        let k = ((wrapped * (SPIN_BINS as f64 / 360.0)) as usize).min(SPIN_BINS - 1);
        st.spin[k] += 1;
    }

    fn visit_reference(&self, st: &mut State, index: usize, reference: &Pose<Reference, Tracker>) {
        let first = *st.reference0.get_or_insert(*reference);
        if st.reference.is_empty() {
            st.reference = vec![ReferenceColumn::default(); self.columns];
        }
        let col = self.column(index);
        let disp = (reference.translation() - first.translation()).norm();
        let rel = first.rotation().transpose() * reference.rotation();
        let angle = ((rel.trace() - 1.0) / 2.0)
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees();
        st.reference[col].displacement.add(disp);
        st.reference[col].angle_deg.add(angle);
    }
}

/// `atan2(y, x)` within 2e-5 rad, by an odd polynomial of degree 11 for atan on [0, 1]
/// after folding the octants: the spin histogram's bins are 10 degrees wide, and this
/// costs a fraction of the library's atan2 on the report's pass over every pose.
#[inline]
fn fast_atan2(y: f64, x: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let (num, den) = if ay > ax { (ax, ay) } else { (ay, ax) };
    if den == 0.0 {
        return 0.0;
    }
    let z = num / den;
    let z2 = z * z;
    let mut a = z
        * (0.999_977_26
            + z2 * (-0.332_623_47
                + z2 * (0.193_543_46
                    + z2 * (-0.116_432_87 + z2 * (0.052_653_32 - z2 * 0.011_721_20)))));
    if ay > ax {
        a = FRAC_PI_2 - a;
    }
    if x < 0.0 {
        a = PI - a;
    }
    if y < 0.0 {
        -a
    } else {
        a
    }
}

/// The azimuth sector of the in-plane direction `(x, y)`: twelve of 30 degrees, found by
/// comparing with tan 30 and tan 60 in the quadrant.
#[inline]
fn sector(x: f64, y: f64) -> usize {
    const _: () = assert!(SECTORS == 12);
    const TAN30: f64 = 0.577_350_269_189_625_8;
    const TAN60: f64 = 1.732_050_807_568_877_2;
    let (ax, ay) = (x.abs(), y.abs());
    let sub = if ay < ax * TAN30 {
        0
    } else if ay < ax * TAN60 {
        1
    } else {
        2
    };
    match (x >= 0.0, y >= 0.0) {
        (true, true) => sub,
        (false, true) => 5 - sub,
        (false, false) => 6 + sub,
        (true, false) => 11 - sub,
    }
}

/// The bins of one report: the projection and layout, fixed before a pass; the
/// per-chunk [`State`] is filled by [`Binner::visit`] and finished into a [`ReportData`].
pub(crate) struct Binner {
    proj: Projection,
    azimuth_zero: Vector3<f64>,
    axis_kind: AxisKind,
    columns: usize,
    total: usize,
    grid: usize,
    bins: usize,
    range: f64,
}

impl Binner {
    /// The bins for `scan`, following the tool-frame direction `axis`; `fit` sets the
    /// histogram range.
    pub(crate) fn new<W: Frame>(
        scan: &Scan<W>,
        fit: Option<&Fit>,
        axis: (Vector3<f64>, AxisKind),
        layout: &Layout,
    ) -> Self {
        let total = scan.total;
        let s = if axis.0.norm() > 0.0 && axis.0.iter().all(|x| x.is_finite()) {
            axis.0.normalize()
        } else {
            Vector3::z()
        };
        let (proj, azimuth_zero) = Projection::new(s, scan.acc.mean_rotation());
        Binner {
            proj,
            azimuth_zero,
            axis_kind: axis.1,
            columns: layout.columns.max(1).min(total.max(1)),
            total,
            grid: layout.grid.max(2),
            bins: layout.histogram_bins.max(1),
            range: fit.map_or(1.0, |f| f.range),
        }
    }

    /// The visitor of a pass measuring residuals against `fit`.
    pub(crate) fn gatherer<'a>(&'a self, fit: Option<&'a Fit>) -> Gatherer<'a> {
        Gatherer {
            fit,
            proj: &self.proj,
            columns: self.columns,
            column_scale: self.columns as f64 / self.total.max(1) as f64,
            cell_scale: self.grid as f64 / (2.0 * std::f64::consts::SQRT_2),
            grid: self.grid,
            bins: self.bins,
            range: self.range,
        }
    }

    /// The report's data from the merged bins; `fit` gives the noise model.
    pub(crate) fn finish<W: Frame>(
        &self,
        mut state: State,
        scan: &Scan<W>,
        fit: Option<&Fit>,
    ) -> ReportData {
        for &i in &scan.unused {
            state.columns[column_of(i, self.columns, self.total)].skipped += 1;
        }
        let residuals = fit.map(|f| Residuals {
            basis: f.basis,
            columns: state.columns.clone(),
            model: f.model,
            limit: f.model.map(|m| m.quantile(LIMIT_LEVEL)),
            histogram: state.histogram.clone(),
        });
        let max_tilt_deg = if state.poses > 0 {
            state.min_z.clamp(-1.0, 1.0).acos().to_degrees()
        } else {
            0.0
        };
        let s = self.proj.s;
        let a0 = self.azimuth_zero;
        ReportData {
            total: self.total,
            usable: scan.acc.len() as usize,
            skipped: scan.skipped.clone(),
            time_span: scan.time_span,
            column_times: column_times(&scan.times, scan.timed, self.columns, self.total),
            residuals,
            coverage: Coverage {
                axis: [s.x, s.y, s.z],
                axis_kind: self.axis_kind,
                grid: self.grid,
                cells: state.cells,
                beyond_horizon: state.beyond_horizon,
                spin: state.spin,
                sectors: state.sectors,
                poses: state.poses,
                max_tilt_deg,
                motion: Motion::from_s_rr(&scan.acc.s_rr(), scan.acc.len()),
                azimuth_zero: [a0.x, a0.y, a0.z],
            },
            reference: (!state.reference.is_empty()).then_some(state.reference),
        }
    }
}

/// The merged states of a pass's chunks, in input order.
pub(crate) fn merge_states(parts: Vec<State>, g: &Gatherer) -> State {
    let mut parts = parts.into_iter();
    let mut st = parts.next().unwrap_or_else(|| g.state());
    for p in parts {
        st.merge(p);
    }
    st
}

/// The pass: bins every used pose of `scan` (and, in a reference's frame, the
/// reference's poses). `fit` is what the residuals are measured against (none for a
/// recording refused before any fit); `axis` the tool-frame direction the coverage
/// follows.
pub(crate) fn gather<W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    fit: Option<&Fit>,
    axis: (Vector3<f64>, AxisKind),
    layout: &Layout,
) -> Result<ReportData, Error> {
    let binner = Binner::new(scan, fit, axis, layout);
    let g = binner.gatherer(fit);
    let state = if W::NAME == Reference::NAME {
        // The records again: they hold the reference's own poses.
        let mut st = g.state();
        pipeline::for_each_record::<W, Error>(source, scan.dedupe, |index, rec, used| {
            if let Some(Ok(reference)) = &rec.reference {
                g.visit_reference(&mut st, index, reference);
            }
            if let Some(p) = used {
                g.visit(&mut st, index, p.rotation(), p.translation());
            }
            Ok(())
        })?;
        st
    } else {
        let parts = pipeline::for_each_used(
            source,
            scan,
            || g.state(),
            |st, index, p: &Pose<Tool, W>| g.visit(st, index, p.rotation(), p.translation()),
        )?;
        merge_states(parts, &g)
    };
    Ok(binner.finish(state, scan, fit))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{calibrate_with_data, Options, Poses};
    use pivotcal_core::{Simulation, Tracker};
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    /// The distance model against a direct Monte Carlo of `|r|` for Gaussian residuals
    /// with variances `(a, b, b)`.
    #[test]
    fn distance_cdf_matches_sampled_gaussians() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for (a, b) in [(0.04, 0.04), (0.04, 0.09), (0.01, 0.5), (0.2, 0.2000001)] {
            let model = DistanceModel {
                along: a,
                across: b,
                fitted: true,
            };
            let n = 200_000;
            let mut d: Vec<f64> = (0..n)
                .map(|_| {
                    let mut g = |s: f64| -> f64 {
                        let z: f64 = StandardNormal.sample(&mut rng);
                        z * s.sqrt()
                    };
                    (g(a).powi(2) + g(b).powi(2) + g(b).powi(2)).sqrt()
                })
                .collect();
            d.sort_by(f64::total_cmp);
            for p in [0.1, 0.5, 0.9, 0.99, 0.999] {
                let sampled = d[(p * n as f64) as usize];
                let q = model.quantile(p);
                assert!(
                    (q - sampled).abs() < 0.02 * sampled.max(1e-3) + 0.002,
                    "a {a} b {b}: quantile {p}: model {q}, sampled {sampled}"
                );
            }
        }
        // The isotropic case is the Maxwell distribution: P(|r| <= s x) at x = 1, 2.
        let m = DistanceModel::isotropic(1.0);
        assert!((m.cdf(1.0) - 0.198_748_043).abs() < 1e-6, "{}", m.cdf(1.0));
        assert!((m.cdf(2.0) - 0.738_535_870).abs() < 1e-6, "{}", m.cdf(2.0));
    }

    /// On a clean simulated recording about 0.1% of the residuals lie beyond the fitted
    /// noise model's 99.9% limit, and every pose is in the columns once.
    #[test]
    fn limit_holds_a_thousandth_of_clean_residuals() {
        let rec = Simulation {
            poses: 20_000,
            rot_noise_deg: 0.05,
            seed: 11,
            ..Simulation::default()
        }
        .generate::<Tracker>();
        let layout = Layout {
            columns: 20_000,
            ..Layout::default()
        };
        let out = calibrate_with_data(&Poses::new("sim", &rec.poses), &Options::default(), &layout);
        let data = out.data.unwrap().unwrap();
        let res = data.residuals.unwrap();
        let limit = res.limit.unwrap();
        assert!(res.model.unwrap().fitted);
        let beyond = res.columns.iter().filter(|c| c.used.max > limit).count();
        let counted: u64 = res.columns.iter().map(|c| c.used.count).sum();
        assert_eq!(counted, 20_000);
        // Expected 20, sd 4.5.
        assert!((5..=40).contains(&beyond), "{beyond} beyond {limit}");
        // Coverage: a 30 degree cone, tilted every way.
        let cov = &data.coverage;
        assert_eq!(cov.axis_kind, AxisKind::Tip);
        assert!(
            (cov.max_tilt_deg - 30.0).abs() < 2.0,
            "{}",
            cov.max_tilt_deg
        );
        assert!(cov.needs_tilt().is_empty(), "{:?}", cov.sectors);
        assert_eq!(cov.cells.iter().map(|&c| c as u64).sum::<u64>(), 20_000);
        // Full spin: every spin bin holds about 1/36 of the poses.
        for &s in &cov.spin {
            assert!((400..=720).contains(&s), "{:?}", cov.spin);
        }
    }

    /// The columns partition the input indices, in order.
    #[test]
    fn column_bounds_partition_the_records() {
        for (columns, total) in [
            (1, 1),
            (3, 7),
            (820, 820),
            (820, 1000),
            (820, 1_000_003),
            (7, 100),
        ] {
            let mut next = 0;
            for c in 0..columns {
                let (first, last) = column_bounds(c, columns, total);
                assert_eq!(first, next, "{columns} over {total}: column {c}");
                assert!(last >= first);
                for i in [first, last] {
                    assert_eq!(column_of(i, columns, total), c);
                }
                next = last + 1;
            }
            assert_eq!(next, total);
        }
    }

    /// The columns' times, from the samples of pass 1 over a long recording split into
    /// chunks, are the records' own times: a clock of 100 Hz with a pause of 5 s.
    #[test]
    fn column_times_are_the_records_times() {
        let total = 300_000;
        let time = |i: usize| i as f64 * 0.01 + if i >= 120_000 { 5.0 } else { 0.0 } + 17.0;
        // What pass 1 keeps, over four chunks.
        let mut times = Vec::new();
        let mut timed = 0;
        for chunk in 0..4 {
            let offset = chunk * total / 4;
            let mut samples = crate::pipeline::tests_time_samples();
            for local in 0..total / 4 {
                samples.add(local, time(offset + local));
                timed += 1;
            }
            times.extend(crate::pipeline::tests_finish_samples(samples, offset));
        }
        assert!(times.len() <= 4 * (crate::pipeline::TIME_SAMPLES + 1));
        let cols = column_times(&times, timed, 820, total).unwrap();
        let mut worst = 0.0f64;
        for (c, &(t0, t1)) in cols.iter().enumerate() {
            let (first, last) = column_bounds(c, 820, total);
            // Interpolation across the pause puts at most a column's first or last
            // record off by the pause's share of a sample's stride.
            if (first..=last).contains(&120_000) || (first..=last).contains(&119_999) {
                continue;
            }
            worst = worst
                .max((t0 - time(first)).abs())
                .max((t1 - time(last)).abs());
        }
        assert!(worst < 1e-6, "{worst}");
        let data = ReportData {
            total,
            usable: total,
            skipped: BTreeMap::new(),
            time_span: Some((time(0), time(total - 1))),
            column_times: Some(cols),
            residuals: None,
            coverage: Coverage {
                axis: [0.0, 0.0, 1.0],
                axis_kind: AxisKind::Tip,
                grid: 1,
                cells: vec![0],
                beyond_horizon: 0,
                spin: vec![],
                sectors: [0; SECTORS],
                poses: 0,
                max_tilt_deg: 0.0,
                motion: Motion::from_s_rr(&Matrix3::zeros(), 0),
                azimuth_zero: [1.0, 0.0, 0.0],
            },
            reference: None,
        };
        for i in [0, 1, 777, 100_000, 250_001, total - 1] {
            assert!((data.time_of(i).unwrap() - time(i)).abs() < 1e-6, "{i}");
        }
        // A record without a time, or a clock running backwards: no times.
        assert!(column_times(&times, timed - 1, 820, total).is_none());
        let mut back = times.clone();
        back[10].1 = back[9].1 - 1.0;
        assert!(column_times(&back, timed, 820, total).is_none());
    }

    /// The sector by comparisons is the sector of the angle.
    #[test]
    fn sectors_are_the_angles_twelfths() {
        for k in 0..3600 {
            let a = (k as f64 + 0.37) / 10.0;
            let (x, y) = (a.to_radians().cos() * 2.5, a.to_radians().sin() * 2.5);
            assert_eq!(sector(x, y), (a / 30.0) as usize, "{a}");
        }
    }

    #[test]
    fn fast_atan2_is_atan2() {
        let mut worst = 0.0f64;
        for k in 0..20_000 {
            let a = -std::f64::consts::PI + k as f64 * std::f64::consts::TAU / 20_000.0 + 1e-4;
            for r in [1e-3, 1.0, 7.5] {
                let (y, x) = (r * a.sin(), r * a.cos());
                worst = worst.max((fast_atan2(y, x) - y.atan2(x)).abs());
            }
        }
        assert!(worst < 2e-5, "{worst}");
    }

    /// The spin by elementwise weights is the twist angle of `R0^T R` about `s`.
    #[test]
    fn spin_weights_give_the_twist() {
        use nalgebra::{Rotation3, Unit};
        let s = Vector3::new(0.1, -0.2, 0.97).normalize();
        let mean = Rotation3::from_euler_angles(0.3, -0.2, 1.1).into_inner();
        let (p, _) = Projection::new(s, &mean);
        for (spin, tilt) in [(0.7, 0.0), (-2.5, 0.0), (1.3, 0.2)] {
            let twist = Rotation3::from_axis_angle(&Unit::new_normalize(s), spin);
            let swing =
                Rotation3::from_axis_angle(&Unit::new_normalize(s.cross(&Vector3::x())), tilt);
            let r = p.r0 * (swing * twist).into_inner();
            let got = 2.0 * fast_atan2(p.spin_weights.dot(&r), 1.0 + p.r0.dot(&r));
            // Swing-twist: the twist of R0^T R about s is the spin (the swing is about an
            // axis perpendicular to s).
            assert!((got - spin).abs() < 1e-4, "spin {spin}, tilt {tilt}: {got}");
        }
    }

    /// Slips are marked rejected where they happened; bounded size.
    #[test]
    fn slips_are_marked_in_their_columns() {
        let rec = Simulation {
            poses: 3000,
            outlier_fraction: 0.05,
            seed: 5,
            ..Simulation::default()
        }
        .generate::<Tracker>();
        let out = calibrate_with_data(
            &Poses::new("sim", &rec.poses),
            &Options::default(),
            &Layout::default(),
        );
        let report = out.result.unwrap();
        let res = out.data.unwrap().unwrap().residuals.unwrap();
        assert_eq!(res.columns.len(), 800);
        let rejected: u64 = res.columns.iter().map(|c| c.rejected.count).sum();
        assert_eq!(rejected as usize, report.poses_rejected);
        for (i, _) in rec.slipped.iter().enumerate().filter(|(_, s)| **s) {
            let c = &res.columns[column_of(i, 800, 3000)];
            assert!(c.rejected.count > 0, "slip {i} not marked");
            assert!(c.rejected.max > res.limit.unwrap());
        }
    }

    /// A tool turned about one axis only is refused, and the data still show it: every
    /// pose points the rotation axis the same way, no sector reached the target tilt.
    #[test]
    fn refused_single_axis_still_shows_the_coverage() {
        use nalgebra::{Rotation3, Unit};
        let axis = Unit::new_normalize(Vector3::new(0.1, 0.2, 1.0));
        let poses: Vec<Pose<Tool, Tracker>> = (0..200)
            .map(|k| {
                let r = Rotation3::from_axis_angle(&axis, (k as f64 * 1.7).to_radians());
                Pose::from_rotation(
                    &r,
                    Vector3::new(1.0, 2.0, 3.0) - r * Vector3::new(0.0, 0.0, 150.0),
                )
                .unwrap()
            })
            .collect();
        let out = calibrate_with_data(
            &Poses::new("spin", &poses),
            &Options::default(),
            &Layout::default(),
        );
        assert!(matches!(out.result, Err(Error::NoCalibration { .. })));
        let data = out.data.unwrap().unwrap();
        assert!(data.residuals.is_none());
        let cov = &data.coverage;
        assert_eq!(cov.axis_kind, AxisKind::RotationAxis);
        let a = Vector3::from(cov.axis);
        assert!(a.dot(&axis).abs() > 0.999, "{a:?}");
        assert!(cov.max_tilt_deg < 0.1, "{}", cov.max_tilt_deg);
        assert_eq!(cov.needs_tilt().len(), SECTORS);
        // It spun through about 340 degrees.
        assert!(
            cov.spin.iter().filter(|&&s| s > 0).count() >= 30,
            "{:?}",
            cov.spin
        );
    }
}
