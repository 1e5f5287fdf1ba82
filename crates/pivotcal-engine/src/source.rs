//! Where poses come from: a recording on disk (read twice, in parallel chunks) or poses
//! in memory (a live session's, a script's).

use crate::Error;
use pivotcal_core::{Pose, Reference, Tool, Tracker};
use pivotcal_io::{PoseRecord, ReadError, ReadOptions, Recording};
use serde::Serialize;

/// Records in input order; `index` restarts at 0 in each part of [`PoseSource::parts`].
pub type Records<'a> = Box<dyn Iterator<Item = Result<PoseRecord, ReadError>> + Send + 'a>;

/// A re-readable source of pose records: the calibration reads it once to solve, and
/// again for the residuals (or keeps a binary copy of the used poses in between).
///
/// How to add one: implement the five required methods (`name`, `description`,
/// `units`, `pairing`, `parts`); [`PoseSource::parts`] may return a single part when the
/// source cannot be split, and `cheap_to_reread` says whether the second pass may read
/// the source again instead of a binary copy.
pub trait PoseSource: Sync {
    /// The input as the user named it (file path, `-`, a live URL), for messages.
    fn name(&self) -> &str;
    /// How it was read (`"table"`, `"PLUS sequence file"`, `"live"`), for the result.
    fn description(&self) -> String;
    /// The length unit, where the source states it.
    fn units(&self) -> Option<&str>;
    /// How tool poses were paired with the reference's, when the records carry one.
    fn pairing(&self) -> Option<ReferencePairing>;
    /// The records split into at most `n` consecutive parts, in order.
    fn parts(&self, n: usize) -> Result<Vec<Records<'_>>, Error>;
    /// Whether reading again costs about as much as keeping a copy: then no binary
    /// copy of the used poses is made between the passes.
    fn cheap_to_reread(&self) -> bool {
        false
    }
}

/// The rule by which each tool pose was given a reference pose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[non_exhaustive]
pub enum PairingRule {
    /// Both poses come from the same frame (row) of a file: no time gap is bridged.
    #[serde(rename = "same frame (row) of the file")]
    SameRow,
    /// The reference's pose at the tool pose's time in the same stream: the one of the
    /// same time, or the two around it interpolated, each within a time limit (the
    /// latest within it when the reference stopped).
    #[serde(rename = "reference pose at the tool pose's time in the same stream")]
    AtToolTime,
}

/// How tool poses were paired with a moving reference's poses.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReferencePairing {
    /// The reference's name in the source.
    pub reference: String,
    /// The rule.
    pub rule: PairingRule,
    /// The largest time gap allowed (seconds), for [`PairingRule::AtToolTime`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_gap_s: Option<f64>,
    /// The largest time gap between paired poses actually used (seconds).
    pub largest_gap_s: f64,
}

/// A recording file opened for calibration, with the name the user gave it.
#[derive(Debug)]
pub struct FileSource {
    recording: Recording,
    name: String,
    reference: Option<String>,
}

impl FileSource {
    /// Opens a recording (`-` for stdin) and reads its header.
    pub fn open(path: &str, read: &ReadOptions) -> Result<Self, Error> {
        Ok(FileSource {
            recording: Recording::open(path, read)?,
            name: path.to_string(),
            reference: read.reference.clone(),
        })
    }

    /// The opened recording (format, units, whether it has times).
    pub fn recording(&self) -> &Recording {
        &self.recording
    }
}

impl PoseSource for FileSource {
    fn name(&self) -> &str {
        &self.name
    }

    fn description(&self) -> String {
        self.recording.info().description.clone()
    }

    fn units(&self) -> Option<&str> {
        self.recording.info().units.as_deref()
    }

    fn pairing(&self) -> Option<ReferencePairing> {
        self.reference.as_ref().map(|name| ReferencePairing {
            reference: name.clone(),
            rule: PairingRule::SameRow,
            max_gap_s: None,
            largest_gap_s: 0.0,
        })
    }

    fn parts(&self, n: usize) -> Result<Vec<Records<'_>>, Error> {
        Ok(self
            .recording
            .chunks(n)?
            .into_iter()
            .map(|it| it as Records<'_>)
            .collect())
    }
}

/// Poses in memory, as records (a tool pose, or why there is none, and the reference's
/// pose when one is paired).
#[derive(Clone, Debug, Default)]
pub struct Poses {
    name: String,
    description: String,
    units: Option<String>,
    pairing: Option<ReferencePairing>,
    records: Vec<PoseRecord>,
}

impl Poses {
    /// Tool poses in the tracker frame, all usable.
    pub fn new(name: &str, poses: &[Pose<Tool, Tracker>]) -> Self {
        let mut p = Poses::empty(name, "poses in memory");
        for pose in poses {
            p.push(None, Ok(*pose), None);
        }
        p
    }

    /// An empty set that records are pushed to as they arrive.
    pub fn empty(name: &str, description: &str) -> Self {
        Poses {
            name: name.to_string(),
            description: description.to_string(),
            ..Poses::default()
        }
    }

    /// States the length unit.
    pub fn with_units(mut self, units: Option<String>) -> Self {
        self.units = units;
        self
    }

    /// States how the reference poses were paired (required for a calibration in the
    /// reference's frame to say so in its result).
    pub fn set_pairing(&mut self, pairing: Option<ReferencePairing>) {
        self.pairing = pairing;
    }

    /// Appends one record: a tool pose in the tracker frame or why there is none, its
    /// time, and the paired reference pose.
    pub fn push(
        &mut self,
        time: Option<f64>,
        pose: Result<Pose<Tool, Tracker>, pivotcal_core::SkipReason>,
        reference: Option<Result<Pose<Reference, Tracker>, pivotcal_core::SkipReason>>,
    ) {
        let index = self.records.len();
        self.records.push(PoseRecord {
            index,
            line: index + 1,
            time,
            pose,
            reference,
        });
    }

    /// The records so far.
    pub fn records(&self) -> &[PoseRecord] {
        &self.records
    }

    /// Records held.
    pub fn len(&self) -> usize {
        self.records.len()
    }

    /// Whether no record is held.
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }
}

impl PoseSource for Poses {
    fn name(&self) -> &str {
        &self.name
    }

    fn description(&self) -> String {
        self.description.clone()
    }

    fn units(&self) -> Option<&str> {
        self.units.as_deref()
    }

    fn pairing(&self) -> Option<ReferencePairing> {
        self.pairing.clone()
    }

    fn parts(&self, n: usize) -> Result<Vec<Records<'_>>, Error> {
        Ok(parts_in_memory(self.records.len(), n, |i, index| {
            PoseRecord {
                index,
                ..self.records[i].clone()
            }
        }))
    }

    fn cheap_to_reread(&self) -> bool {
        true
    }
}

/// The parts of [`PoseSource::parts`] for `len` records in memory: at most `n` (at
/// least one) consecutive runs of about equal length, record `i` of the whole made by
/// `record(i, index)` with `index` its place in its part.
pub fn parts_in_memory<'a>(
    len: usize,
    n: usize,
    record: impl Fn(usize, usize) -> PoseRecord + Copy + Send + 'a,
) -> Vec<Records<'a>> {
    let n = n.clamp(1, len.max(1));
    (0..n)
        .map(|k| {
            let (a, b) = (len * k / n, len * (k + 1) / n);
            Box::new((a..b).map(move |i| Ok(record(i, i - a)))) as Records<'a>
        })
        .collect()
}

/// A recording named by the caller: a file to open, or poses in memory.
#[derive(Clone, Debug)]
pub enum Input {
    /// A file (or `-` for stdin, a directory of matrix files) with its read options.
    File {
        /// The path as the user named it.
        path: String,
        /// How to read it.
        read: ReadOptions,
    },
    /// Poses in memory.
    Memory(Poses),
}

impl Input {
    /// Opens it (a file is read as far as its header).
    pub fn open(&self) -> Result<Opened<'_>, Error> {
        Ok(match self {
            Input::File { path, read } => Opened::File(Box::new(FileSource::open(path, read)?)),
            Input::Memory(p) => Opened::Memory(p),
        })
    }
}

/// An opened [`Input`].
#[derive(Debug)]
pub enum Opened<'a> {
    /// A file.
    File(Box<FileSource>),
    /// Poses in memory.
    Memory(&'a Poses),
}

impl Opened<'_> {
    /// The source to read.
    pub fn source(&self) -> &dyn PoseSource {
        match self {
            Opened::File(r) => r.as_ref(),
            Opened::Memory(p) => *p,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Poses of 10 records split 1, 3, 10 and 20 ways (and 0, read as 1): the parts
    /// hold the records in order, once each, in at most `n` runs whose lengths differ by
    /// at most one, and each part counts its records from 0.
    #[test]
    fn parts_in_memory_cover_the_records_once_in_order() {
        let poses: Vec<Pose<Tool, Tracker>> = (0..10)
            .map(|i| {
                Pose::new(
                    nalgebra::Matrix3::identity(),
                    nalgebra::Vector3::new(i as f64, 0.0, 0.0),
                )
                .unwrap()
            })
            .collect();
        let source = Poses::new("mem", &poses);
        for (n, runs) in [(0, 1), (1, 1), (3, 3), (10, 10), (20, 10)] {
            let parts = source.parts(n).unwrap();
            assert_eq!(parts.len(), runs, "n = {n}");
            let mut lens = Vec::new();
            let mut xs = Vec::new();
            for part in parts {
                let records: Vec<PoseRecord> = part.map(Result::unwrap).collect();
                lens.push(records.len());
                for (k, r) in records.iter().enumerate() {
                    assert_eq!(r.index, k, "n = {n}");
                    xs.push(r.pose.as_ref().unwrap().translation().x);
                }
            }
            assert_eq!(xs, (0..10).map(f64::from).collect::<Vec<_>>(), "n = {n}");
            let (lo, hi) = (lens.iter().min().unwrap(), lens.iter().max().unwrap());
            assert!(hi - lo <= 1, "n = {n}: {lens:?}");
        }
        let empty = Poses::empty("mem", "nothing");
        let parts = empty.parts(4).unwrap();
        assert_eq!(parts.len(), 1);
        assert_eq!(parts.into_iter().map(Iterator::count).sum::<usize>(), 0);
    }
}
