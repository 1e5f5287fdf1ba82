//! Printing results: the human table and the JSON object (the engine's report).

use crate::error::{warning_text, write_error, CliError, CliResult};
use pivotcal_engine::{LimitFailure, MeanPoint, Report};
use pivotcal_io::export::{self, OutFormat};
use std::fmt::Write as _;

fn vec3(v: &[f64; 3], digits: usize) -> String {
    format!(
        "{:>12.d$} {:>12.d$} {:>12.d$}",
        v[0],
        v[1],
        v[2],
        d = digits
    )
}

fn arr(v: &nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// The short human-readable table.
pub fn human(r: &Report) -> String {
    let u = r
        .units
        .as_ref()
        .map(|u| format!(" {u}"))
        .unwrap_or_default();
    let mut s = String::new();
    let _ = writeln!(s, "input            {}", r.input.as_deref().unwrap_or("-"));
    let _ = writeln!(
        s,
        "method           {} (robust: {})",
        r.method.name(),
        r.robust.name()
    );
    let _ = writeln!(
        s,
        "poses            {} used of {} read",
        r.poses_used, r.poses_total
    );
    for (reason, count) in &r.skipped {
        let _ = writeln!(s, "  not used       {count} ({reason})");
    }
    if r.poses_rejected > 0 {
        let _ = writeln!(
            s,
            "  not used       {} (rejected as outliers)",
            r.poses_rejected
        );
    }
    if r.poses_trimmed > 0 {
        let _ = writeln!(s, "  not used       {} (motion cut away)", r.poses_trimmed);
    }
    let _ = writeln!(s, "{:<17}{}{u}", "tip (Tool)", vec3(&arr(&r.tip), 4));
    let _ = writeln!(
        s,
        "{:<17}{}{u}",
        format!("pivot ({:?})", r.frame),
        vec3(&arr(&r.pivot), 4)
    );
    if let Some(e) = &r.tip_ellipsoid {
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
    let _ = writeln!(s, "rms_component    {:>12.4}{u}", r.rms_component);
    let _ = writeln!(s, "rms_distance     {:>12.4}{u}", r.rms_distance);
    let _ = writeln!(s, "mean_distance    {:>12.4}{u}", r.mean_distance);
    let _ = writeln!(s, "max_distance     {:>12.4}{u}", r.max_distance);
    if let Some(spread) = r.orientation_spread_deg {
        let _ = writeln!(
            s,
            "orientation spread {spread:.1} deg (root-mean-square angle from the mean orientation)"
        );
    }
    if let (Some(d), Some(sd)) = (r.weakest_direction, r.weakest_sd) {
        let _ = writeln!(
            s,
            "weakest direction [{:.4} {:.4} {:.4}] (tool frame): tip sd {:.4}{u}",
            d[0], d[1], d[2], sd
        );
    }
    if let Some(sh) = &r.shaft {
        let _ = writeln!(
            s,
            "shaft (Tool)     {} (unit vector; sd {:.3} deg)",
            vec3(&arr(&sh.direction), 5),
            sh.sd_deg
        );
    }
    if let Some(mp) = &r.multi_pivot {
        for d in &mp.pivot_distances {
            let sd = match d.distance_sd {
                Some(sd) => format!(" (sd {sd:.4}{u})"),
                None => String::new(),
            };
            let _ = writeln!(
                s,
                "distance pivot {} to pivot {} {:>10.4}{u}{sd}",
                d.from, d.to, d.distance
            );
        }
    }
    for w in &r.warnings {
        let _ = writeln!(s, "warning: {}", warning_text(w));
    }
    s
}

/// The three report lines of `digitize --mean`: mean point in `frame`, sd per axis,
/// RMS distance from the mean and the standard error of the mean.
pub fn mean_report(m: &MeanPoint, frame: &str, units: Option<&str>) -> String {
    let u = units.map(|u| format!(" {u}")).unwrap_or_default();
    let (c, sd) = (m.mean(), m.sd());
    format!(
        "mean point ({frame}) {:.4} {:.4} {:.4}{u}\n\
         sd per axis       {:.4} {:.4} {:.4}{u}\n\
         rms distance from mean {:.4}{u}; standard error of the mean {:.4}{u}; {} poses\n",
        c.x,
        c.y,
        c.z,
        sd.x,
        sd.y,
        sd.z,
        m.rms_from_mean(),
        m.standard_error(),
        m.len()
    )
}

/// The end of every calibration, from a file or live: save it (`--out`), print it
/// (table, or JSON with `--json`), then check the user's limits (`--max-rms-distance`,
/// exit 4 after printing, so the result is still seen).
pub fn emit(
    report: &Report,
    out: Option<&str>,
    out_format: Option<OutFormat>,
    json: bool,
) -> CliResult<std::process::ExitCode> {
    use std::io::Write;
    if let Some(path) = out {
        save(path, out_format, report)?;
    }
    let text = if json {
        // The JSON holds the library's sentences, which name no flags: stderr repeats
        // the warnings with this command's advice.
        for w in &report.warnings {
            eprintln!("pivotcal: warning: {}", warning_text(w));
        }
        report.to_json() + "\n"
    } else {
        human(report)
    };
    std::io::stdout()
        .write_all(text.as_bytes())
        .map_err(|e| write_error("stdout", e))?;
    if let Some(f) = report.limit_failures.first() {
        return Err(match f {
            LimitFailure::RmsDistance { value, limit } => CliError::limit(format!(
                "rms_distance {value:.4} exceeds --max-rms-distance {limit}"
            )),
            _ => CliError::limit("a limit failed".to_string()),
        });
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// Saves a calibration to `path` in `format`, else the one its extension names
/// (`.json`, `.xml` PLUS device set, `.tfm` ITK / 3D Slicer, `.txt` 4x4 matrix), else
/// JSON (what `pivotcal digitize --calibration` reads back).
pub fn save(path: &str, format: Option<OutFormat>, report: &Report) -> CliResult<()> {
    let format = format
        .or_else(|| OutFormat::from_extension(std::path::Path::new(path)))
        .unwrap_or(OutFormat::Json);
    let tip = [report.tip.x, report.tip.y, report.tip.z];
    let text = export::render(format, tip, report.mean_distance, &plus_date_now())
        .unwrap_or_else(|| report.to_json() + "\n");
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
