//! One module per subcommand.

pub mod calibrate;
pub mod digitize;
pub mod live;
pub mod plan;
pub mod record;
pub mod send;
pub mod simulate;
pub mod tools;
pub mod verify;

/// Help for an argument that takes a live source: `lead`, then how each registered
/// protocol's source strings are written.
pub fn source_help(lead: &str) -> String {
    format!("{lead}: {}.", pivotcal_live::source_syntax())
}

/// A plan's or a simulation's refused value, worded with its option:
/// `--noise 0: must be a positive number` (exit 2).
pub fn worded(e: pivotcal_core::InputError) -> crate::error::CliError {
    use pivotcal_core::Param;
    let option = match e.param {
        Param::Noise => "--noise",
        Param::RotNoise => "--rot-noise",
        Param::Length => "--length",
        Param::Cone => "--cone",
        Param::Spin => "--spin",
        Param::TargetCi => "--target-ci",
        Param::Poses => "--poses",
        Param::TrackerAccuracy => "--tracker-accuracy",
        Param::Outliers => "--outliers",
        Param::Tip => "--tip",
        Param::Pivot => "--pivot",
        Param::ReferenceMotion => "--reference-motion",
        Param::ReferenceJitter => "--reference-jitter",
        Param::Divots => "--divots",
        Param::DivotSpacing => "--divot-spacing",
        Param::Dwell => "--dwell",
        Param::Sweep => "--sweep",
        _ => "a value",
    };
    crate::error::CliError::input(format!("{option} {e}"))
}
