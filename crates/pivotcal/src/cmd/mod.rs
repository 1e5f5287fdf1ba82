//! One module per subcommand.

pub mod calibrate;
pub mod digitize;
pub mod live;
pub mod plan;
pub mod record;
pub mod send;
pub mod simulate;
pub mod verify;

/// Help for an argument that takes a live source: `lead`, then how each registered
/// protocol's source strings are written.
pub fn source_help(lead: &str) -> String {
    format!("{lead}: {}.", pivotcal_live::source_syntax())
}
