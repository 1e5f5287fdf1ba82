//! `pivotcal send`: a calibration file handed to 3D Slicer or a PLUS Server as one
//! OpenIGTLink TRANSFORM, and the same for `calibrate --live ... --send` when the
//! calibration finishes.
//!
//! The matrix sent is TipToTool (PLUS's `StylusTipToStylus`): identity rotation, the tip
//! as translation, the matrix the `.xml`, `.tfm` and `.txt` outputs hold. It is read
//! from any file `calibrate --out` writes; the file is read and checked before anything
//! is sent.

use crate::error::{CliError, CliResult};
use pivotcal_engine::Report;
use pivotcal_io::calfile::CalibrationFile;
use pivotcal_io::export::tip_to_tool;
use pivotcal_live::igtl::{
    send_transform, Destination, IgtlClient, SendError, DEFAULT_TRANSFORM_NAME,
};
use pivotcal_live::SourceSpec;
use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

/// Arguments of `pivotcal send`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  pivotcal send cal.json igtl://localhost\n      3D Slicer (OpenIGTLinkIF connector in server mode, port 18944) creates or updates the linear transform StylusTipToStylus\n  pivotcal send StylusTipToStylus.xml igtl://plus-host:18944/StylusTipToStylus\n  pivotcal send cal.tfm igtl://localhost/PointerTipToPointer\n\nThe matrix is TipToTool: identity rotation, the tip (tool frame) as translation. The calibration file is any that `pivotcal calibrate --out` writes: .json, .xml (PLUS), .tfm (ITK / Slicer), .txt (4x4).\n\nExit codes: 0 sent, 2 the file cannot be read or the server cannot be reached (nothing sent)."
)]
pub struct Args {
    /// The calibration written by `pivotcal calibrate --out` (.json, .xml, .tfm, .txt).
    pub calibration: String,
    /// The OpenIGTLink server: igtl://HOST[:PORT][/NAME] (port 18944, NAME
    /// StylusTipToStylus by default).
    pub destination: String,
    /// Seconds to wait for the server to accept the connection.
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    pub connect_timeout: f64,
}

/// Runs the subcommand.
pub fn run(args: Args) -> CliResult<ExitCode> {
    let timeout = timeout(args.connect_timeout)?;
    let destination =
        Destination::parse(&args.destination, DEFAULT_TRANSFORM_NAME).map_err(send_error)?;
    let matrix = read_tip_to_tool(&args.calibration)?;
    send(&destination, &matrix, timeout)?;
    Ok(ExitCode::SUCCESS)
}

/// Where `calibrate --live SOURCE --send VALUE` sends: VALUE is a transform name on the
/// live OpenIGTLink source's server, or a whole `igtl://HOST[:PORT]/NAME`.
pub fn destination(live: Option<&str>, value: &str) -> CliResult<Destination> {
    if value.contains("://") {
        return Destination::parse(value, DEFAULT_TRANSFORM_NAME).map_err(send_error);
    }
    let spec: Option<SourceSpec> = live.and_then(|l| l.parse().ok());
    match spec.as_ref().and_then(|s| s.source::<IgtlClient>()) {
        Some(source) => Destination::on_server_of(source, value).map_err(send_error),
        None => Err(CliError::input(format!(
            "--send {value}: a name is sent to the server of an igtl:// live source; with another source give --send igtl://HOST[:PORT]/NAME"
        ))),
    }
}

/// The call at the end of `calibrate --live ... --send`: sends the report's TipToTool
/// unless the result failed a limit.
pub fn after_calibration(live: Option<&str>, value: &str, report: &Report) -> CliResult<()> {
    let destination = destination(live, value)?;
    if !report.limit_failures.is_empty() {
        eprintln!("pivotcal: the calibration fails a limit: not sent to {destination}");
        return Ok(());
    }
    let tip = [report.tip.x, report.tip.y, report.tip.z];
    send(&destination, &tip_to_tool(tip), Duration::from_secs(5))
}

fn send(destination: &Destination, matrix: &[[f64; 4]; 4], timeout: Duration) -> CliResult<()> {
    send_transform(destination, matrix, timeout).map_err(send_error)?;
    let t = [matrix[0][3], matrix[1][3], matrix[2][3]];
    eprintln!(
        "pivotcal: sent TRANSFORM {} (tip {} {} {}) to {destination}",
        destination.device(),
        t[0],
        t[1],
        t[2]
    );
    Ok(())
}

fn send_error(e: SendError) -> CliError {
    CliError::input(match e {
        SendError::Connect(_) => format!("{e} (nothing sent; is the server running and listening, e.g. Slicer's OpenIGTLinkIF connector in server mode?)"),
        _ => e.to_string(),
    })
}

fn timeout(seconds: f64) -> CliResult<Duration> {
    if seconds.is_finite() && seconds > 0.0 && seconds <= 3600.0 {
        Ok(Duration::from_secs_f64(seconds))
    } else {
        Err(CliError::input(format!(
            "--connect-timeout {seconds}: must be a positive number of seconds (at most 3600)"
        )))
    }
}

/// TipToTool from a calibration file, by extension (`.xml`, `.tfm`, `.txt`; anything
/// else is read as the JSON object).
fn read_tip_to_tool(path: &str) -> CliResult<[[f64; 4]; 4]> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::input(format!("{path}: cannot read calibration: {e}")))?;
    let bad = |what: String| CliError::input(format!("{path}: {what}"));
    let ext = Path::new(path)
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let m = match ext.as_deref() {
        Some("xml") => {
            let start = text.find("Matrix=\"").ok_or_else(|| {
                bad("no Matrix=\"...\" attribute (not a PLUS transform element)".into())
            })? + "Matrix=\"".len();
            let len = text[start..]
                .find('"')
                .ok_or_else(|| bad("the Matrix attribute is not closed".into()))?;
            homogeneous(&numbers(&text[start..start + len]).map_err(bad)?).map_err(bad)?
        }
        Some("tfm") => from_itk(&text).map_err(bad)?,
        Some("txt") => homogeneous(&numbers(&text).map_err(bad)?).map_err(bad)?,
        _ => {
            let cal = CalibrationFile::from_json(&text).map_err(bad)?;
            tip_to_tool(cal.tip)
        }
    };
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err(bad("the transform holds a number that is not finite".into()));
    }
    rigid(&m).map_err(bad)?;
    Ok(m)
}

/// The numbers of a text, in order.
fn numbers(text: &str) -> Result<Vec<f64>, String> {
    text.split(|c: char| c.is_whitespace() || c == ',')
        .filter(|w| !w.is_empty())
        .map(|w| {
            w.parse::<f64>()
                .map_err(|_| format!("{w:?} is not a number (expected a 4x4 matrix)"))
        })
        .collect()
}

/// A 4x4 matrix from 16 row-major numbers with the bottom row `0 0 0 1`.
fn homogeneous(v: &[f64]) -> Result<[[f64; 4]; 4], String> {
    if v.len() != 16 {
        return Err(format!(
            "expected the 16 numbers of a 4x4 matrix, found {}",
            v.len()
        ));
    }
    let m: [[f64; 4]; 4] = std::array::from_fn(|r| std::array::from_fn(|c| v[4 * r + c]));
    let bottom = m[3];
    if bottom[..3].iter().any(|x| x.abs() > 1e-9) || (bottom[3] - 1.0).abs() > 1e-9 {
        return Err(format!(
            "the bottom row of the 4x4 matrix is {bottom:?}, not [0, 0, 0, 1]"
        ));
    }
    Ok(m)
}

/// TipToTool from an ITK transform file as `calibrate --out X.tfm` writes it: the
/// from-parent transform in LPS, `F = L * inverse(TipToTool) * L`, `L = diag(-1,-1,1)`.
fn from_itk(text: &str) -> Result<[[f64; 4]; 4], String> {
    let field = |name: &str| {
        text.lines()
            .find_map(|l| l.trim().strip_prefix(name))
            .map(|rest| numbers(rest.trim_start_matches(':')))
            .unwrap_or_else(|| Err(format!("no {name} line (not an ITK transform file)")))
    };
    let p = field("Parameters")?;
    if p.len() != 12 {
        return Err(format!(
            "expected 12 Parameters of a 3D affine transform, found {}",
            p.len()
        ));
    }
    let c = match field("FixedParameters") {
        Ok(c) if c.len() == 3 => c,
        Ok(c) => return Err(format!("expected 3 FixedParameters, found {}", c.len())),
        Err(_) => vec![0.0; 3],
    };
    // ITK: y = A (x - c) + t + c, so the offset is t + c - A c.
    let a = |r: usize, k: usize| p[3 * r + k];
    let offset: [f64; 3] =
        std::array::from_fn(|r| p[9 + r] + c[r] - (0..3).map(|k| a(r, k) * c[k]).sum::<f64>());
    // M = L F L in RAS, then TipToTool = inverse(M) = [A'^T | -A'^T o'].
    let l = [-1.0, -1.0, 1.0];
    let ar: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|k| l[r] * a(r, k) * l[k]));
    let or: [f64; 3] = std::array::from_fn(|r| l[r] * offset[r]);
    let mut m = [[0.0; 4]; 4];
    for r in 0..3 {
        for k in 0..3 {
            m[r][k] = ar[k][r] + 0.0;
        }
        // `+ 0.0` writes -0 as 0.
        m[r][3] = 0.0 - (0..3).map(|k| ar[k][r] * or[k]).sum::<f64>() + 0.0;
    }
    m[3][3] = 1.0;
    Ok(m)
}

/// Refuses a matrix whose rotation part is not a rotation (a scaled or sheared
/// transform is no tip calibration).
fn rigid(m: &[[f64; 4]; 4]) -> Result<(), String> {
    let mut worst: f64 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| m[k][i] * m[k][j]).sum();
            worst = worst.max((dot - f64::from(u8::from(i == j))).abs());
        }
    }
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    if worst > 1e-4 || det <= 0.0 {
        return Err(format!(
            "the rotation part is not a rotation (max |R^T R - I| = {worst:.2e}, det {det:.4})"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use pivotcal_io::export::{itk_tfm, matrix_txt, plus_xml};

    #[test]
    fn every_written_format_reads_back_to_the_tip() {
        let tip = [12.5, -3.25, 160.125];
        let dir = tempfile::tempdir().unwrap();
        for (name, text) in [
            ("a.xml", plus_xml(&tip_to_tool(tip), 0.3, "now", None)),
            ("a.tfm", itk_tfm(&tip_to_tool(tip), 0.3, "now", None)),
            ("a.txt", matrix_txt(&tip_to_tool(tip), 0.3, "now", None)),
        ] {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            let m = read_tip_to_tool(p.to_str().unwrap()).unwrap();
            assert_eq!(m, tip_to_tool(tip), "{name}");
        }
    }

    #[test]
    fn an_itk_rotation_and_centre_are_undone() {
        // F = L * inverse(T) * L for T = [Rz(90) | (1, 2, 3)], written with a centre.
        // inverse(T) = [Rz(-90) | Rz(-90) * -(1, 2, 3)] = [Rz(-90) | (-2, 1, -3)];
        // conjugated by L: rotation Rz(-90) (L commutes with Rz), offset (2, -1, -3).
        let c = [5.0, -4.0, 2.0];
        let a = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        let o = [2.0, -1.0, -3.0];
        let t: Vec<f64> = (0..3)
            .map(|r| o[r] - c[r] + (0..3).map(|k| a[r][k] * c[k]).sum::<f64>())
            .collect();
        let text = format!(
            "#Insight Transform File V1.0\nTransform: AffineTransform_double_3_3\nParameters: 0 1 0 -1 0 0 0 0 1 {} {} {}\nFixedParameters: 5 -4 2\n",
            t[0], t[1], t[2]
        );
        let m = from_itk(&text).unwrap();
        let want = [
            [0.0, -1.0, 0.0, 1.0],
            [1.0, 0.0, 0.0, 2.0],
            [0.0, 0.0, 1.0, 3.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        for r in 0..4 {
            for k in 0..4 {
                assert!((m[r][k] - want[r][k]).abs() < 1e-12, "{m:?}");
            }
        }
    }
}
