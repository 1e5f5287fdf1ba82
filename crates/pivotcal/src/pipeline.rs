//! The passes over a recording, in parallel over file chunks and in O(1) memory.
//!
//! Pass 1 reads every record, drops invalid rows and exact consecutive repeats, and
//! fills a streaming [`Accumulator`]; pass 2 (once the tip is known) visits the same used
//! poses again, e.g. for residuals. Each pass splits the file into as many chunks as there
//! are cores; the accumulators merge exactly. A repeat that straddles a chunk boundary is
//! caught by holding back each chunk's first pose until the previous chunk's last pose is
//! known.

use crate::error::CliResult;
use pivotcal_core::{Accumulator, Pose, Tool, Tracker};
use pivotcal_io::{PoseRecord, RecordIter, Recording};
use std::collections::BTreeMap;

/// Skip reason used for exact consecutive repeats.
pub const DUPLICATE: &str = "duplicate of the previous pose";

/// What pass 1 learned about a recording.
#[derive(Debug)]
pub struct Scan {
    /// Centred sums of the used poses.
    pub acc: Accumulator<Tracker>,
    /// Every record read.
    pub total: usize,
    /// Global indices of records read but not used, sorted.
    pub unused: Vec<usize>,
    /// Counts of unused records by reason.
    pub skipped: BTreeMap<String, usize>,
    /// Whether exact consecutive repeats are dropped.
    pub dedupe: bool,
    chunks: Vec<ChunkStart>,
}

#[derive(Debug, Clone)]
struct ChunkStart {
    offset: usize,
    prev_valid: Option<Pose<Tool, Tracker>>,
}

struct ChunkScan {
    acc: Accumulator<Tracker>,
    records: usize,
    unused: Vec<usize>,
    skipped: BTreeMap<String, usize>,
    first_valid: Option<(usize, Pose<Tool, Tracker>)>,
    last_valid: Option<Pose<Tool, Tracker>>,
}

fn threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .min(8)
}

fn scan_chunk(iter: RecordIter, dedupe: bool) -> CliResult<ChunkScan> {
    let mut s = ChunkScan {
        acc: Accumulator::new(),
        records: 0,
        unused: Vec::new(),
        skipped: BTreeMap::new(),
        first_valid: None,
        last_valid: None,
    };
    for rec in iter {
        let rec = rec?;
        s.records += 1;
        match rec.pose {
            Err(skip) => {
                s.unused.push(rec.index);
                *s.skipped.entry(skip.reason).or_default() += 1;
            }
            Ok(pose) => {
                if dedupe && s.last_valid.is_some_and(|l| pose.is_exact_repeat_of(&l)) {
                    s.unused.push(rec.index);
                    *s.skipped.entry(DUPLICATE.to_string()).or_default() += 1;
                } else if s.first_valid.is_none() {
                    s.first_valid = Some((rec.index, pose));
                } else {
                    s.acc.add(&pose);
                }
                s.last_valid = Some(pose);
            }
        }
    }
    Ok(s)
}

/// Pass 1: reads the whole recording.
pub fn scan(recording: &Recording, dedupe: bool) -> CliResult<Scan> {
    let parts = recording.chunks(threads())?;
    let results: Vec<CliResult<ChunkScan>> = std::thread::scope(|scope| {
        let handles: Vec<_> = parts
            .into_iter()
            .map(|it| scope.spawn(move || scan_chunk(it, dedupe)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("reader thread panicked"))
            .collect()
    });
    let mut out = Scan {
        acc: Accumulator::new(),
        total: 0,
        unused: Vec::new(),
        skipped: BTreeMap::new(),
        dedupe,
        chunks: Vec::new(),
    };
    let mut prev_valid: Option<Pose<Tool, Tracker>> = None;
    for r in results {
        let c = r?;
        out.chunks.push(ChunkStart {
            offset: out.total,
            prev_valid,
        });
        let mut unused = c.unused;
        if let Some((i, p)) = c.first_valid {
            if dedupe && prev_valid.is_some_and(|l| p.is_exact_repeat_of(&l)) {
                unused.push(i);
                *out.skipped.entry(DUPLICATE.to_string()).or_default() += 1;
            } else {
                out.acc.add(&p);
            }
        }
        out.acc.merge(&c.acc);
        unused.sort_unstable();
        out.unused.extend(unused.into_iter().map(|i| i + out.total));
        for (k, v) in c.skipped {
            *out.skipped.entry(k).or_default() += v;
        }
        out.total += c.records;
        if c.last_valid.is_some() {
            prev_valid = c.last_valid;
        }
    }
    Ok(out)
}

/// Pass 2 in parallel: calls `visit(state, global_index, pose)` for every used pose, one
/// state per chunk (returned in input order, for the caller to merge).
pub fn for_each_used<S: Send>(
    recording: &Recording,
    scan: &Scan,
    make: impl Fn() -> S + Sync,
    visit: impl Fn(&mut S, usize, &Pose<Tool, Tracker>) + Sync,
) -> CliResult<Vec<S>> {
    let parts = recording.chunks(threads())?;
    if parts.len() != scan.chunks.len() {
        // The split must be the one pass 1 saw; fall back to one sequential pass.
        let mut state = make();
        for_each_record(recording, scan, |idx, _, pose| {
            if let Some(p) = pose {
                visit(&mut state, idx, p);
            }
            Ok(())
        })?;
        return Ok(vec![state]);
    }
    let make = &make;
    let visit = &visit;
    let dedupe = scan.dedupe;
    let results: Vec<CliResult<S>> = std::thread::scope(|scope| {
        let handles: Vec<_> = parts
            .into_iter()
            .zip(scan.chunks.iter().cloned())
            .map(|(it, start)| {
                scope.spawn(move || {
                    let mut state = make();
                    let mut last = start.prev_valid;
                    for rec in it {
                        let rec = rec?;
                        if let Ok(pose) = rec.pose {
                            if !(dedupe && last.is_some_and(|l| pose.is_exact_repeat_of(&l))) {
                                visit(&mut state, start.offset + rec.index, &pose);
                            }
                            last = Some(pose);
                        }
                    }
                    Ok(state)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("reader thread panicked"))
            .collect()
    });
    results.into_iter().collect()
}

/// Sequential pass over every record in input order: `visit(global_index, record,
/// used_pose)`, where `used_pose` is `None` for records not used.
pub fn for_each_record(
    recording: &Recording,
    scan: &Scan,
    mut visit: impl FnMut(usize, &PoseRecord, Option<&Pose<Tool, Tracker>>) -> CliResult<()>,
) -> CliResult<()> {
    let mut last: Option<Pose<Tool, Tracker>> = None;
    for (i, rec) in recording.records()?.enumerate() {
        let rec = rec?;
        let used = match &rec.pose {
            Ok(pose) => {
                let dup = scan.dedupe && last.is_some_and(|l| pose.is_exact_repeat_of(&l));
                last = Some(*pose);
                (!dup).then_some(pose)
            }
            Err(_) => None,
        };
        visit(i, &rec, used)?;
    }
    Ok(())
}
