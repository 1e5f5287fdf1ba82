//! Printing results: the human table and the CONVENTIONS.md JSON object.

use crate::error::{write_error, CliError, CliResult};
use pivotcal_core::{Calibration, Frame};
use pivotcal_io::calfile::{matrix_json, CalibrationFile, EllipsoidJson};
use pivotcal_io::export::{self, OutFormat};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Everything about a run that is not in the core's `Calibration`.
pub struct RunInfo<'a> {
    /// The input as named, with its detected format.
    pub input: String,
    /// Every pose read.
    pub poses_total: usize,
    /// Indices of poses read but not used.
    pub outliers: Vec<usize>,
    /// Unused poses by reason.
    pub skipped: BTreeMap<String, usize>,
    /// Estimator name.
    pub method: &'a str,
    /// Outlier handling name.
    pub robust: &'a str,
    /// Input units, where known.
    pub units: Option<String>,
    /// Warnings beyond the calibration's own.
    pub warnings: Vec<String>,
}

/// The JSON object of CONVENTIONS.md (and the `--out` file).
pub fn calibration_file<W: Frame>(cal: &Calibration<W>, info: &RunInfo) -> CalibrationFile {
    let e = cal.tip_ellipsoid(0.95);
    let (weak, weak_sd) = cal.weakest_direction();
    let mut axes = [[0.0; 3]; 3];
    for (k, axis) in axes.iter_mut().enumerate() {
        let c = e.axes.column(k);
        *axis = [c[0], c[1], c[2]];
    }
    let mut warnings = cal.warnings.clone();
    warnings.extend(info.warnings.iter().cloned());
    let finite = |x: f64| x.is_finite().then_some(x);
    CalibrationFile {
        tip: cal.tip.to_array(),
        pivot: cal.pivot.to_array(),
        tip_covariance: matrix_json(&cal.tip_covariance),
        pivot_covariance: matrix_json(&cal.pivot_covariance),
        poses_total: info.poses_total,
        poses_used: cal.poses_used,
        outliers: info.outliers.clone(),
        rms_component: cal.figures.rms_component,
        rms_distance: cal.figures.rms_distance,
        mean_distance: cal.figures.mean_distance,
        max_distance: cal.figures.max_distance,
        method: info.method.to_string(),
        robust: info.robust.to_string(),
        units: info.units.clone(),
        warnings,
        frame: W::NAME.to_string(),
        tip_ellipsoid: e
            .semi_axes
            .iter()
            .all(|s| s.is_finite())
            .then_some(EllipsoidJson {
                level: e.level,
                semi_axes: e.semi_axes,
                axes,
            }),
        residual_variance: finite(cal.residual_variance),
        orientation_spread_deg: Some(cal.motion.spread_deg),
        weakest_direction: Some([weak.x, weak.y, weak.z]),
        weakest_sd: finite(weak_sd),
        skipped: info.skipped.clone(),
        input: Some(info.input.clone()),
        extra: Default::default(),
    }
}

fn unit_suffix(units: &Option<String>) -> String {
    units.as_ref().map(|u| format!(" {u}")).unwrap_or_default()
}

fn vec3(v: &[f64; 3], digits: usize) -> String {
    format!(
        "{:>12.d$} {:>12.d$} {:>12.d$}",
        v[0],
        v[1],
        v[2],
        d = digits
    )
}

/// The short human-readable table.
pub fn human(file: &CalibrationFile) -> String {
    let u = unit_suffix(&file.units);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "input            {}",
        file.input.as_deref().unwrap_or("-")
    );
    let _ = writeln!(
        s,
        "method           {} (robust: {})",
        file.method, file.robust
    );
    let _ = writeln!(
        s,
        "poses            {} used of {} read",
        file.poses_used, file.poses_total
    );
    for (reason, count) in &file.skipped {
        let _ = writeln!(s, "  not used       {count} ({reason})");
    }
    let _ = writeln!(s, "{:<17}{}{u}", "tip (Tool)", vec3(&file.tip, 4));
    let _ = writeln!(
        s,
        "{:<17}{}{u}",
        format!("pivot ({})", file.frame),
        vec3(&file.pivot, 4)
    );
    if let Some(e) = &file.tip_ellipsoid {
        let _ = writeln!(
            s,
            "tip 95% ellipsoid semi-axes{u}, with tool-frame directions:"
        );
        for k in 0..3 {
            let a = e.axes[k];
            let _ = writeln!(
                s,
                "  {:>10.4}  along [{:>7.4} {:>7.4} {:>7.4}]",
                e.semi_axes[k], a[0], a[1], a[2]
            );
        }
    } else {
        let _ = writeln!(
            s,
            "tip 95% ellipsoid: not estimable (no residual degrees of freedom)"
        );
    }
    let _ = writeln!(s, "rms_component    {:>12.4}{u}", file.rms_component);
    let _ = writeln!(s, "rms_distance     {:>12.4}{u}", file.rms_distance);
    let _ = writeln!(s, "mean_distance    {:>12.4}{u}", file.mean_distance);
    let _ = writeln!(s, "max_distance     {:>12.4}{u}", file.max_distance);
    if let Some(spread) = file.orientation_spread_deg {
        let _ = writeln!(
            s,
            "orientation spread {spread:.1} deg (root-mean-square angle from the mean orientation)"
        );
    }
    if let (Some(d), Some(sd)) = (file.weakest_direction, file.weakest_sd) {
        let _ = writeln!(
            s,
            "weakest direction [{:.4} {:.4} {:.4}] (tool frame): tip sd {:.4}{u}",
            d[0], d[1], d[2], sd
        );
    }
    if let Some(d) = file.extra.get("shaft").and_then(|v| v.as_array()) {
        let v: Vec<f64> = d.iter().filter_map(|x| x.as_f64()).collect();
        if v.len() == 3 {
            let sd = file.extra.get("shaft_sd_deg").and_then(|x| x.as_f64());
            let _ = writeln!(
                s,
                "shaft (Tool)     {} (unit vector; sd {:.3} deg)",
                vec3(&[v[0], v[1], v[2]], 5),
                sd.unwrap_or(f64::NAN)
            );
        }
    }
    if let Some(ds) = file.extra.get("pivot_distances").and_then(|v| v.as_array()) {
        for d in ds {
            if let (Some(i), Some(j), Some(x)) =
                (d["from"].as_u64(), d["to"].as_u64(), d["distance"].as_f64())
            {
                let _ = writeln!(s, "distance pivot {i} to pivot {j} {x:>10.4}{u}");
            }
        }
    }
    for w in &file.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    s
}

/// Welford mean and scatter of measured tip positions (`digitize --mean`, from a file
/// or live): one point measured by holding the tip on it.
#[derive(Clone, Copy, Debug, Default)]
pub struct MeanPoint {
    n: u64,
    mean: nalgebra::Vector3<f64>,
    m2: nalgebra::Vector3<f64>,
}

impl MeanPoint {
    /// Adds one measured point.
    pub fn add(&mut self, p: &nalgebra::Vector3<f64>) {
        self.n += 1;
        let d = p - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d.component_mul(&(p - self.mean));
    }

    /// Points added.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// The three report lines: mean point in `frame`, sd per axis, RMS distance from the
    /// mean and the standard error of the mean.
    pub fn report(&self, frame: &str, units: Option<&str>) -> String {
        let n = self.n;
        let u = units.map(|u| format!(" {u}")).unwrap_or_default();
        let sd = if n > 1 {
            (self.m2 / (n - 1) as f64).map(f64::sqrt)
        } else {
            nalgebra::Vector3::repeat(f64::NAN)
        };
        let m = &self.mean;
        format!(
            "mean point ({frame}) {:.4} {:.4} {:.4}{u}\n\
             sd per axis       {:.4} {:.4} {:.4}{u}\n\
             rms distance from mean {:.4}{u}; standard error of the mean {:.4}{u}; {n} poses\n",
            m.x,
            m.y,
            m.z,
            sd.x,
            sd.y,
            sd.z,
            (self.m2.sum() / n.max(1) as f64).sqrt(),
            (self.m2.sum() / ((n.max(2) - 1) as f64 * n.max(1) as f64)).sqrt()
        )
    }
}

/// The end of every calibration, from a file or live: save it (`--out`), print it
/// (table, or JSON with `--json`), then check the user's limit (`--max-rms-distance`,
/// exit 4 after printing, so the result is still seen).
pub fn emit(
    file: &CalibrationFile,
    out: Option<&str>,
    out_format: Option<&str>,
    json: bool,
    max_rms_distance: Option<f64>,
) -> CliResult<std::process::ExitCode> {
    use std::io::Write;
    if let Some(path) = out {
        save(path, out_format, file)?;
    }
    let text = if json {
        file.to_json() + "\n"
    } else {
        human(file)
    };
    std::io::stdout()
        .write_all(text.as_bytes())
        .map_err(|e| write_error("stdout", e))?;
    if let Some(limit) = max_rms_distance {
        if file.rms_distance > limit {
            return Err(CliError::limit(format!(
                "rms_distance {:.4} exceeds --max-rms-distance {limit}",
                file.rms_distance
            )));
        }
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// Saves a calibration to `path` in the format named by `out_format`, else the one its
/// extension names (`.json`, `.xml` PLUS device set, `.tfm` ITK / 3D Slicer, `.txt` 4x4
/// matrix), else JSON (what `pivotcal digitize --calibration` reads back).
pub fn save(path: &str, out_format: Option<&str>, file: &CalibrationFile) -> CliResult<()> {
    let format = match out_format {
        Some(name) => name
            .parse::<OutFormat>()
            .map_err(|e| CliError::input(format!("--out-format {name}: {e}")))?,
        None => OutFormat::from_extension(std::path::Path::new(path)).unwrap_or(OutFormat::Json),
    };
    let text = export::render(format, file.tip, file.mean_distance, &plus_date_now())
        .unwrap_or_else(|| file.to_json() + "\n");
    std::fs::write(path, text).map_err(|e| write_error(path, e))
}

/// The current UTC time as PLUS writes calibration dates (`%m%d%y_%H%M%S`).
fn plus_date_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{:02}{:02}{:02}_{:02}{:02}{:02}",
        month,
        day,
        year % 100,
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn plus_date_has_the_plus_shape() {
        let d = super::plus_date_now();
        assert_eq!(d.len(), 13, "{d}");
        assert_eq!(&d[6..7], "_");
        let month: u32 = d[0..2].parse().unwrap();
        let day: u32 = d[2..4].parse().unwrap();
        assert!((1..=12).contains(&month) && (1..=31).contains(&day), "{d}");
    }
}
