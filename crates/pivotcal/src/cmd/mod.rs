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
