//! A calibration handed back in the formats of the tools that use it, and read back.
//!
//! All four outputs (these three and the JSON object's `tip_transform`) hold the same
//! rigid transform, **TipToTool** (PLUS calls it `StylusTipToStylus`): it maps
//! tip-frame coordinates into the tool frame, `p_tool = R * p_tip + tip`. Its
//! translation is the calibrated tip. Its rotation gives the tip frame's axes in tool
//! coordinates, by one of two conventions ([`TipAxes`]): the identity (the default: PLUS
//! documents that the StylusTip frame "can be chosen to have the same orientation as
//! the Stylus coordinate system", and scikit-surgery and NifTK use only the offset), or
//! Z along the shaft.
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
//!   whose to-parent matrix is TipToTool.
//! - [`matrix_txt`]: the 4x4 TipToTool matrix, 4 rows of 4 numbers, as NifTK and
//!   scikit-surgery read with `numpy.loadtxt`.
//!
//! [`read_plus_xml`], [`read_itk_tfm`] and [`read_matrix_txt`] read each back to the
//! TipToTool matrix (the `.xml` and `.tfm` writers also note the length unit, where it
//! is known, in a comment that their readers pick up).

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

/// The rotation of the tip frame in TipToTool: which way its axes point in the tool
/// frame. The translation is the tip either way.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TipAxes {
    /// The tool's own axes (rotation = identity): what PLUS's examples, scikit-surgery
    /// and NifTK use.
    #[default]
    Identity,
    /// Z along the shaft, pointing from the tool towards the tip (the measured shaft
    /// when one is known, else the direction of the tip from the tool origin); X and Y
    /// across it.
    Shaft,
}

impl TipAxes {
    /// Both conventions.
    pub const ALL: [TipAxes; 2] = [TipAxes::Identity, TipAxes::Shaft];

    /// The name in results and options (`identity`, `shaft`).
    pub fn name(self) -> &'static str {
        match self {
            TipAxes::Identity => "identity",
            TipAxes::Shaft => "shaft",
        }
    }
}

impl fmt::Display for TipAxes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TipAxes {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim().to_ascii_lowercase();
        TipAxes::ALL
            .iter()
            .copied()
            .find(|a| a.name() == s)
            .ok_or_else(|| format!("unknown tip axes \"{s}\"; expected identity or shaft"))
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

/// The TipToTool matrix with an identity rotation, row-major.
pub fn tip_to_tool(tip: [f64; 3]) -> [[f64; 4]; 4] {
    [
        [1.0, 0.0, 0.0, tip[0]],
        [0.0, 1.0, 0.0, tip[1]],
        [0.0, 0.0, 1.0, tip[2]],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

/// The tip (translation) of a TipToTool matrix.
pub fn tip_of(m: &[[f64; 4]; 4]) -> [f64; 3] {
    [m[0][3], m[1][3], m[2][3]]
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// How the writers note the unit, and the readers find it again.
const UNITS_NOTE: &str = "pivotcal units: ";

fn units_note(units: Option<&str>) -> String {
    match units {
        Some(u) => format!("{UNITS_NOTE}{}", u.replace(['\n', '\r', '-', '>'], " ")),
        None => "units: not stated by the input".to_string(),
    }
}

/// The unit a writer noted in `text`, if any.
fn noted_units(text: &str) -> Option<String> {
    let at = text.find(UNITS_NOTE)? + UNITS_NOTE.len();
    let unit: String = text[at..]
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect();
    (!unit.is_empty()).then_some(unit)
}

/// PLUS device-set fragment: `<Transform From="StylusTip" To="Stylus" Matrix="..."
/// Error="mean_distance" Date="date" />` holding TipToTool `m`. `date` is written as
/// given (PLUS itself uses `%m%d%y_%H%M%S`).
pub fn plus_xml(m: &[[f64; 4]; 4], mean_distance: f64, date: &str, units: Option<&str>) -> String {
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
        "<!-- Pivot calibration by pivotcal: TipToTool (StylusTipToStylus). Paste into <CoordinateDefinitions> of the PLUS device set.\n     \
         Error is the mean tip-to-pivot distance (mean_distance), as PLUS reports it. {} -->\n\
         <Transform From=\"StylusTip\" To=\"Stylus\"\n  Matrix=\"\n{}\"\n  Error=\"{}\" Date=\"{}\" />\n",
        units_note(units),
        rows.join("\n"),
        num(mean_distance),
        xml_escape(date)
    )
}

type M3 = [[f64; 3]; 3];

fn rotation_of(m: &[[f64; 4]; 4]) -> M3 {
    std::array::from_fn(|r| std::array::from_fn(|c| m[r][c]))
}

fn transpose(a: &M3) -> M3 {
    std::array::from_fn(|r| std::array::from_fn(|c| a[c][r]))
}

fn mul_v(a: &M3, v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|r| a[r][0] * v[0] + a[r][1] * v[1] + a[r][2] * v[2])
}

/// `L * a * L` with `L = diag(-1, -1, 1)`: RAS to LPS and back.
fn lps(a: &M3) -> M3 {
    let s = [-1.0, -1.0, 1.0];
    std::array::from_fn(|r| std::array::from_fn(|c| s[r] * a[r][c] * s[c]))
}

fn lps_v(v: [f64; 3]) -> [f64; 3] {
    [-v[0], -v[1], v[2]]
}

/// ITK transform file for 3D Slicer: the from-parent transform in LPS (see the module
/// documentation), so that Slicer shows a node whose to-parent transform is TipToTool
/// `m` (a rigid transform).
pub fn itk_tfm(m: &[[f64; 4]; 4], mean_distance: f64, date: &str, units: Option<&str>) -> String {
    // F = L * inverse(M) * L: inverse(M) = [R^T | -R^T tip], and conjugating by L maps a
    // rotation Q to L Q L and a translation v to L v.
    let tip = tip_of(m);
    let rt = transpose(&rotation_of(m));
    let a = lps(&rt);
    let back = mul_v(&rt, tip);
    let t = lps_v([-back[0], -back[1], -back[2]]);
    let date = date.replace(['\n', '\r'], " ");
    let params: Vec<String> = a
        .iter()
        .flatten()
        .chain(t.iter())
        .map(|&v| num(v))
        .collect();
    format!(
        "#Insight Transform File V1.0\n\
         # pivotcal pivot calibration: TipToTool (StylusTipToStylus), tip = [{}, {}, {}] (tool frame, RAS)\n\
         # stored as ITK expects: from-parent, LPS. mean_distance = {}. {}. date: {}\n\
         #Transform 0\n\
         Transform: AffineTransform_double_3_3\n\
         Parameters: {}\n\
         FixedParameters: 0 0 0\n",
        num(tip[0]),
        num(tip[1]),
        num(tip[2]),
        num(mean_distance),
        units_note(units),
        date,
        params.join(" ")
    )
}

/// The 4x4 TipToTool matrix `m` as four lines of four numbers, nothing else (NifTK's
/// reader takes exactly 16 numbers, so `mean_distance`, `date` and `units` have no
/// place in it; they are accepted so that every writer takes the same arguments).
pub fn matrix_txt(
    m: &[[f64; 4]; 4],
    _mean_distance: f64,
    _date: &str,
    _units: Option<&str>,
) -> String {
    m.iter()
        .map(|r| r.iter().map(|&v| num(v)).collect::<Vec<_>>().join(" ") + "\n")
        .collect()
}

/// The text of `format` for TipToTool `m`, or `None` for [`OutFormat::Json`] (the
/// engine's report is the JSON).
pub fn render(
    format: OutFormat,
    m: &[[f64; 4]; 4],
    mean_distance: f64,
    date: &str,
    units: Option<&str>,
) -> Option<String> {
    match format {
        OutFormat::Json => None,
        OutFormat::PlusXml => Some(plus_xml(m, mean_distance, date, units)),
        OutFormat::ItkTfm => Some(itk_tfm(m, mean_distance, date, units)),
        OutFormat::MatrixTxt => Some(matrix_txt(m, mean_distance, date, units)),
    }
}

/// A TipToTool transform read back from a file, with what the file says beside it.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadBack {
    /// TipToTool, row-major.
    pub matrix: [[f64; 4]; 4],
    /// The length unit, where the file notes it.
    pub units: Option<String>,
    /// The mean tip-to-pivot distance, where the file gives it (PLUS's `Error`).
    pub mean_distance: Option<f64>,
}

/// Checks that `m` is a rigid transform (rotation within `1e-4`, last row `0 0 0 1`)
/// with finite numbers.
fn check_rigid(m: &[[f64; 4]; 4]) -> Result<(), String> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err("the matrix holds a number that is not finite".into());
    }
    if m[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(format!(
            "the last row is {:?}, not 0 0 0 1: not a homogeneous transform",
            m[3]
        ));
    }
    let r = rotation_of(m);
    // Columns orthonormal: R^T R = I.
    let column = |j: usize| [r[0][j], r[1][j], r[2][j]];
    let orthonormal = (0..3).all(|i| {
        (0..3).all(|j| {
            let (a, b) = (column(i), column(j));
            let dot: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            (dot - f64::from(u8::from(i == j))).abs() <= 1e-4
        })
    });
    if !orthonormal {
        return Err("the rotation part is not a rotation (not orthonormal)".into());
    }
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    if det < 0.0 {
        return Err("the rotation part is a reflection (determinant -1)".into());
    }
    Ok(())
}

fn numbers(text: &str) -> Result<Vec<f64>, String> {
    text.split_whitespace()
        .map(|w| {
            w.parse::<f64>()
                .map_err(|_| format!("{w:?} is not a number"))
        })
        .collect()
}

fn matrix16(v: &[f64]) -> Result<[[f64; 4]; 4], String> {
    if v.len() != 16 {
        return Err(format!("{} number(s), not the 16 of a 4x4 matrix", v.len()));
    }
    let m = std::array::from_fn(|r| std::array::from_fn(|c| v[4 * r + c]));
    check_rigid(&m)?;
    Ok(m)
}

/// Reads the 4x4 TipToTool matrix of [`matrix_txt`] (16 numbers, `#` comments allowed).
pub fn read_matrix_txt(text: &str) -> Result<ReadBack, String> {
    let body: String = text
        .lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join(" ");
    let v = numbers(&body.replace(',', " "))?;
    Ok(ReadBack {
        matrix: matrix16(&v)?,
        units: None,
        mean_distance: None,
    })
}

/// The attributes of an XML start tag's text (`From="A" To='B'`).
fn attributes(tag: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = tag;
    while let Some(eq) = rest.find('=') {
        let name = rest[..eq]
            .split_whitespace()
            .last()
            .unwrap_or("")
            .to_string();
        let after = rest[eq + 1..].trim_start();
        let Some(quote) = after.chars().next().filter(|c| *c == '"' || *c == '\'') else {
            break;
        };
        let Some(close) = after[1..].find(quote) else {
            break;
        };
        let value = after[1..1 + close]
            .replace("&quot;", "\"")
            .replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&apos;", "'")
            .replace("&amp;", "&");
        out.push((name, value));
        rest = &after[close + 2..];
    }
    out
}

/// Reads the TipToTool transform of a PLUS device set (or the fragment [`plus_xml`]
/// writes): the one `<Transform>` element, or among several the one from a `...Tip`
/// frame to the same name without `Tip` (`StylusTip` to `Stylus`).
pub fn read_plus_xml(text: &str) -> Result<ReadBack, String> {
    let units = noted_units(text);
    // Comments may hold anything, including text that looks like elements.
    let mut clean = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(start) = rest.find("<!--") {
        clean.push_str(&rest[..start]);
        match rest[start..].find("-->") {
            Some(end) => rest = &rest[start + end + 3..],
            None => return Err("an XML comment is not closed (-->)".into()),
        }
    }
    clean.push_str(rest);
    let mut found = Vec::new();
    let mut rest = clean.as_str();
    while let Some(start) = rest.find("<Transform") {
        let tail = &rest[start + "<Transform".len()..];
        let end = tail.find('>').ok_or("a <Transform element is not closed")?;
        if tail.starts_with(|c: char| c.is_whitespace() || c == '/' || c == '>') {
            found.push(attributes(&tail[..end]));
        }
        rest = &tail[end..];
    }
    let get = |a: &[(String, String)], k: &str| {
        a.iter()
            .find(|(n, _)| n == k)
            .map(|(_, v)| v.clone())
            .unwrap_or_default()
    };
    let chosen = match found.len() {
        0 => return Err("no <Transform> element".into()),
        1 => &found[0],
        _ => {
            let tips: Vec<&Vec<(String, String)>> = found
                .iter()
                .filter(|a| {
                    let (from, to) = (get(a, "From"), get(a, "To"));
                    from.strip_suffix("Tip").is_some_and(|f| f == to)
                })
                .collect();
            match tips[..] {
                [one] => one,
                _ => {
                    let names: Vec<String> = found
                        .iter()
                        .map(|a| format!("{} to {}", get(a, "From"), get(a, "To")))
                        .collect();
                    return Err(format!(
                        "{} <Transform> elements ({}) and not exactly one from a ...Tip frame to its tool",
                        found.len(),
                        names.join(", ")
                    ));
                }
            }
        }
    };
    let matrix = get(chosen, "Matrix");
    if matrix.is_empty() {
        return Err("the <Transform> element has no Matrix".into());
    }
    let m = matrix16(&numbers(&matrix)?)?;
    let error = get(chosen, "Error");
    Ok(ReadBack {
        matrix: m,
        units,
        mean_distance: error.trim().parse().ok(),
    })
}

/// Reads the TipToTool transform of an ITK transform file (what [`itk_tfm`] writes and
/// 3D Slicer saves for a linear transform): the from-parent transform in LPS, inverted
/// and converted to RAS.
pub fn read_itk_tfm(text: &str) -> Result<ReadBack, String> {
    if !text.trim_start().starts_with("#Insight Transform File") {
        return Err("no \"#Insight Transform File\" first line".into());
    }
    let field = |key: &str| {
        text.lines()
            .find_map(|l| l.trim().strip_prefix(key).map(str::trim))
    };
    let kind = field("Transform:").ok_or("no Transform: line")?;
    if !(kind.starts_with("AffineTransform_") || kind.starts_with("MatrixOffsetTransformBase_"))
        || !kind.ends_with("_3_3")
    {
        return Err(format!(
            "a {kind} transform; a calibration is a 3D AffineTransform"
        ));
    }
    let p = numbers(field("Parameters:").ok_or("no Parameters: line")?)?;
    if p.len() != 12 {
        return Err(format!(
            "{} parameter(s), not the 12 of a 3D affine",
            p.len()
        ));
    }
    let c = match field("FixedParameters:") {
        Some(f) => numbers(f)?,
        None => vec![0.0; 3],
    };
    if c.len() != 3 {
        return Err(format!("{} fixed parameter(s), not a 3D centre", c.len()));
    }
    let a: M3 = std::array::from_fn(|r| std::array::from_fn(|k| p[3 * r + k]));
    // ITK: y = A (x - c) + t + c, so the offset is t + c - A c.
    let ac = mul_v(&a, [c[0], c[1], c[2]]);
    let offset: [f64; 3] = std::array::from_fn(|k| p[9 + k] + c[k] - ac[k]);
    // M = L * inverse(F) * L, with F rigid: inverse(F) = [A^T | -A^T offset].
    let at = transpose(&a);
    let r = lps(&at);
    let back = mul_v(&at, offset);
    let tip = lps_v([-back[0], -back[1], -back[2]]);
    let mut m = tip_to_tool(tip);
    for (i, row) in r.iter().enumerate() {
        m[i][..3].copy_from_slice(row);
    }
    check_rigid(&m)?;
    let mean_distance = text.find("mean_distance = ").and_then(|at| {
        text[at + 16..]
            .split(|c: char| c.is_whitespace() || c == ',')
            .next()
            .map(|s| s.trim_end_matches('.'))
            .and_then(|s| s.parse().ok())
    });
    Ok(ReadBack {
        matrix: m,
        units: noted_units(text),
        mean_distance,
    })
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
        let text = matrix_txt(&tip_to_tool(TIP), 0.3, "x", None);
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
        let x = plus_xml(&tip_to_tool(TIP), 0.4567, "121326_153000", Some("mm"));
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
        assert!(plus_xml(&tip_to_tool(TIP), 0.1, "a\"<b", None).contains("Date=\"a&quot;&lt;b\""));
    }

    /// The .tfm parameters by hand: from-parent (inverse: translation -tip), then RAS->LPS
    /// (negate x and y of the translation): (1.25, -3.5, 160.125).
    #[test]
    fn tfm_holds_the_lps_from_parent_transform() {
        let t = itk_tfm(&tip_to_tool(TIP), 0.2, "2026-12-13", None);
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

    /// A TipToTool with a rotation: Rz(40 deg) * Rx(30 deg), translation TIP.
    fn rotated() -> [[f64; 4]; 4] {
        let (a, b) = (40f64.to_radians(), 30f64.to_radians());
        let rz = [
            [a.cos(), -a.sin(), 0.0],
            [a.sin(), a.cos(), 0.0],
            [0.0, 0.0, 1.0],
        ];
        let rx = [
            [1.0, 0.0, 0.0],
            [0.0, b.cos(), -b.sin()],
            [0.0, b.sin(), b.cos()],
        ];
        let mut m = tip_to_tool(TIP);
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = (0..3).map(|k| rz[i][k] * rx[k][j]).sum();
            }
        }
        m
    }

    fn close(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> bool {
        a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn every_writer_reads_back_to_the_same_transform() {
        for m in [tip_to_tool(TIP), rotated()] {
            let x = read_plus_xml(&plus_xml(&m, 0.25, "d", Some("mm"))).unwrap();
            assert!(close(&x.matrix, &m), "{x:?}");
            assert_eq!(x.units.as_deref(), Some("mm"));
            assert_eq!(x.mean_distance, Some(0.25));
            let t = read_itk_tfm(&itk_tfm(&m, 0.25, "d", Some("m"))).unwrap();
            assert!(close(&t.matrix, &m), "{t:?}");
            assert_eq!(t.units.as_deref(), Some("m"));
            assert_eq!(t.mean_distance, Some(0.25));
            let t = read_itk_tfm(&itk_tfm(&m, 0.25, "d", None)).unwrap();
            assert_eq!(t.units, None);
            let txt = read_matrix_txt(&matrix_txt(&m, 0.25, "d", None)).unwrap();
            assert_eq!(txt.matrix, m);
        }
    }

    /// The ITK reader by hand: a centred transform (FixedParameters) and a Slicer-like
    /// file; bad files say what is wrong.
    #[test]
    fn tfm_reader_takes_a_centre_and_refuses_what_is_not_a_rigid_3d_affine() {
        // Identity rotation about centre c: the offset is t; tip = L(-t) = (t_x, t_y, -t_z).
        let text = "#Insight Transform File V1.0\n#Transform 0\nTransform: AffineTransform_double_3_3\nParameters: 1 0 0 0 1 0 0 0 1 1.25 -3.5 160.125\nFixedParameters: 10 20 30\n";
        let r = read_itk_tfm(text).unwrap();
        assert_eq!(tip_of(&r.matrix), TIP);
        for (bad, why) in [
            ("Transform: AffineTransform_double_3_3\n", "#Insight"),
            ("#Insight Transform File V1.0\nTransform: BSplineTransform_double_3_3\nParameters: 1\n", "BSplineTransform"),
            ("#Insight Transform File V1.0\nTransform: AffineTransform_double_3_3\nParameters: 1 0 0\n", "3 parameter(s)"),
            ("#Insight Transform File V1.0\nTransform: AffineTransform_double_3_3\nParameters: 2 0 0 0 1 0 0 0 1 0 0 0\n", "not a rotation"),
        ] {
            let e = read_itk_tfm(bad).unwrap_err();
            assert!(e.contains(why), "{bad:?}: {e}");
        }
    }

    #[test]
    fn xml_reader_picks_the_tip_transform_of_a_device_set() {
        let set = r#"<PlusConfiguration><!-- a <Transform From="X" To="Y" Matrix="1"/> in a comment -->
  <CoordinateDefinitions>
    <Transform From="Reference" To="Tracker" Matrix="1 0 0 5 0 1 0 6 0 0 1 7 0 0 0 1" />
    <Transform From='NeedleTip' To='Needle' Matrix='1 0 0 1.25 0 1 0 -3.5 0 0 1 -160.125 0 0 0 1' Error="0.3"/>
  </CoordinateDefinitions></PlusConfiguration>"#;
        let r = read_plus_xml(set).unwrap();
        assert_eq!(tip_of(&r.matrix), TIP);
        assert_eq!(r.mean_distance, Some(0.3));
        let two = r#"<Transform From="A" To="B" Matrix="1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1"/><Transform From="C" To="D" Matrix="1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1"/>"#;
        let e = read_plus_xml(two).unwrap_err();
        assert!(e.contains("A to B, C to D"), "{e}");
        assert!(read_plus_xml("<x/>")
            .unwrap_err()
            .contains("no <Transform>"));
        let e = read_plus_xml(r#"<Transform From="StylusTip" To="Stylus" Matrix="1 0 0"/>"#)
            .unwrap_err();
        assert!(e.contains("3 number(s)"), "{e}");
        let e = read_matrix_txt("1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n").unwrap_err();
        assert!(e.contains("last row"), "{e}");
    }

    /// Whether a missing peer fails the test: on CI (CI set to true or 1, in any case)
    /// it does; elsewhere the test is skipped with a notice written straight to the
    /// terminal (not captured by the test harness, so `cargo test` shows it).
    use pivotcal_testkit::{have_python, peer_missing_with, run_bounded};

    fn peer_missing(what: &str) -> bool {
        peer_missing_with(what, ".ci/run")
    }

    /// A real peer reads the .tfm: SimpleITK (the ITK reader Slicer uses). The file's
    /// transform must map the tip (tool frame, in LPS) to the tip frame's origin, its
    /// inverse (Slicer's to-parent) the origin back to the tip, and the tip frame's Z
    /// axis point to the tip plus the frame's Z axis in tool coordinates. Skipped with a
    /// notice when SimpleITK is not installed (`pip install SimpleITK`), a failure on CI.
    #[test]
    fn simpleitk_reads_the_tfm() {
        if !have_python("SimpleITK")
            && peer_missing("SimpleITK for python3 (pip install SimpleITK)")
        {
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("TipToTool.tfm");
        let m = rotated();
        std::fs::write(&path, itk_tfm(&m, 0.2, "2026-12-13", Some("mm"))).unwrap();
        let script = r#"
import sys, SimpleITK as sitk
t = sitk.ReadTransform(sys.argv[1])
tip = [float(v) for v in sys.argv[2:5]]
lps = (-tip[0], -tip[1], tip[2])
a = t.TransformPoint(lps)
b = t.GetInverse().TransformPoint((0.0, 0.0, 0.0))
c = t.GetInverse().TransformPoint((0.0, 0.0, 1.0))
print(t.GetName(), *a, *b, *c)
"#;
        let mut cmd = std::process::Command::new("python3");
        cmd.arg("-c")
            .arg(script)
            .arg(&path)
            .args(TIP.iter().map(|v| v.to_string()));
        let out = run_bounded(cmd, std::time::Duration::from_secs(120));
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
        // Tip-frame Z in tool coordinates (RAS) is column 2 of the rotation.
        let z = [TIP[0] + m[0][2], TIP[1] + m[1][2], TIP[2] + m[2][2]];
        let want_z = [-z[0], -z[1], z[2]];
        for k in 0..3 {
            assert!(
                (v[3 + k] - want[k]).abs() < 1e-9,
                "origin does not map back to the tip (LPS): {text}"
            );
            assert!(
                (v[6 + k] - want_z[k]).abs() < 1e-9,
                "the tip frame's Z axis is not where TipToTool puts it: {text}"
            );
        }
    }

    /// The `--tip-axes` values docs/formats.md documents are `identity` and `shaft`: each
    /// convention is named, displayed, serialised and parsed (case and blanks aside) by
    /// exactly that word, and any other word is refused naming both.
    #[test]
    fn tip_axes_are_named_as_the_readme_documents() {
        assert_eq!(TipAxes::Identity.name(), "identity");
        assert_eq!(TipAxes::Shaft.name(), "shaft");
        assert_eq!(TipAxes::Shaft.to_string(), "shaft");
        assert_eq!(
            serde_json::to_string(&TipAxes::Identity).unwrap(),
            "\"identity\""
        );
        assert_eq!("identity".parse::<TipAxes>(), Ok(TipAxes::Identity));
        assert_eq!(" Shaft ".parse::<TipAxes>(), Ok(TipAxes::Shaft));
        assert_eq!(
            "z".parse::<TipAxes>(),
            Err("unknown tip axes \"z\"; expected identity or shaft".to_string())
        );
    }

    /// Rows `0 0 1 / 1 0 0 / 0 -1 0` are orthonormal, and by hand the determinant
    /// (expanding along row 0, whose only non-zero entry is r02 = 1) is
    /// `r02 * (r10 r21 - r11 r20) = 1 * (1 * -1 - 0) = -1`: a reflection, refused. The
    /// cyclic permutation `0 0 1 / 1 0 0 / 0 1 0` (determinant +1) is a rotation and
    /// reads back.
    #[test]
    fn a_reflection_with_its_determinant_in_the_last_cofactor_is_refused() {
        let e = read_matrix_txt("0 0 1 5\n1 0 0 6\n0 -1 0 7\n0 0 0 1\n").unwrap_err();
        assert_eq!(e, "the rotation part is a reflection (determinant -1)");
        let r = read_matrix_txt("0 0 1 5\n1 0 0 6\n0 1 0 7\n0 0 0 1\n").unwrap();
        assert_eq!(
            r.matrix,
            [
                [0.0, 0.0, 1.0, 5.0],
                [1.0, 0.0, 0.0, 6.0],
                [0.0, 1.0, 0.0, 7.0],
                [0.0, 0.0, 0.0, 1.0]
            ]
        );
    }
}
