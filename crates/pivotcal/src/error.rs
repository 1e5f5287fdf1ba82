//! CLI errors carry their exit code (docs/conventions.md): 2 bad input or usage, 3 no
//! calibration possible, 4 a user-set limit failed.

use std::fmt;

/// An error with the exit code it maps to.
#[derive(Debug)]
pub struct CliError {
    /// Exit code: 2, 3 or 4.
    pub code: u8,
    /// The message, already naming file, line and problem where there is one.
    pub message: String,
}

impl CliError {
    /// Usage error or unusable input (exit 2).
    pub fn input(message: impl Into<String>) -> Self {
        CliError {
            code: 2,
            message: message.into(),
        }
    }

    /// The data cannot give a calibration (exit 3).
    pub fn no_calibration(message: impl Into<String>) -> Self {
        CliError {
            code: 3,
            message: message.into(),
        }
    }

    /// A result fails a user-set limit (exit 4).
    pub fn limit(message: impl Into<String>) -> Self {
        CliError {
            code: 4,
            message: message.into(),
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl From<pivotcal_io::ReadError> for CliError {
    fn from(e: pivotcal_io::ReadError) -> Self {
        CliError::input(match flag_advice(&e) {
            Some(advice) => format!("{e}; {advice}"),
            None => e.to_string(),
        })
    }
}

/// What to do about a reading error with this CLI's options, where they can fix it (the
/// library's messages state the problem and name no options).
fn flag_advice(e: &pivotcal_io::ReadError) -> Option<String> {
    use pivotcal_io::ReadError as E;
    Some(match e {
        E::SeveralTools { tools, .. } => match tools.first() {
            Some(t) if !t.name.is_empty() => {
                format!("pick one with --tool NAME, e.g. --tool {}", t.name)
            }
            _ => "pick one with --tool NAME".to_string(),
        },
        E::NeedColumnNames { numbers, .. } => {
            let examples: &[&str] = match numbers {
                7 => &["x,y,z,qw,qx,qy,qz", "x,y,z,qx,qy,qz,qw"],
                8 => &["time,x,y,z,qw,qx,qy,qz", "time,x,y,z,qx,qy,qz,qw"],
                _ => &["time,x,y,z,qw,qx,qy,qz"],
            };
            let shown: Vec<String> = examples
                .iter()
                .map(|c| format!("`--columns {c}`"))
                .collect();
            format!("give them with --columns, e.g. {}", shown.join(" or "))
        }
        E::ColumnNames { .. } => "check --columns".to_string(),
        E::ColumnsNotSupported { .. } => {
            "--columns applies to --format table and to n x 7 MAT-file variables".to_string()
        }
        E::SeveralVariables { variables, .. } => match variables.first() {
            Some(v) => format!(
                "pick one with --variable NAME, e.g. --variable {}",
                v.split(' ').next().unwrap_or(v)
            ),
            None => "pick one with --variable NAME".to_string(),
        },
        E::VariableNotFound { wanted: Some(_), .. } => "check --variable".to_string(),
        E::ColumnOrderNeeded { .. } => "give them with --columns, e.g. `--columns x,y,z,qw,qx,qy,qz` or `--columns x,y,z,qx,qy,qz,qw`".to_string(),
        E::VariableNotSupported { .. } => "--variable applies to MAT-files".to_string(),
        E::ReferenceNotSupported { .. } => "--reference cannot be used with this file".to_string(),
        E::SameToolAndReference { .. } => {
            "--tool and --reference must name different tools".to_string()
        }
        E::IsADirectory { .. } | E::NotADirectory { .. } => {
            "leave out --format to detect it".to_string()
        }
        _ => return None,
    })
}

impl From<pivotcal_core::CalibrationError> for CliError {
    fn from(e: pivotcal_core::CalibrationError) -> Self {
        CliError::no_calibration(format!("cannot calibrate: {e}"))
    }
}

/// Result alias for subcommands.
pub type CliResult<T> = Result<T, CliError>;

/// An error writing an output file (exit 2, naming the file).
pub fn write_error(path: &str, e: std::io::Error) -> CliError {
    CliError::input(format!("{path}: cannot write: {e}"))
}

impl From<pivotcal_engine::Error> for CliError {
    fn from(e: pivotcal_engine::Error) -> Self {
        use pivotcal_core::CalibrationError as C;
        use pivotcal_engine::Error as E;
        match e {
            E::Read(e) => e.into(),
            E::Options(o) => CliError::input(option_advice(&o)),
            E::NoCalibration { ref source, .. } => {
                let advice = match source {
                    C::TwoPivots { .. } => {
                        "; use --multi-pivot for recordings that visit several divots"
                    }
                    C::SeveralDivots {
                        in_reference: true,
                        ..
                    } => "; calibrate it with --multi-pivot (one tip, one pivot per divot)",
                    C::SeveralDivots { .. } => {
                        "; calibrate it with --multi-pivot (one tip, one pivot per divot; with --reference NAME too if the phantom carries a tracked reference)"
                    }
                    C::MovedDivot {
                        in_reference: true,
                        ..
                    } => {
                        "; the reference did not move with the divot: check that it is fixed to the phantom that carries the divot, and record again"
                    }
                    C::MovedDivot {
                        motion: pivotcal_core::DivotMotion::Jumped { .. },
                        ..
                    } => {
                        "; if the divot sits on a tracked phantom or patient, calibrate in its reference's frame with --reference NAME; else hold it still and record again (--multi-pivot solves one pivot per position)"
                    }
                    C::MovedDivot { .. } => {
                        "; if the divot sits on a tracked phantom or patient, calibrate in its reference's frame with --reference NAME; else hold it still and record again"
                    }
                    C::TwoTools { .. } => {
                        "; record one tool only, or pick one with --tool NAME where the file holds several"
                    }
                    _ => "",
                };
                CliError::no_calibration(format!("{e}{advice}"))
            }
            E::NoCheck { ref source, .. } => match source {
                pivotcal_core::verify::VerifyError::NoStoredPivot => CliError::input(format!(
                    "{e}; --same-divot needs the .json calibration, which holds the pivot"
                )),
                _ => CliError::no_calibration(e.to_string()),
            },
            E::NoShaft { .. } => CliError::no_calibration(format!(
                "{e}. Spin the tool about its shaft, tip in the divot, shaft held still"
            )),
            other => CliError::input(other.to_string()),
        }
    }
}

/// An option error in the CLI's own terms.
fn option_advice(e: &pivotcal_engine::OptionError) -> String {
    use pivotcal_engine::OptionError as O;
    match e {
        O::TrimWithMultiPivot => "--trim and --multi-pivot cannot be combined (--multi-pivot already cuts the motion between divots)".into(),
        O::Threshold(t) => format!("--threshold {t}: must be a positive number"),
        O::Noise { trans_sd, rot_sd_deg } => format!("--trans-noise {trans_sd} --rot-noise {rot_sd_deg}: must be positive numbers"),
        O::ThresholdUnused(what) if *what == "multi-pivot" => "--threshold does not apply to --multi-pivot (no outliers are rejected there)".into(),
        O::ThresholdUnused(what) => format!("--threshold applies to --robust auto, ransac and irls only; --robust {what} does not use it"),
        O::Limit(l) => format!("--max-rms-distance {l}: must be a non-negative number"),
        O::TrackerAccuracy(a) => format!(
            "--tracker-accuracy {a}: must be a positive number (the tracker's stated RMS accuracy, in the input's units, e.g. 0.25 for 0.25 mm)"
        ),
        O::MultiPivotMethod(m) => format!("--multi-pivot solves by one-step least squares; --method {} does not apply", m.name()),
        other => other.to_string(),
    }
}

/// How the poses were read, for advice that rewrites the options given.
#[derive(Clone, Debug, Default)]
pub struct ReadContext {
    /// `--columns` as given.
    pub columns: Option<Vec<String>>,
    /// `--invert` given.
    pub invert: bool,
}

static READ_CONTEXT: std::sync::OnceLock<ReadContext> = std::sync::OnceLock::new();

/// Records how this run reads its poses (once, before any warning is worded).
pub fn set_read_context(args: &crate::input::InputArgs) {
    let _ = READ_CONTEXT.set(ReadContext {
        columns: args.columns.clone(),
        invert: args.invert,
    });
}

fn read_context() -> ReadContext {
    READ_CONTEXT.get().cloned().unwrap_or_default()
}

/// The quaternion role of a column name (`Some(0)` for w, 1-3 for x, y, z), as the
/// table reader's aliases name them.
fn quaternion_role(name: &str) -> Option<usize> {
    let n: String = name
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .map(|c| c.to_ascii_lowercase())
        .collect();
    let strip = ["quaternion", "orientation", "rotation", "quat", "rot", "q"];
    let tail = strip.iter().find_map(|p| n.strip_prefix(p)).unwrap_or("");
    match (n.as_str(), tail) {
        ("q0" | "qs" | "qr", _) | (_, "w") => Some(0),
        ("q1" | "qi", _) | (_, "x") => Some(1),
        ("q2" | "qj", _) | (_, "y") => Some(2),
        ("q3" | "qk", _) | (_, "z") => Some(3),
        _ => None,
    }
    .filter(|_| n.starts_with('q') || n.starts_with("rot") || n.starts_with("orientation"))
}

/// `--columns` with the quaternion columns renamed to hold `order`.
fn columns_for(columns: &[String], order: pivotcal_core::QuaternionOrder) -> Option<String> {
    use pivotcal_core::QuaternionOrder as Q;
    const NAMES: [&str; 4] = ["qw", "qx", "qy", "qz"];
    let mut out = Vec::with_capacity(columns.len());
    let mut seen = 0;
    for c in columns {
        match quaternion_role(c) {
            Some(read) => {
                seen += 1;
                // The column read as component `read` holds component `actual`.
                let actual = match order {
                    // (w, x, y, z) = (x', y', z', w'): x' holds w, y' x, z' y, w' z.
                    Q::ScalarFirst => [3, 0, 1, 2][read],
                    // (w, x, y, z) = (z', w', x', y'): w' holds x, x' y, y' z, z' w.
                    Q::ScalarLast => [1, 2, 3, 0][read],
                    _ => return None,
                };
                out.push(NAMES[actual].to_string());
            }
            None => out.push(c.clone()),
        }
    }
    (seen == 4).then(|| out.join(","))
}

/// A warning's sentence with the CLI's advice for it, naming the flag that addresses it.
pub fn warning_text(w: &pivotcal_core::Warning) -> String {
    use pivotcal_core::{Remedy, Warning};
    let context = read_context();
    if let Warning::Convention {
        order, inverted, ..
    } = w
    {
        let mut fixes = Vec::new();
        if let Some(o) = order {
            fixes.push(match context.columns.as_deref().and_then(|c| columns_for(c, *o)) {
                Some(c) => format!("--columns {c}"),
                None => format!(
                    "name the quaternion columns in the order the file holds them, {} (in its header, or with --columns)",
                    o.words()
                ),
            });
        }
        if *inverted {
            fixes.push(if context.invert {
                "leave out --invert".into()
            } else {
                "--invert".into()
            });
        }
        return format!("{w} ({})", fixes.join(" and "));
    }
    let advice = match w.remedy() {
        Some(Remedy::Reference) => " (calibrate in the reference's frame with --reference NAME)",
        Some(Remedy::CorrectedMethod) => " (--method corrected)",
        Some(Remedy::MultiPivot) => " (--multi-pivot)",
        Some(Remedy::Invert) if context.invert => " (they were read with --invert: leave it out)",
        Some(Remedy::Invert) => " (read them inverted with --invert)",
        _ => "",
    };
    format!("{w}{advice}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use pivotcal_core::QuaternionOrder as Q;

    fn cols(s: &str) -> Vec<String> {
        s.split(',').map(str::to_string).collect()
    }

    #[test]
    fn columns_are_renamed_to_the_order_the_data_hold() {
        assert_eq!(
            columns_for(&cols("time,x,y,z,qx,qy,qz,qw"), Q::ScalarFirst).as_deref(),
            Some("time,x,y,z,qw,qx,qy,qz")
        );
        assert_eq!(
            columns_for(&cols("x,y,z,qw,qx,qy,qz"), Q::ScalarLast).as_deref(),
            Some("x,y,z,qx,qy,qz,qw")
        );
        assert_eq!(
            columns_for(
                &cols("Pos_X,Pos_Y,Pos_Z,Quat_X,Quat_Y,Quat_Z,Quat_W"),
                Q::ScalarFirst
            )
            .as_deref(),
            Some("Pos_X,Pos_Y,Pos_Z,qw,qx,qy,qz")
        );
        assert_eq!(columns_for(&cols("x,y,z,m00"), Q::ScalarFirst), None);
    }
}
