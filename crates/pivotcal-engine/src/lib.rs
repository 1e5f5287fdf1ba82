//! # pivotcal-engine
//!
//! One calibration for every entry point. The command line (on a file and live), the
//! accuracy validation and the Python package all call [`calibrate`] with one
//! [`Options`] value and get one [`Report`]: the same method dispatch, the same robust
//! checks, the same warnings and the same JSON ([`Report::to_json`]).
//!
//! The poses come from a [`PoseSource`]: a recording on disk ([`FileSource`], read in
//! two streaming passes over parallel chunks, in memory independent of its length) or
//! poses in memory ([`Poses`], as a live session or a script holds them).
//!
//! ```
//! use pivotcal_core::{Simulation, Tracker};
//! use pivotcal_engine::{calibrate, Method, Options, Poses, Robust};
//!
//! let rec = Simulation::default().generate::<Tracker>();
//! let options = Options {
//!     method: Method::OneStep,
//!     robust: Robust::Ransac,
//!     ..Options::default()
//! };
//! let report = calibrate(&Poses::new("simulated", &rec.poses), &options).unwrap();
//! println!("tip {:?}, rms_distance {:.3}", report.tip, report.rms_distance);
//! assert!((report.tip - rec.tip.coords).norm() < 0.5);
//! ```
//!
//! A live session feeds [`LiveCalibration`] one pose at a time: it holds the stop rule
//! and says when to stop, and [`guide`] maps the tilts covered and names the next one.
//!
//! Errors are typed ([`Error`]) and name no command-line flag: a front end words its
//! own advice from the variant.
#![deny(missing_docs)]

mod checks;
mod error;
pub mod guide;
mod live;
mod options;
mod pipeline;
mod report;
pub mod report_data;
mod residuals;
mod run;
mod source;
mod turning;
mod uncertainty;
mod verify;

pub use error::Error;
pub use live::{
    as_recorded, LiveCalibration, LiveFrame, LiveOutcome, LivePairing, LiveStatus, Note, Recorded,
    Step, StopReason, StopRule,
};
pub use options::{Duplicates, Limits, Method, OptionError, Options, Robust, UnknownChoice};
pub use report::{
    EllipsoidReport, EngineKeys, FrameName, LimitFailure, LiveReport, MultiPivotReport,
    NoiseReport, PivotDistance, Report, SegmentReport, ShaftReport, TrimReport, UncertaintyReport,
};
pub use report_data::{Layout, ReportData};
pub use residuals::{frame_name, residuals, tip_positions, MeanPoint, Residual};
pub use run::{calibrate, calibrate_with_data, Outcome};
pub use source::{
    parts_in_memory, FileSource, Input, Opened, PairingRule, PoseSource, Poses, Records,
    ReferencePairing,
};
pub use turning::{turning, Turning, TURNS_DEG};
pub use verify::{
    reason_text, stored, verify, verify_with_data, ObservedReport, UnobservedReport, VerifyOutcome,
    VerifyReport,
};
