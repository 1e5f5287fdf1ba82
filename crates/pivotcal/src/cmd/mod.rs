//! One module per subcommand.

pub mod calibrate;
pub mod digitize;
pub mod simulate;
