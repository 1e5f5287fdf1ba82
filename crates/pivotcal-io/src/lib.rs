//! # pivotcal-io
//!
//! Streaming readers of pose recordings (the files trackers and toolkits write) and
//! writers of calibration results. Readers never load a whole file: they yield one
//! [`PoseRecord`] at a time, and every problem is a [`ReadError`] naming the file, the
//! line (or frame) and what is wrong, with the data of the problem in its variant.
//!
//! ```
//! use pivotcal_io::{Format, ReadOptions, Recording};
//! # let dir = tempfile::tempdir().unwrap();
//! # let path = dir.path().join("rec.csv");
//! # std::fs::write(&path, "time,x,y,z,qw,qx,qy,qz\n0,1,2,3,1,0,0,0\n0.01,1,2,3,0,1,0,0\n").unwrap();
//! # let path = path.to_str().unwrap();
//! let rec = Recording::open(path, &ReadOptions::default()).unwrap();
//! assert_eq!(rec.info().format, Format::TABLE);
//! for r in rec.records().unwrap() {
//!     let r = r.unwrap(); // a ReadError names file, line and problem
//!     if let Ok(pose) = &r.pose {
//!         assert_eq!(pose.translation().x, 1.0);
//!     }
//! }
//! // Two parts for two threads; indices restart at 0 in each part.
//! let total: usize = rec.chunks(2).unwrap().into_iter().map(|p| p.count()).sum();
//! assert_eq!(total, 2);
//! ```
//!
//! Formats ([`Format::ALL`]) are detected from content (and the extension for PLUS and
//! JSONL): text tables (`table`), a directory of 4x4 matrix files (`matrix-dir`), PLUS /
//! IGSIO sequence files (`plus`), NDI CSV (`ndi`), OptiTrack Motive CSV (`motive`), ROS
//! `rostopic echo -p` CSV (`ros`), JSON Lines (`jsonl`) and MATLAB MAT-files (`mat`, a
//! variable of poses; [`ReadOptions::variable`] picks one where several fit). Where a file holds several
//! tools ([`list_tools`]), [`ReadOptions::tool`] picks one (else
//! [`ReadError::SeveralTools`] lists them), and [`ReadOptions::reference`] reads a second
//! one from the same frame, so that the caller can calibrate in the reference's frame
//! ([`PoseRecord::relative`]). Each format is one module behind one trait, listed in one
//! registry (`src/formats/mod.rs`); `src/reader.rs` says how to add one.
//!
//! The [`export`] module writes the calibrated tip for PLUS, 3D Slicer (ITK `.tfm`)
//! and NifTK / scikit-surgery (4x4 text); [`calfile`] is the calibration's JSON file.
#![deny(missing_docs)]

pub mod calfile;
pub mod export;

mod columns;
mod delimited;
mod error;
mod fastrow;
mod format;
mod formats;
mod lines;
mod reader;
mod record;
mod recording;
mod tools;

#[doc(hidden)]
pub mod fuzzing;

pub use error::{ReadError, ToolRole};
pub use format::Format;
pub use formats::UnknownFormat;
pub use reader::RecordIter;
pub use record::{PoseRecord, ReadOptions, SourceInfo, ToolName};
pub use recording::{list_tools, Recording};

#[cfg(test)]
mod tests;
