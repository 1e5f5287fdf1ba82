//! A calibration handed back in the formats of the tools that use it.
//!
//! All three describe the same rigid transform, **TipToTool** (PLUS calls it
//! `StylusTipToStylus`): it maps tip-frame coordinates into the tool frame,
//! `p_tool = R * p_tip + tip`. Its translation is the calibrated tip; its rotation is the
//! identity (PLUS documents that the StylusTip frame "can be chosen to have the same
//! orientation as the Stylus coordinate system", and scikit-surgery and NifTK use only
//! the offset).
//!
//! - [`plus_xml`]: a PLUS device-set `<Transform From="StylusTip" To="Stylus" .../>`
//!   element with `Matrix`, `Error` (the `mean_distance`, which is what PLUS's pivot
//!   calibration reports as its error) and `Date`, to paste into `<CoordinateDefinitions>`.
//! - [`itk_tfm`]: an ITK transform file (`#Insight Transform File V1.0`) that 3D Slicer
//!   loads as a linear transform node whose *to-parent* transform is TipToTool.
//!   ITK, and Slicer's `.tfm` files, store the *resampling* (from-parent) transform in
//!   **LPS** coordinates, while Slicer's transform nodes and tracker data (via PLUS /
//!   OpenIGTLink) are RAS. So the file holds `F = L * inverse(TipToTool) * L` with
//!   `L = diag(-1, -1, 1)`: for an identity rotation its translation is
//!   `(tip_x, tip_y, -tip_z)`. Slicer inverts and converts back on loading, giving a node
//!   whose to-parent matrix has translation `tip`.
//! - [`matrix_txt`]: the 4x4 TipToTool matrix, 4 rows of 4 numbers, as NifTK and
//!   scikit-surgery read with `numpy.loadtxt`.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

/// Output formats for `calibrate --out`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutFormat {
    /// The calibration JSON object of [`crate::calfile`] (written by the CLI).
    Json,
    /// PLUS device-set XML `Transform` element.
    PlusXml,
    /// ITK / 3D Slicer transform file.
    ItkTfm,
    /// Plain 4x4 matrix text.
    MatrixTxt,
}

impl OutFormat {
    /// Every output format.
    pub const ALL: [OutFormat; 4] = [
        OutFormat::Json,
        OutFormat::PlusXml,
        OutFormat::ItkTfm,
        OutFormat::MatrixTxt,
    ];

    /// The `--out-format` name.
    pub fn name(self) -> &'static str {
        match self {
            OutFormat::Json => "json",
            OutFormat::PlusXml => "plus-xml",
            OutFormat::ItkTfm => "tfm",
            OutFormat::MatrixTxt => "txt",
        }
    }

    /// The format for a file name's extension (`.json`, `.xml`, `.tfm`, `.txt`), if known.
    pub fn from_extension(path: &Path) -> Option<OutFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "json" => Some(OutFormat::Json),
            "xml" => Some(OutFormat::PlusXml),
            "tfm" => Some(OutFormat::ItkTfm),
            "txt" | "4x4" => Some(OutFormat::MatrixTxt),
            _ => None,
        }
    }
}

impl fmt::Display for OutFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for OutFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim().to_ascii_lowercase();
        OutFormat::ALL
            .iter()
            .copied()
            .find(|f| f.name() == s)
            .or(match s.as_str() {
                "xml" | "plus" => Some(OutFormat::PlusXml),
                "itk" | "slicer" => Some(OutFormat::ItkTfm),
                "matrix" => Some(OutFormat::MatrixTxt),
                _ => None,
            })
            .ok_or_else(|| {
                format!(
                    "unknown output format \"{s}\"; expected one of: {}",
                    OutFormat::ALL
                        .iter()
                        .map(|f| f.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })
    }
}

/// Shortest text that reads back as the same `f64` (and `0` rather than `-0`).
fn num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x}")
    }
}

/// The TipToTool matrix, row-major.
pub fn tip_to_tool(tip: [f64; 3]) -> [[f64; 4]; 4] {
    [
        [1.0, 0.0, 0.0, tip[0]],
        [0.0, 1.0, 0.0, tip[1]],
        [0.0, 0.0, 1.0, tip[2]],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// PLUS device-set fragment: `<Transform From="StylusTip" To="Stylus" Matrix="..."
/// Error="mean_distance" Date="date" />`. `date` is written as given (PLUS itself uses
/// `%m%d%y_%H%M%S`).
pub fn plus_xml(tip: [f64; 3], mean_distance: f64, date: &str) -> String {
    let m = tip_to_tool(tip);
    let rows: Vec<String> = m
        .iter()
        .map(|r| {
            format!(
                "      {}",
                r.iter().map(|&v| num(v)).collect::<Vec<_>>().join(" ")
            )
        })
        .collect();
    format!(
        "<!-- Pivot calibration by pivotcal. Paste into <CoordinateDefinitions> of the PLUS device set.\n     \
         Error is the mean tip-to-pivot distance (mean_distance), as PLUS reports it. -->\n\
         <Transform From=\"StylusTip\" To=\"Stylus\"\n  Matrix=\"\n{}\"\n  Error=\"{}\" Date=\"{}\" />\n",
        rows.join("\n"),
        num(mean_distance),
        xml_escape(date)
    )
}

/// ITK transform file for 3D Slicer: the from-parent transform in LPS (see the module
/// documentation), so that Slicer shows a node whose to-parent transform is TipToTool.
pub fn itk_tfm(tip: [f64; 3], mean_distance: f64, date: &str) -> String {
    // F = L * inverse(TipToTool) * L, L = diag(-1,-1,1). inverse(TipToTool) is [I | -tip];
    // conjugating by L keeps I and maps -tip to (tip_x, tip_y, -tip_z).
    let t = [tip[0], tip[1], -tip[2]];
    let date = date.replace(['\n', '\r'], " ");
    format!(
        "#Insight Transform File V1.0\n\
         # pivotcal pivot calibration: TipToTool (StylusTipToStylus), tip = [{}, {}, {}] (tool frame, RAS)\n\
         # stored as ITK expects: from-parent, LPS. mean_distance = {}. date: {}\n\
         #Transform 0\n\
         Transform: AffineTransform_double_3_3\n\
         Parameters: 1 0 0 0 1 0 0 0 1 {} {} {}\n\
         FixedParameters: 0 0 0\n",
        num(tip[0]),
        num(tip[1]),
        num(tip[2]),
        num(mean_distance),
        date,
        num(t[0]),
        num(t[1]),
        num(t[2])
    )
}

/// The 4x4 TipToTool matrix as four lines of four numbers, nothing else (NifTK's
/// reader takes exactly 16 numbers, so `mean_distance` and `date` have no place in it;
/// they are accepted so that every writer takes the same arguments).
pub fn matrix_txt(tip: [f64; 3], _mean_distance: f64, _date: &str) -> String {
    tip_to_tool(tip)
        .iter()
        .map(|r| r.iter().map(|&v| num(v)).collect::<Vec<_>>().join(" ") + "\n")
        .collect()
}

/// The text of `format` for a tip, or `None` for [`OutFormat::Json`] (written by the CLI).
pub fn render(format: OutFormat, tip: [f64; 3], mean_distance: f64, date: &str) -> Option<String> {
    match format {
        OutFormat::Json => None,
        OutFormat::PlusXml => Some(plus_xml(tip, mean_distance, date)),
        OutFormat::ItkTfm => Some(itk_tfm(tip, mean_distance, date)),
        OutFormat::MatrixTxt => Some(matrix_txt(tip, mean_distance, date)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIP: [f64; 3] = [1.25, -3.5, -160.125];

    #[test]
    fn names_and_extensions() {
        for f in OutFormat::ALL {
            assert_eq!(f.name().parse::<OutFormat>().unwrap(), f);
        }
        for (path, want) in [
            ("cal.TFM", Some(OutFormat::ItkTfm)),
            ("a/b/cal.xml", Some(OutFormat::PlusXml)),
            ("cal.txt", Some(OutFormat::MatrixTxt)),
            ("cal.json", Some(OutFormat::Json)),
            ("cal", None),
        ] {
            assert_eq!(OutFormat::from_extension(Path::new(path)), want, "{path}");
        }
        assert!("pdf".parse::<OutFormat>().unwrap_err().contains("plus-xml"));
    }

    #[test]
    fn matrix_txt_reads_back_as_the_tip_offset() {
        let text = matrix_txt(TIP, 0.3, "x");
        let v: Vec<f64> = text
            .split_whitespace()
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(
            v,
            vec![
                1.0, 0.0, 0.0, 1.25, 0.0, 1.0, 0.0, -3.5, 0.0, 0.0, 1.0, -160.125, 0.0, 0.0, 0.0,
                1.0
            ]
        );
        assert_eq!(text.lines().count(), 4);
    }

    #[test]
    fn plus_xml_has_matrix_error_and_date() {
        let x = plus_xml(TIP, 0.4567, "121326_153000");
        assert!(
            x.contains("<Transform From=\"StylusTip\" To=\"Stylus\""),
            "{x}"
        );
        assert!(x.contains("Error=\"0.4567\""), "{x}");
        assert!(x.contains("Date=\"121326_153000\""), "{x}");
        let start = x.find("Matrix=\"").unwrap() + 8;
        let end = start + x[start..].find('"').unwrap();
        let v: Vec<f64> = x[start..end]
            .split_whitespace()
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(v[3], 1.25);
        assert_eq!(v[7], -3.5);
        assert_eq!(v[11], -160.125);
        assert_eq!(v[15], 1.0);
        assert!(plus_xml(TIP, 0.1, "a\"<b").contains("Date=\"a&quot;&lt;b\""));
    }

    /// The .tfm parameters by hand: from-parent (inverse: translation -tip), then RAS->LPS
    /// (negate x and y of the translation): (1.25, -3.5, 160.125).
    #[test]
    fn tfm_holds_the_lps_from_parent_transform() {
        let t = itk_tfm(TIP, 0.2, "2026-12-13");
        assert!(t.starts_with("#Insight Transform File V1.0\n"));
        let params = t
            .lines()
            .find_map(|l| l.strip_prefix("Parameters: "))
            .unwrap();
        let v: Vec<f64> = params
            .split_whitespace()
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(
            v,
            vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.25, -3.5, 160.125]
        );
        assert!(t.contains("Transform: AffineTransform_double_3_3\n"));
        assert!(t.contains("FixedParameters: 0 0 0\n"));
    }

    /// A real peer reads the .tfm: SimpleITK (the ITK reader Slicer uses). The file's
    /// transform must map the tip (tool frame, in LPS) to the tip frame's origin, and its
    /// inverse (Slicer's to-parent) the origin back to the tip. Skipped with a notice when
    /// SimpleITK is not installed (`pip install SimpleITK`; CI installs it).
    #[test]
    fn simpleitk_reads_the_tfm() {
        let probe = std::process::Command::new("python3")
            .args(["-c", "import SimpleITK"])
            .output();
        if !probe.map(|o| o.status.success()).unwrap_or(false) {
            eprintln!("NOTICE: SimpleITK not importable by python3; skipping the .tfm peer test (pip install SimpleITK)");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("TipToTool.tfm");
        std::fs::write(&path, itk_tfm(TIP, 0.2, "2026-12-13")).unwrap();
        let script = r#"
import sys, SimpleITK as sitk
t = sitk.ReadTransform(sys.argv[1])
tip = [float(v) for v in sys.argv[2:5]]
lps = (-tip[0], -tip[1], tip[2])
a = t.TransformPoint(lps)
b = t.GetInverse().TransformPoint((0.0, 0.0, 0.0))
print(t.GetName(), *a, *b)
"#;
        let out = std::process::Command::new("python3")
            .arg("-c")
            .arg(script)
            .arg(&path)
            .args(TIP.iter().map(|v| v.to_string()))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8(out.stdout).unwrap();
        let parts: Vec<&str> = text.split_whitespace().collect();
        assert_eq!(parts[0], "AffineTransform", "{text}");
        let v: Vec<f64> = parts[1..].iter().map(|s| s.parse().unwrap()).collect();
        for x in &v[..3] {
            assert!(
                x.abs() < 1e-9,
                "tip does not map to the tip-frame origin: {text}"
            );
        }
        let want = [-TIP[0], -TIP[1], TIP[2]];
        for k in 0..3 {
            assert!(
                (v[3 + k] - want[k]).abs() < 1e-9,
                "origin does not map back to the tip (LPS): {text}"
            );
        }
    }
}
