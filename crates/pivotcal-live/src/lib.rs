//! # pivotcal-live
//!
//! Live pose sources for calibrating while the user pivots: an OpenIGTLink client
//! ([`igtl`]) and a VRPN client ([`vrpn`]), both written from the wire formats, behind
//! one [`LiveSource`] that yields timestamped `Pose<Tool, Tracker>`s of one tool,
//! reconnects when the server goes away (saying so), and stops cleanly on a flag.
//!
//! ```no_run
//! use pivotcal_live::{LiveEvent, LiveSource, ReconnectPolicy, SourceSpec};
//!
//! let spec: SourceSpec = "igtl://localhost:18944/StylusToTracker".parse().unwrap();
//! let mut source = LiveSource::new(spec, ReconnectPolicy::default());
//! let stop = source.stop_flag(); // set it from a Ctrl-C handler
//! for event in source.by_ref().take(1000) {
//!     match event {
//!         LiveEvent::Pose(p) => println!("{} {:?}", p.time, p.pose.translation()),
//!         other => eprintln!("{other:?}"),
//!     }
//! }
//! # drop(stop);
//! ```
#![deny(missing_docs)]

pub mod event;
pub mod igtl;
pub mod live;
pub mod select;
pub mod source;
#[cfg(any(test, feature = "testing"))]
pub mod testing;
pub mod vrpn;

pub use event::{LiveEvent, LivePose, PairedReference};
pub use live::{LiveSource, ReconnectPolicy};
pub use source::{SourceError, SourceSpec};
