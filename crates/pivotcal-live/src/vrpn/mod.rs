//! VRPN client, written from `vrpn_Connection.C` and `vrpn_Tracker.C`: the cookie
//! handshake, sender/type registration, and `vrpn_Tracker Pos_Quat` reports, over TCP
//! only or VRPN's default UDP mode.

pub mod client;
pub mod wire;

pub use client::{Mode, VrpnClient, VrpnError};
pub use wire::PosQuat;

/// Default VRPN port.
pub const DEFAULT_PORT: u16 = 3883;
