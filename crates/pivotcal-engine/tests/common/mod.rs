//! Helpers shared by the engine's test binaries: the plain second implementation of the
//! one-step fit (pivotcal-testkit's oracle) on the engine's poses, and a source that
//! records how it is read.
#![allow(dead_code)]

use pivotcal_core::{Frame, Pose, Tool};
use pivotcal_engine::{Error, PoseSource, Poses, Records, ReferencePairing};
use pivotcal_testkit::oracle::{self, PlainPose};
use std::sync::Mutex;

/// A pose as the oracle's plain arrays.
pub fn plain<W: Frame>(p: &Pose<Tool, W>) -> PlainPose {
    let (r, t) = (p.rotation(), p.translation());
    PlainPose {
        r: [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[(i, j)])),
        t: [t.x, t.y, t.z],
    }
}

/// The oracle's one-step fit of `poses`.
pub fn one_step<W: Frame>(poses: &[Pose<Tool, W>]) -> oracle::Plain {
    oracle::one_step(&poses.iter().map(plain).collect::<Vec<_>>())
}

/// The largest difference between two 3-vectors' components.
pub fn max_diff(a: &nalgebra::Vector3<f64>, b: &[f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max)
}

/// Poses in memory behind a source that may say it is costly to read again, may split
/// into a fixed number of parts, and records every `parts(n)` call's `n`.
pub struct Counted {
    pub inner: Poses,
    pub cheap: bool,
    /// Split into this many parts whatever `n` asks (`None`: as asked), so that chunk
    /// boundaries are tested on a machine of any number of cores.
    pub split: Option<usize>,
    pub calls: Mutex<Vec<usize>>,
}

impl Counted {
    pub fn new(inner: Poses, cheap: bool, split: Option<usize>) -> Self {
        Counted {
            inner,
            cheap,
            split,
            calls: Mutex::new(Vec::new()),
        }
    }

    pub fn calls(&self) -> Vec<usize> {
        self.calls.lock().unwrap().clone()
    }
}

impl PoseSource for Counted {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn description(&self) -> String {
        self.inner.description()
    }
    fn units(&self) -> Option<&str> {
        self.inner.units()
    }
    fn pairing(&self) -> Option<ReferencePairing> {
        self.inner.pairing()
    }
    fn parts(&self, n: usize) -> Result<Vec<Records<'_>>, Error> {
        self.calls.lock().unwrap().push(n);
        self.inner.parts(self.split.unwrap_or(n))
    }
    fn cheap_to_reread(&self) -> bool {
        self.cheap
    }
}
