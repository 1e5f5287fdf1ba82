//! Printing results: the human table and the JSON object (the engine's report).

use crate::error::{warning_text, write_error, CliError, CliResult};
use crate::outfile::OutFile;
use pivotcal_engine::{LimitFailure, MeanPoint, MultiPivotReport, Report};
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

pub use pivotcal_report::text::{covers_line, decimals, sig};

/// How a command gives the tracker's accuracy, for the line on what the ellipsoid
/// covers.
pub const ACCURACY_ADVICE: &str = "give --tracker-accuracy MM";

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
    match &r.multi_pivot {
        Some(mp) => pivots(&mut s, mp, &format!("{:?}", r.frame), &u),
        None => {
            let _ = writeln!(
                s,
                "{:<17}{}{u}",
                format!("pivot ({:?})", r.frame),
                vec3(&arr(&r.pivot), d)
            );
        }
    }
    ellipsoid(&mut s, r, &u);
    if let Some(line) = covers_line(r, ACCURACY_ADVICE) {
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
        distances(&mut s, mp, &u);
    }
    for w in &r.warnings {
        let _ = writeln!(s, "warning: {}", warning_text(w));
    }
    s
}

/// The tip's 95% ellipsoid: its semi-axes and their directions.
fn ellipsoid(s: &mut String, r: &Report, u: &str) {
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
}

/// Every pivot of a multi-pivot calibration: its coordinates in `frame`, the poses
/// used and the largest semi-axis of its 95% ellipsoid, one line each.
fn pivots(s: &mut String, mp: &MultiPivotReport, frame: &str, u: &str) {
    let coords: Vec<[f64; 3]> = mp.pivots.iter().map(arr).collect();
    let d = coordinate_decimals(&coords);
    let unit = match u.trim() {
        "" => String::new(),
        u => format!(", {u}"),
    };
    let _ = writeln!(
        s,
        "pivots ({frame} frame{unit}; 95% radius: largest semi-axis of the 95% ellipsoid)"
    );
    let _ = writeln!(
        s,
        "{:<17}{:>12} {:>12} {:>12} {:>6} {:>11}",
        "  pivot", "x", "y", "z", "poses", "95% radius"
    );
    for (k, p) in coords.iter().enumerate() {
        let radius = mp
            .pivot_covariances
            .get(k)
            .and_then(pivotcal_report::text::pivot_radius95)
            .map_or_else(|| "-".to_string(), sig);
        let _ = writeln!(
            s,
            "{:<17}{} {:>6} {:>11}",
            format!("  pivot {k}"),
            vec3(p, d),
            mp.pivot_poses.get(k).copied().unwrap_or(0),
            radius
        );
    }
}

/// Widest line of the distance matrices: a terminal's 80 columns.
const LINE: usize = 80;

/// The distances between the pivots: one line for two pivots, else a matrix (upper
/// triangle, rows and columns labelled by pivot) of the distances and one of their 95%
/// intervals. A matrix wider than [`LINE`] columns (about ten pivots and more) is
/// printed in blocks of columns, each within it.
fn distances(s: &mut String, mp: &MultiPivotReport, u: &str) {
    let n = mp.pivots.len();
    let ci: Vec<Option<f64>> = mp
        .pivot_distances
        .iter()
        .map(|p| p.distance_sd.map(|sd| 1.96 * sd))
        .collect();
    // Enough decimals for the narrowest interval's two digits, or seven significant.
    let narrowest = ci.iter().flatten().fold(f64::INFINITY, |m, &c| m.min(c));
    let widest = mp
        .pivot_distances
        .iter()
        .fold(0.0f64, |m, p| m.max(p.distance));
    let d = if narrowest.is_finite() {
        decimals(narrowest, 2).min(decimals(widest, 7))
    } else {
        decimals(widest, 7)
    };
    if n == 2 {
        if let Some(p) = mp.pivot_distances.first() {
            let sd = match p.distance_sd {
                Some(sd) => format!(" (95% interval ± {:.d$}{u})", 1.96 * sd),
                None => String::new(),
            };
            let _ = writeln!(
                s,
                "distance pivot 0 to pivot 1 {:>10.d$}{u}{sd}",
                p.distance
            );
        }
        return;
    }
    let at = |from: usize, to: usize| {
        mp.pivot_distances
            .iter()
            .position(|p| p.from == from && p.to == to)
    };
    let unit = match u.trim() {
        "" => String::new(),
        u => format!(" ({u})"),
    };
    let _ = writeln!(s, "distances between pivots{unit}, row to column:");
    matrix(s, n, &|from, to| {
        at(from, to).map(|i| format!("{:.d$}", mp.pivot_distances[i].distance))
    });
    if ci.iter().any(Option::is_some) {
        let _ = writeln!(s, "their 95% intervals (±{}):", u.trim_end());
        matrix(s, n, &|from, to| {
            at(from, to).and_then(|i| ci[i]).map(|c| format!("{c:.d$}"))
        });
    }
}

/// The upper triangle of an `n` by `n` matrix labelled by index, in blocks of columns
/// that fit in [`LINE`] columns.
fn matrix(s: &mut String, n: usize, cell: &dyn Fn(usize, usize) -> Option<String>) {
    let label = format!("  {}", n - 1).len() + 1;
    let width = (1..n)
        .flat_map(|to| (0..to).map(move |from| (from, to)))
        .filter_map(|(from, to)| cell(from, to).map(|c| c.len()))
        .chain([format!("{}", n - 1).len()])
        .max()
        .unwrap_or(1)
        + 2;
    let per_block = ((LINE - label) / width).max(1);
    let columns: Vec<usize> = (1..n).collect();
    for block in columns.chunks(per_block) {
        let mut head = " ".repeat(label);
        for to in block {
            let _ = write!(head, "{to:>width$}");
        }
        let _ = writeln!(s, "{}", head.trim_end());
        let last = *block.last().unwrap_or(&1);
        for from in 0..last {
            let mut line = format!("{:<label$}", format!("  {from}"));
            for &to in block {
                let c = if to > from { cell(from, to) } else { None };
                let _ = write!(line, "{:>width$}", c.unwrap_or_default());
            }
            let _ = writeln!(s, "{}", line.trim_end());
        }
    }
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
    let t = pivotcal_report::civil::UtcTime::now();
    format!(
        "{:02}{:02}{:02}_{:02}{:02}{:02}",
        t.month,
        t.day,
        t.year.rem_euclid(100),
        t.hour,
        t.minute,
        t.second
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
