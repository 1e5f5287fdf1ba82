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
                    C::SameOrientation { .. } | C::SingleAxis { .. } | C::TooFewPoses { .. } => "",
                    _ => "",
                };
                CliError::no_calibration(format!("{e}{advice}"))
            }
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
        O::Limit(l) => format!("--max-rms-distance {l}: must be a non-negative number"),
        O::MultiPivotMethod(m) => format!("--multi-pivot solves by one-step least squares; --method {} does not apply", m.name()),
        other => other.to_string(),
    }
}

/// A warning's sentence with the CLI's advice for it, naming the flag that addresses it.
pub fn warning_text(w: &pivotcal_core::Warning) -> String {
    use pivotcal_core::Remedy;
    let advice = match w.remedy() {
        Some(Remedy::Reference) => " (calibrate in the reference's frame with --reference NAME)",
        Some(Remedy::CorrectedMethod) => " (--method corrected)",
        Some(Remedy::MultiPivot) => " (--multi-pivot)",
        _ => "",
    };
    format!("{w}{advice}")
}
