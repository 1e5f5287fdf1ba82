//! An independent tracker simulator for pivotcal's tests.
//!
//! It shares no code with the estimators (no pivotcal crate is a dependency, and its
//! rotations, Kabsch fit and file writers are its own), so a mistake in the estimators
//! cannot be repeated here and cancel out.
//!
//! A [`Scenario`] decides a recording; [`Scenario::generate`] gives the poses a tracker
//! would report, with the truth (tip, pivots, which pose was in which divot). The
//! tracker frame is the camera's: z is depth, the working volume around
//! `(0, 0, -1500)` mm. Lengths are in mm.
//!
//! ```
//! use pivotcal_trackersim::{write_csv, Scenario};
//!
//! let rec = Scenario { poses: 100, ..Scenario::ndi_stylus() }.generate();
//! let pose = rec.tool[0].unwrap();
//! // Within the camera's noise, the tip sits in the divot.
//! assert!((pose.apply(&rec.tip) - rec.pivots[0]).norm() < 5.0);
//! let mut csv = Vec::new();
//! write_csv(&rec, &mut csv).unwrap();
//! assert!(csv.starts_with(b"time,x,y,z,qw,qx,qy,qz\n"));
//! ```
//!
//! # Noise models
//!
//! - [`Sensor::Optical`]: each marker is measured with normal noise of `lateral_sd` on
//!   the camera's x and y and `depth_sd` on z (the defaults, 0.09 and 0.27 mm, are an
//!   NDI Polaris at 1.5 m), sometimes lost (`missing_marker_prob`), and the pose is
//!   the Kabsch fit of the markers seen (missing below three). The tip error is then
//!   anisotropic and the lever arm from the markers to the tip (about 160 mm against a
//!   50-90 mm marker spread) magnifies the rotation error: the default stylus's tip
//!   scatters about 0.9 mm (3D RMS) around the divot, mostly from the depth noise
//!   tilting the marker plate.
//! - [`Sensor::Em`]: an electromagnetic sensor's position noise per coordinate (0.5-1 mm
//!   for [`Scenario::em_sensor`]) and orientation noise per axis (deg).
//! - [`Sensor::Isotropic`]: independent isotropic translation and rotation noise, the
//!   textbook model.
//!
//! On top of noise, a field distortion ([`Scenario::distortion_rms`], [`field::Field`])
//! adds a smooth systematic error: six plane waves of wavelength 300-1500 mm scaled to
//! the given 3D RMS over a 1 m cube around the working volume. It acts on each marker
//! (optical) or on the sensor's position, with half the field's curl as orientation
//! error (EM). Along a smooth hand motion ([`Motion::Smooth`], 10-60 deg/s) it makes
//! consecutive errors correlated, which independent draws never are.
//!
//! Catalogue constructors ([`Scenario::phantom_registration`],
//! [`Scenario::several_divots`], [`interleaved_tools`], ...) build the recordings that
//! one pivot cannot fit, and [`write`](mod@write) writes recordings as CSV tables, PLUS sequence
//! metafiles and NDI ToolBox exports.

#![deny(missing_docs)]

mod catalogue;
mod em;
pub mod field;
mod hand;
mod optical;
mod reference;
pub mod rot;
mod scenario;
mod schedule;
pub mod tools;
pub mod write;

pub use catalogue::{interleaved_tools, Interleaved};
pub use hand::Motion;
pub use reference::ReferenceSpec;
pub use rot::kabsch;
pub use scenario::{Camera, Scenario, Sensor};
pub use write::{write_csv, write_ndi_tools, write_ndi_tsv, write_plus_mha, NdiTool};

use nalgebra::{Matrix3, Vector3};

/// One simulated pose as the tracker reports it (tool -> tracker), or None when not
/// visible.
#[derive(Clone, Copy, Debug)]
pub struct SimPose {
    /// Seconds from the start of the recording.
    pub time: f64,
    /// Rotation, tool -> tracker.
    pub r: Matrix3<f64>,
    /// Translation (mm): the tool origin in the tracker frame.
    pub t: Vector3<f64>,
}

impl SimPose {
    /// Where the tool point `p` is in the tracker frame: `r * p + t`.
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.r * p + self.t
    }
}

/// A recording with its truth.
#[derive(Clone, Debug)]
pub struct Recording {
    /// Tool poses in time order; None where the tracker reported the tool missing.
    pub tool: Vec<Option<SimPose>>,
    /// The reference's poses (reference -> tracker) at its own rate and times, when a
    /// reference is simulated.
    pub reference: Option<Vec<Option<SimPose>>>,
    /// True tip in the tool frame.
    pub tip: Vector3<f64>,
    /// True pivot(s): in the tracker frame, or in the reference frame when `reference`
    /// is Some. One per divot visited.
    pub pivots: Vec<Vector3<f64>>,
    /// For each tool pose: Some(k) = tip in divot k at that moment, None = in transit /
    /// slipped / not pivoting.
    pub divot_of_pose: Vec<Option<usize>>,
    /// RMS (3D, over the tracker's working volume) of the systematic position error of
    /// the field distortion used (0 if none).
    pub distortion_rms: f64,
}

impl Recording {
    /// The reference pose a tracker pairs with a tool pose at `time`: the latest
    /// reference frame at or before it; `None` when that frame was missing, when there
    /// is none yet, or without a reference.
    pub fn reference_at(&self, time: f64) -> Option<SimPose> {
        let frames = self.reference.as_ref()?;
        let times = frame_times(frames);
        let k = times.partition_point(|&t| t <= time + 1e-9);
        k.checked_sub(1).and_then(|j| frames[j])
    }

    /// The time of every tool frame, the missing ones included.
    pub fn tool_times(&self) -> Vec<f64> {
        frame_times(&self.tool)
    }

    /// For every tool frame, the reference pose a tracker pairs with it (as
    /// [`Recording::reference_at`], in one pass over both streams); empty without a
    /// reference.
    pub fn paired_reference(&self) -> Vec<Option<SimPose>> {
        let Some(frames) = &self.reference else {
            return Vec::new();
        };
        let ref_times = frame_times(frames);
        let mut k = 0;
        self.tool_times()
            .iter()
            .map(|&t| {
                while k < ref_times.len() && ref_times[k] <= t + 1e-9 {
                    k += 1;
                }
                k.checked_sub(1).and_then(|j| frames[j])
            })
            .collect()
    }
}

/// The time of every frame of a regularly sampled stream: a missing frame carries none,
/// so it is interpolated from the frames seen around it (extrapolated at the ends).
pub fn frame_times(frames: &[Option<SimPose>]) -> Vec<f64> {
    let known: Vec<(usize, f64)> = frames
        .iter()
        .enumerate()
        .filter_map(|(i, f)| f.map(|p| (i, p.time)))
        .collect();
    let n = frames.len();
    match known.len() {
        0 => (0..n).map(|i| i as f64).collect(),
        1 => {
            let (i0, t0) = known[0];
            (0..n).map(|i| t0 + (i as f64 - i0 as f64)).collect()
        }
        _ => {
            let mut out = Vec::with_capacity(n);
            let mut seg = 0;
            for (i, f) in frames.iter().enumerate() {
                if let Some(p) = f {
                    out.push(p.time);
                    continue;
                }
                while seg + 2 < known.len() && known[seg + 1].0 < i {
                    seg += 1;
                }
                let (a, ta) = known[seg];
                let (b, tb) = known[seg + 1];
                out.push(ta + (tb - ta) * (i as f64 - a as f64) / (b as f64 - a as f64));
            }
            out
        }
    }
}
