//! Printing results: the human table and the JSON object (the engine's report).

use crate::error::{warning_text, write_error, CliError, CliResult};
use crate::outfile::OutFile;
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

/// Decimals that give `x` about `significant` significant digits (0 to 12): a
/// metre-scale recording prints as many digits as a millimetre-scale one.
pub fn decimals(x: f64, significant: i32) -> usize {
    if !(x.is_finite() && x != 0.0) {
        return 4;
    }
    (significant - 1 - x.abs().log10().floor() as i32).clamp(0, 12) as usize
}

/// A small figure (an error, a spread, a semi-axis) with 4 significant digits, never
/// rounded to zero.
pub fn sig(x: f64) -> String {
    format!("{x:.*}", decimals(x, 4))
}

/// Decimals for the coordinates of a table: 7 significant digits of the largest of
/// `vectors` (the tip of a 200 mm tool prints 4 decimals, that of a 0.2 m one 7).
fn coordinate_decimals(vectors: &[[f64; 3]]) -> usize {
    let largest =
        vectors.iter().flatten().fold(
            0.0f64,
            |m, v| if v.is_finite() { m.max(v.abs()) } else { m },
        );
    decimals(largest, 7)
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
    let d = coordinate_decimals(&[arr(&r.tip)]);
    let _ = writeln!(s, "{:<17}{}{u}", "tip (Tool)", vec3(&arr(&r.tip), d));
    let _ = writeln!(
        s,
        "{:<17}{}{u}",
        format!("pivot ({:?})", r.frame),
        vec3(&arr(&r.pivot), d)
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
                "  {:>10}  along [{:>7.4} {:>7.4} {:>7.4}]",
                sig(e.semi_axes[k]),
                a[0],
                a[1],
                a[2]
            );
        }
    } else {
        let _ = writeln!(
            s,
            "tip 95% ellipsoid: not estimable (no residual degrees of freedom)"
        );
    }
    if let Some(line) = covers_line(r) {
        let _ = writeln!(s, "  the ellipsoid  {line}");
    }
    let _ = writeln!(s, "rms_component    {:>12}{u}", sig(r.rms_component));
    let _ = writeln!(s, "rms_distance     {:>12}{u}", sig(r.rms_distance));
    let _ = writeln!(s, "mean_distance    {:>12}{u}", sig(r.mean_distance));
    let _ = writeln!(s, "max_distance     {:>12}{u}", sig(r.max_distance));
    if let (Some(tilt), Some(widest)) = (r.tilt_deg, r.tilt_max_deg) {
        let _ = writeln!(
            s,
            "tilt             {tilt:>12.1} deg (tool axis, origin to tip, from its mean direction; widest {widest:.1} deg)"
        );
    }
    if let Some(spin) = r.spin_deg {
        let _ = writeln!(s, "spin             {spin:>12.1} deg (about that axis)");
    }
    if let (Some(d), Some(sd)) = (r.weakest_direction, r.weakest_sd) {
        let _ = writeln!(
            s,
            "weakest direction [{:.4} {:.4} {:.4}] (tool frame): tip sd {}{u}",
            d[0],
            d[1],
            d[2],
            sig(sd)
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
        for p in &mp.pivot_distances {
            let sd = match p.distance_sd {
                Some(sd) => format!(" (sd {sd:.d$}{u})"),
                None => String::new(),
            };
            let _ = writeln!(
                s,
                "distance pivot {} to pivot {} {:>10.d$}{u}{sd}",
                p.from, p.to, p.distance
            );
        }
    }
    for w in &r.warnings {
        let _ = writeln!(s, "warning: {}", warning_text(w));
    }
    s
}

/// What the tip's ellipsoid (and the covariances) cover, in words for a table or a
/// page: with the tracker's stated accuracy, or this recording's noise alone.
pub fn covers_line(r: &Report) -> Option<String> {
    let u = r
        .units
        .as_ref()
        .map(|u| format!(" {u}"))
        .unwrap_or_default();
    let uncertainty = r.uncertainty.as_ref()?;
    Some(match uncertainty.tracker_accuracy {
        Some(a) => format!(
            "includes the tracker's stated accuracy ({a}{u} RMS, {})",
            uncertainty.tracker_kind.unwrap_or("optical")
        ),
        None => "covers this recording's noise only (not the tracker's systematic error: give --tracker-accuracy MM)".to_string(),
    })
}

/// The three report lines of `digitize --mean`: mean point in `frame`, sd per axis,
/// RMS distance from the mean and the standard error of the mean, with as many digits
/// at any scale.
pub fn mean_report(m: &MeanPoint, frame: &str, units: Option<&str>) -> String {
    let u = units.map(|u| format!(" {u}")).unwrap_or_default();
    let (c, sd) = (m.mean(), m.sd());
    let d = coordinate_decimals(&[arr(&c)]).max(decimals(m.standard_error(), 2));
    format!(
        "mean point ({frame}) {:.d$} {:.d$} {:.d$}{u}\n\
         sd per axis       {} {} {}{u}\n\
         rms distance from mean {}{u}; standard error of the mean {}{u}; {} poses\n",
        c.x,
        c.y,
        c.z,
        sig(sd.x),
        sig(sd.y),
        sig(sd.z),
        sig(m.rms_from_mean()),
        sig(m.standard_error()),
        m.len()
    )
}

/// How a result is printed: alone, or as one of several tools' (`--tool all`, several
/// live tools): an element of one JSON array, or a block of the table headed by its
/// tool. [`end_array`] closes the array.
#[derive(Clone, Copy)]
pub enum Shape<'a> {
    /// The only result.
    Alone,
    /// One of several; `printed` counts those printed so far.
    Element {
        /// Results printed before this one (incremented as it is printed).
        printed: &'a std::cell::Cell<usize>,
        /// The tool's name, for the table's heading.
        tool: &'a str,
    },
}

/// Closes the JSON array of several results (`[]` when none was printed).
pub fn end_array(json: bool, printed: usize) -> CliResult<()> {
    use std::io::Write;
    if !json {
        return Ok(());
    }
    let text = if printed == 0 { "[]\n" } else { "\n]\n" };
    std::io::stdout()
        .write_all(text.as_bytes())
        .map_err(|e| write_error("stdout", e))
}

/// The end of every calibration, from a file or live: save it (`--out`), print it
/// (table, or JSON with `--json`), then check the user's limits (`--max-rms-distance`,
/// exit 4 after printing, so the result is still seen). The files (`--out`, and the
/// caller's `written`, e.g. `--residuals`) are written in full to temporary files
/// first and put in place only when every limit holds: a failed limit leaves existing
/// files untouched.
pub fn emit(
    report: &Report,
    out: Option<&str>,
    out_format: Option<OutFormat>,
    json: bool,
    shape: Shape<'_>,
    mut written: Vec<OutFile>,
) -> CliResult<std::process::ExitCode> {
    use std::io::Write;
    if let Some(path) = out {
        written.push(save(path, out_format, report)?);
    }
    let text = if json {
        // The JSON holds the library's sentences, which name no flags: stderr repeats
        // the warnings with this command's advice.
        for w in &report.warnings {
            eprintln!("pivotcal: warning: {}", warning_text(w));
        }
        match shape {
            Shape::Alone => report.to_json() + "\n",
            Shape::Element { printed, .. } => {
                let indented: Vec<String> =
                    report.to_json().lines().map(|l| format!("  {l}")).collect();
                let open = if printed.get() == 0 { "[\n" } else { ",\n" };
                format!("{open}{}", indented.join("\n"))
            }
        }
    } else {
        match shape {
            Shape::Alone => human(report),
            Shape::Element { printed, tool } => {
                let gap = if printed.get() == 0 { "" } else { "\n" };
                format!("{gap}== tool {tool} ==\n{}", human(report))
            }
        }
    };
    if let Shape::Element { printed, .. } = shape {
        printed.set(printed.get() + 1);
    }
    std::io::stdout()
        .write_all(text.as_bytes())
        .map_err(|e| write_error("stdout", e))?;
    if let Some(f) = report.limit_failures.first() {
        let kept: Vec<&str> = written.iter().map(OutFile::path).collect();
        let kept = if kept.is_empty() {
            String::new()
        } else {
            format!(" ({} not written)", kept.join(", "))
        };
        return Err(match f {
            LimitFailure::RmsDistance { value, limit } => CliError::limit(format!(
                "rms_distance {value:.4} exceeds --max-rms-distance {limit}{kept}"
            )),
            _ => CliError::limit(format!("a limit failed{kept}")),
        });
    }
    for f in written {
        f.commit()?;
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// The format `--out FILE` is saved in: `format` when given, else the one the
/// extension names (`.json`, `.xml` PLUS device set, `.tfm` ITK / 3D Slicer, `.txt` 4x4
/// matrix). Any other extension is refused (exit 2), before anything is computed or
/// written.
pub fn out_format(path: &str, format: Option<OutFormat>) -> CliResult<OutFormat> {
    if let Some(f) = format {
        return Ok(f);
    }
    OutFormat::from_extension(std::path::Path::new(path)).ok_or_else(|| {
        CliError::input(format!(
            "--out {path}: cannot tell the format from the extension; use .json, .xml (PLUS), .tfm (ITK / 3D Slicer) or .txt (4x4 matrix), or name it with --out-format {}",
            OutFormat::ALL
                .iter()
                .map(|f| f.name())
                .collect::<Vec<_>>()
                .join("|")
        ))
    })
}

/// Writes a calibration for `path` in the format of [`out_format`]: the JSON object, or
/// the report's TipToTool transform (`tip_transform`) for the other formats; it is put
/// in place by [`OutFile::commit`].
pub fn save(path: &str, format: Option<OutFormat>, report: &Report) -> CliResult<OutFile> {
    let format = out_format(path, format)?;
    let tip = [report.tip.x, report.tip.y, report.tip.z];
    let m = report
        .tip_transform
        .unwrap_or_else(|| export::tip_to_tool(tip));
    let text = export::render(
        format,
        &m,
        report.mean_distance,
        &plus_date_now(),
        report.units.as_deref(),
    )
    .unwrap_or_else(|| report.to_json() + "\n");
    let mut f = OutFile::create(path)?;
    std::io::Write::write_all(&mut f, text.as_bytes()).map_err(|e| write_error(path, e))?;
    Ok(f)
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
