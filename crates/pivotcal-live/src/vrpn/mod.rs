//! VRPN, written from `vrpn_Connection.C` and `vrpn_Tracker.C`: [`wire`] is the
//! message format (cookie, sender/type descriptions, `vrpn_Tracker Pos_Quat`
//! reports) and [`VrpnClient`] the client that reads one sensor of one tracker, over
//! TCP only or VRPN's default UDP mode, for sources written [`VrpnSource`]'s way.

mod client;
mod source;
pub mod wire;

pub use client::{Mode, VrpnClient, VrpnError};
pub use source::VrpnSource;

/// Default VRPN port.
pub const DEFAULT_PORT: u16 = 3883;
