//! Coordinate frames as types.
//!
//! Every point and pose carries the frame it is expressed in as a zero-sized type
//! parameter, so that the classic bug of mixing tool and tracker coordinates (or using
//! `R^T` where `R` is meant) is a compile error rather than a wrong tip. The pattern
//! follows strawlab's `cam-geom` (`WorldFrame` / `CameraFrame`).

use std::fmt::Debug;

/// A coordinate frame. Implemented only by zero-sized marker types.
pub trait Frame: Copy + Clone + Debug + Default + PartialEq + Eq + Send + Sync + 'static {
    /// Human-readable name, used in messages and in the JSON `frame` key.
    const NAME: &'static str;
}

/// The tracked tool's own frame (HiBall, stylus marker body, VR controller).
/// The calibrated `tip` is expressed here.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct Tool;
impl Frame for Tool {
    const NAME: &'static str = "Tool";
}

/// The tracker's (camera's, ceiling's, field generator's) frame. Poses as trackers
/// report them map [`Tool`] to `Tracker`, and the pivot is fixed here unless a
/// moving reference is used.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct Tracker;
impl Frame for Tracker {
    const NAME: &'static str = "Tracker";
}

/// A second tracked body (a phantom's or patient's reference) whose frame the pivot
/// is fixed in when the divot moves with it.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct Reference;
impl Frame for Reference {
    const NAME: &'static str = "Reference";
}
