//! The passes over a recording, in parallel over file chunks and in O(1) memory.
//!
//! Pass 1 reads every record, drops invalid rows and exact consecutive repeats, and
//! fills a streaming [`Accumulator`]. Text parsing is the expensive part, so pass 1 also
//! spools each used pose in binary (12 f64 and its index, 104 bytes) to an unnamed
//! temporary file; pass 2 (once the tip is known: residuals, robust checks) reads that
//! spool instead of parsing the text again. The spool lives in the page cache and on
//! disk, not in the process's memory, so memory stays O(1) whatever the number of poses.
//!
//! Each pass splits the input into as many chunks as there are cores; the accumulators
//! merge exactly. A repeat that straddles a chunk boundary is caught by holding back each
//! chunk's first pose until the previous chunk's last pose is known.

use crate::source::{PoseSource, Records};
use crate::Error;
use nalgebra::{Matrix3, Vector3};
use pivotcal_core::{Accumulator, Batch, Frame, Pose, Reference, SkipReason, Tool, Tracker};
use pivotcal_io::PoseRecord;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};

const SPOOL_RECORD: usize = 8 + 12 * 8;

/// The frame a pass calibrates in, and how to get a pose in it from a record: the
/// tracker frame as read, or a moving reference's frame
/// (`inverse(ReferenceToTracker) * ToolToTracker`, frame by frame).
pub trait Select: Frame {
    /// The tool's pose in this frame, or why the record holds none.
    fn select(rec: &PoseRecord) -> Result<Pose<Tool, Self>, SkipReason>;

    /// The same, consuming the record (no copy of the pose on the hot path of pass 1).
    fn take(rec: PoseRecord) -> Result<Pose<Tool, Self>, SkipReason> {
        Self::select(&rec)
    }
}

impl Select for Tracker {
    #[inline]
    fn select(rec: &PoseRecord) -> Result<Pose<Tool, Tracker>, SkipReason> {
        rec.pose.clone()
    }

    #[inline]
    fn take(rec: PoseRecord) -> Result<Pose<Tool, Tracker>, SkipReason> {
        rec.pose
    }
}

impl Select for Reference {
    #[inline]
    fn select(rec: &PoseRecord) -> Result<Pose<Tool, Reference>, SkipReason> {
        rec.relative()
            .unwrap_or(Err(SkipReason::NoReference { reference: None }))
    }
}

/// What pass 1 learned about a recording.
#[derive(Debug)]
pub struct Scan<W: Frame = Tracker> {
    /// Centred sums of the used poses.
    pub acc: Accumulator<W>,
    /// Every record read.
    pub total: usize,
    /// Global indices of records read but not used, sorted.
    pub unused: Vec<usize>,
    /// Counts of unused records by reason.
    pub skipped: BTreeMap<SkipReason, usize>,
    /// Whether exact consecutive repeats are dropped.
    pub dedupe: bool,
    /// The times of the first and the last record that carry one (seconds).
    pub time_span: Option<(f64, f64)>,
    /// Records that carry a time (counted by [`scan_timed`] only).
    pub timed: usize,
    /// `(global index, time)` of some of the records that carry one, in input order:
    /// every one in a short recording, every `2^k`-th of each chunk in a long one (at
    /// most [`TIME_SAMPLES`] per chunk), with each chunk's last. Enough to place the
    /// columns of a plot over time.
    pub times: Vec<(usize, f64)>,
    chunks: Vec<ChunkSpool>,
}

/// The most time samples a chunk keeps (see [`Scan::times`]).
pub const TIME_SAMPLES: usize = 4096;

/// A chunk's time samples: records whose local index is a multiple of `stride` (a power
/// of two, doubled, and every other sample dropped, whenever [`TIME_SAMPLES`] are held).
#[derive(Debug)]
pub(crate) struct TimeSamples {
    mask: usize,
    samples: Vec<(usize, f64)>,
    last: Option<(usize, f64)>,
    timed: usize,
}

impl TimeSamples {
    fn new() -> Self {
        TimeSamples {
            mask: 0,
            samples: Vec::new(),
            last: None,
            timed: 0,
        }
    }

    #[inline]
    pub(crate) fn add(&mut self, index: usize, time: f64) {
        self.timed += 1;
        self.last = Some((index, time));
        if index & self.mask == 0 {
            self.samples.push((index, time));
            if self.samples.len() >= TIME_SAMPLES {
                let stride = 2 * (self.mask + 1);
                self.samples.retain(|(i, _)| i % stride == 0);
                self.mask = stride - 1;
            }
        }
    }
}

/// The binary copy of one chunk's used poses.
#[derive(Debug)]
struct ChunkSpool {
    /// Global index of the chunk's first record.
    offset: usize,
    /// The spool file (None if no temporary file could be made: pass 2 then re-reads).
    file: Option<File>,
    /// Poses in the spool.
    count: usize,
    /// The first spooled pose turned out to repeat the previous chunk's last pose.
    skip_first: bool,
    /// The records' checksums added up as they were written; pass 2 adds them up
    /// again as it reads, and refuses a spool whose sum differs.
    sum: u64,
}

struct ChunkScan<W: Frame> {
    acc: Accumulator<W>,
    records: usize,
    unused: Vec<usize>,
    skipped: BTreeMap<SkipReason, usize>,
    first_valid: Option<(usize, Pose<Tool, W>)>,
    last_valid: Option<Pose<Tool, W>>,
    spool: Option<File>,
    spooled: usize,
    sum: u64,
    first_time: Option<f64>,
    last_time: Option<f64>,
}

fn threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .min(8)
}

/// Writes a pose's index, rotation (column-major) and translation as little-endian bits.
/// From the matrices' contiguous slices: a strided element iterator here cost more than
/// the rest of the spool write (callgrind, 1M poses).
/// Returns the record's checksum term (see [`ChunkSpool::sum`]).
#[inline]
fn encode<W: Frame>(index: usize, pose: &Pose<Tool, W>, out: &mut [u8; SPOOL_RECORD]) -> u64 {
    out[..8].copy_from_slice(&(index as u64).to_le_bytes());
    let values = pose.rotation().as_slice().iter();
    let values = values.chain(pose.translation().as_slice());
    for (slot, v) in out[8..].chunks_exact_mut(8).zip(values) {
        slot.copy_from_slice(&v.to_le_bytes());
    }
    checksum(out)
}

/// A record's words summed, each rotated by its place, so that a word changed, or two
/// words swapped, changes the sum.
#[inline]
fn checksum(buf: &[u8; SPOOL_RECORD]) -> u64 {
    let mut sum = 0u64;
    for (k, w) in buf.chunks_exact(8).enumerate() {
        let w = u64::from_le_bytes(w.try_into().expect("8 bytes"));
        sum = sum.wrapping_add(w.rotate_left(5 * k as u32));
    }
    sum
}

/// The index and the pose of a record, and its checksum term. The bits are those of a
/// pose validated when it was read in pass 1; the spool's checksum, not a second
/// validation, guards them (a spool is a file, and the type promises a rotation).
#[inline]
fn decode<W: Frame>(buf: &[u8; SPOOL_RECORD]) -> (usize, Pose<Tool, W>, u64) {
    let index = u64::from_le_bytes(buf[..8].try_into().expect("8 bytes")) as usize;
    let mut v = [0.0f64; 12];
    for (x, bytes) in v.iter_mut().zip(buf[8..].chunks_exact(8)) {
        *x = f64::from_le_bytes(bytes.try_into().expect("8 bytes"));
    }
    let r = Matrix3::from_column_slice(&v[..9]);
    let t = Vector3::new(v[9], v[10], v[11]);
    (index, Pose::from_checked_bits(r, t), checksum(buf))
}

/// Spool records written and read at a time (about 1 MiB): whole blocks through one
/// system call each, the records encoded and decoded in place, without a buffered
/// stream's copy and bookkeeping per record.
const SPOOL_BLOCK: usize = 10_000;

/// Pass 1's spool file and the block of records not yet written to it.
struct SpoolWriter {
    file: File,
    block: Vec<u8>,
    len: usize,
}

impl SpoolWriter {
    fn new(file: File) -> Self {
        SpoolWriter {
            file,
            block: vec![0u8; SPOOL_BLOCK * SPOOL_RECORD],
            len: 0,
        }
    }

    /// Appends a pose; returns its checksum term.
    #[inline]
    fn push<W: Frame>(&mut self, index: usize, pose: &Pose<Tool, W>) -> std::io::Result<u64> {
        if self.len == self.block.len() {
            self.file.write_all(&self.block)?;
            self.len = 0;
        }
        let out: &mut [u8; SPOOL_RECORD] = (&mut self.block[self.len..self.len + SPOOL_RECORD])
            .try_into()
            .expect("a record's bytes");
        self.len += SPOOL_RECORD;
        Ok(encode(index, pose, out))
    }

    /// Writes what is left and returns the file, positioned at its start for pass 2.
    fn finish(mut self) -> std::io::Result<File> {
        self.file.write_all(&self.block[..self.len])?;
        self.file.seek(SeekFrom::Start(0))?;
        Ok(self.file)
    }
}

fn spool_error(e: std::io::Error) -> Error {
    Error::Spool(e)
}

// Inlined into each of its two callers, as it was into the one it had: the pass's
// loop is the hot path of a plain calibration.
#[inline(always)]
fn scan_chunk<W: Select>(
    iter: Records<'_>,
    dedupe: bool,
    spool: bool,
) -> Result<ChunkScan<W>, Error> {
    let mut writer = spool
        .then(|| tempfile::tempfile().ok())
        .flatten()
        .map(SpoolWriter::new);
    let mut s = ChunkScan {
        acc: Accumulator::new(),
        records: 0,
        unused: Vec::new(),
        skipped: BTreeMap::new(),
        first_valid: None,
        last_valid: None,
        spool: None,
        spooled: 0,
        sum: 0,
        first_time: None,
        last_time: None,
    };
    let mut batch = Batch::new();
    for rec in iter {
        let rec = rec?;
        s.records += 1;
        if rec.time.is_some() {
            s.first_time = s.first_time.or(rec.time);
            s.last_time = rec.time;
        }
        let index = rec.index;
        match W::take(rec) {
            Err(skip) => {
                s.unused.push(index);
                *s.skipped.entry(skip).or_default() += 1;
            }
            Ok(pose) => {
                if dedupe && s.last_valid.is_some_and(|l| pose.is_exact_repeat_of(&l)) {
                    s.unused.push(index);
                    *s.skipped.entry(SkipReason::Duplicate).or_default() += 1;
                } else {
                    if s.first_valid.is_none() {
                        s.first_valid = Some((index, pose));
                    } else if batch.add(&pose) {
                        s.acc.flush(&mut batch);
                    }
                    if let Some(w) = writer.as_mut() {
                        s.sum = s
                            .sum
                            .wrapping_add(w.push(index, &pose).map_err(spool_error)?);
                        s.spooled += 1;
                    }
                }
                s.last_valid = Some(pose);
            }
        }
    }
    s.acc.flush(&mut batch);
    if let Some(w) = writer {
        s.spool = Some(w.finish().map_err(spool_error)?);
    }
    Ok(s)
}

/// A chunk's empty time samples (for the report data's tests).
#[cfg(test)]
pub(crate) fn tests_time_samples() -> TimeSamples {
    TimeSamples::new()
}

/// A chunk's time samples as pass 1 keeps them, at global indices.
#[cfg(test)]
pub(crate) fn tests_finish_samples(t: TimeSamples, offset: usize) -> Vec<(usize, f64)> {
    let mut out = Vec::new();
    finish_samples(&t, offset, &mut out);
    out
}

/// Appends a chunk's samples (and its last timed record) at global indices.
fn finish_samples(t: &TimeSamples, offset: usize, out: &mut Vec<(usize, f64)>) {
    out.extend(t.samples.iter().map(|&(i, time)| (i + offset, time)));
    if let Some((i, time)) = t.last {
        if t.samples.last().map(|s| s.0) != Some(i) {
            out.push((i + offset, time));
        }
    }
}

/// Pass 1 in frame `W`: reads the whole recording.
pub fn scan<W: Select>(source: &dyn PoseSource, dedupe: bool) -> Result<Scan<W>, Error> {
    scan_in::<W, false>(source, dedupe)
}

/// Pass 1, also keeping the samples of the records' times a report's plots over time
/// need ([`Scan::times`], [`Scan::timed`]; left empty by [`scan`], whose loop stays as
/// it was).
pub fn scan_timed<W: Select>(source: &dyn PoseSource, dedupe: bool) -> Result<Scan<W>, Error> {
    scan_in::<W, true>(source, dedupe)
}

fn scan_in<W: Select, const TIMES: bool>(
    source: &dyn PoseSource,
    dedupe: bool,
) -> Result<Scan<W>, Error> {
    // Poses in memory are read in one part: threads cost more than they save there
    // (the accuracy validation runs a million small calibrations).
    let spool = !source.cheap_to_reread();
    let parts = source.parts(if spool { threads() } else { 1 })?;
    type Part<W> = (Result<ChunkScan<W>, Error>, TimeSamples);
    let results: Vec<Part<W>> = on_threads(
        parts,
        |it| {
            let mut samples = TimeSamples::new();
            if !TIMES {
                return (scan_chunk::<W>(it, dedupe, spool), samples);
            }
            // The times seen on the way, outside the plain pass's loop.
            let scanned = {
                let it: Records<'_> = Box::new(it.inspect(|r| {
                    if let Ok(PoseRecord {
                        time: Some(t),
                        index,
                        ..
                    }) = r
                    {
                        samples.add(*index, *t);
                    }
                }));
                scan_chunk::<W>(it, dedupe, spool)
            };
            (scanned, samples)
        },
        "reader thread panicked",
    );
    let mut out = Scan {
        acc: Accumulator::new(),
        total: 0,
        unused: Vec::new(),
        skipped: BTreeMap::new(),
        dedupe,
        time_span: None,
        timed: 0,
        times: Vec::new(),
        chunks: Vec::new(),
    };
    let mut prev_valid: Option<Pose<Tool, W>> = None;
    for (r, samples) in results {
        let c = r?;
        let mut unused = c.unused;
        let mut skip_first = false;
        if let Some((i, p)) = c.first_valid {
            if dedupe && prev_valid.is_some_and(|l| p.is_exact_repeat_of(&l)) {
                unused.push(i);
                *out.skipped.entry(SkipReason::Duplicate).or_default() += 1;
                skip_first = true;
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
        out.chunks.push(ChunkSpool {
            offset: out.total,
            file: c.spool,
            count: c.spooled,
            skip_first,
            sum: c.sum,
        });
        finish_samples(&samples, out.total, &mut out.times);
        out.timed += samples.timed;
        out.total += c.records;
        if let (Some(first), Some(last)) = (c.first_time, c.last_time) {
            out.time_span = Some(match out.time_span {
                Some((a, _)) => (a, last),
                None => (first, last),
            });
        }
        if c.last_valid.is_some() {
            prev_valid = c.last_valid;
        }
    }
    Ok(out)
}

/// Pass 2 in parallel: calls `visit(state, global_index, pose)` for every used pose, one
/// state per chunk (returned in input order, for the caller to merge). Reads the spool
/// of pass 1; re-reads the input only if no spool could be written.
pub fn for_each_used<S: Send, W: Select>(
    source: &dyn PoseSource,
    scan: &Scan<W>,
    make: impl Fn() -> S + Sync,
    visit: impl Fn(&mut S, usize, &Pose<Tool, W>) + Sync,
) -> Result<Vec<S>, Error> {
    if scan.chunks.iter().any(|c| c.file.is_none()) {
        let mut state = make();
        for_each_record::<W, Error>(source, scan.dedupe, |idx, _, pose| {
            if let Some(p) = pose {
                visit(&mut state, idx, p);
            }
            Ok(())
        })?;
        return Ok(vec![state]);
    }
    let read_chunk = |chunk: &ChunkSpool| -> Result<S, Error> {
        let mut state = make();
        let file = chunk.file.as_ref().expect("checked above");
        let mut reader = file;
        reader.seek(SeekFrom::Start(0)).map_err(spool_error)?;
        let mut block = vec![0u8; SPOOL_BLOCK * SPOOL_RECORD];
        let mut sum = 0u64;
        let mut k = 0;
        while k < chunk.count {
            let records = (chunk.count - k).min(SPOOL_BLOCK);
            let bytes = &mut block[..records * SPOOL_RECORD];
            reader.read_exact(bytes).map_err(spool_error)?;
            for buf in bytes.chunks_exact(SPOOL_RECORD) {
                let buf: &[u8; SPOOL_RECORD] = buf.try_into().expect("a record's bytes");
                let (local, pose, term) = decode(buf);
                sum = sum.wrapping_add(term);
                if !(k == 0 && chunk.skip_first) {
                    visit(&mut state, chunk.offset + local, &pose);
                }
                k += 1;
            }
        }
        if sum != chunk.sum {
            return Err(spool_error(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                "the binary copy of the poses changed between the passes",
            )));
        }
        Ok(state)
    };
    let chunks: Vec<&ChunkSpool> = scan.chunks.iter().collect();
    on_threads(chunks, read_chunk, "spool reader thread panicked")
        .into_iter()
        .collect()
}

/// `work` on each item, on a thread of its own when there are several. A single item
/// (a small file, poses in memory) runs on the calling thread: a new thread waits for a
/// core, milliseconds on a loaded machine, which dwarfs a small file's microseconds.
fn on_threads<I: Send, T: Send>(items: Vec<I>, work: impl Fn(I) -> T + Sync, what: &str) -> Vec<T> {
    if items.len() <= 1 {
        return items.into_iter().map(work).collect();
    }
    let work = &work;
    std::thread::scope(|scope| {
        let handles: Vec<_> = items
            .into_iter()
            .map(|it| scope.spawn(move || work(it)))
            .collect();
        handles.into_iter().map(|h| h.join().expect(what)).collect()
    })
}

/// Sequential pass over every record in input order: `visit(global_index, record,
/// used_pose)`, where `used_pose` is `None` for records not used.
pub fn for_each_record<W: Select, E: From<Error>>(
    source: &dyn PoseSource,
    dedupe: bool,
    mut visit: impl FnMut(usize, &PoseRecord, Option<&Pose<Tool, W>>) -> Result<(), E>,
) -> Result<(), E> {
    let mut last: Option<Pose<Tool, W>> = None;
    let mut index = 0;
    for part in source.parts(1).map_err(E::from)? {
        for rec in part {
            let rec = rec.map_err(|e| E::from(Error::Read(e)))?;
            let selected = W::select(&rec);
            let used = match &selected {
                Ok(pose) => {
                    let dup = dedupe && last.is_some_and(|l| pose.is_exact_repeat_of(&l));
                    last = Some(*pose);
                    (!dup).then_some(pose)
                }
                Err(_) => None,
            };
            visit(index, &rec, used)?;
            index += 1;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use pivotcal_core::Simulation;

    /// Two blocks and a bit of spool, written by pass 1's writer, read back by pass 2
    /// in order with every index and bit, and the first record left out when it was a
    /// repeat; a record changed on disk is refused.
    #[test]
    fn the_spool_crosses_its_blocks() {
        let poses = Simulation {
            poses: 2 * SPOOL_BLOCK + 3,
            ..Simulation::default()
        }
        .generate::<Tracker>()
        .poses;
        let mut w = SpoolWriter::new(tempfile::tempfile().unwrap());
        let mut sum = 0u64;
        for (i, p) in poses.iter().enumerate() {
            sum = sum.wrapping_add(w.push(3 * i, p).unwrap());
        }
        let file = w.finish().unwrap();
        let mut scan = Scan::<Tracker> {
            acc: Accumulator::new(),
            total: 3 * poses.len(),
            unused: Vec::new(),
            skipped: BTreeMap::new(),
            dedupe: true,
            time_span: None,
            timed: 0,
            times: Vec::new(),
            chunks: vec![ChunkSpool {
                offset: 100,
                file: Some(file),
                count: poses.len(),
                skip_first: true,
                sum,
            }],
        };
        let source = crate::source::Poses::new("unused", &[]);
        let seen = for_each_used(&source, &scan, Vec::new, |v, i, p| v.push((i, *p))).unwrap();
        let seen = &seen[0];
        assert_eq!(seen.len(), poses.len() - 1);
        for (k, (i, p)) in seen.iter().enumerate() {
            assert_eq!(*i, 100 + 3 * (k + 1));
            assert_eq!(p.rotation(), poses[k + 1].rotation());
            assert_eq!(p.translation(), poses[k + 1].translation());
        }
        // One byte of the last block changed on disk.
        let f = scan.chunks[0].file.as_mut().unwrap();
        let at = (2 * SPOOL_BLOCK + 1) * SPOOL_RECORD + 30;
        f.seek(SeekFrom::Start(at as u64)).unwrap();
        let mut b = [0u8; 1];
        f.read_exact(&mut b).unwrap();
        f.seek(SeekFrom::Start(at as u64)).unwrap();
        f.write_all(&[b[0] ^ 4]).unwrap();
        let err = for_each_used(&source, &scan, || (), |_, _, _| ()).unwrap_err();
        assert!(
            err.to_string().contains("changed between the passes"),
            "{err}"
        );
    }

    /// Time samples of a chunk longer than [`TIME_SAMPLES`] records: every record's
    /// index is a multiple of one power of two, that stride halving the count each time
    /// the samples fill up (4096 records every one, 8190 every second, 10000 every
    /// fourth), and the chunk's last record kept beside them.
    #[test]
    fn time_samples_keep_one_stride() {
        for (records, stride) in [(4095, 1), (8000, 2), (10_000, 4), (20_000, 8)] {
            let mut t = TimeSamples::new();
            for i in 0..records {
                t.add(i, i as f64 * 0.5);
            }
            let kept: Vec<usize> = t.samples.iter().map(|s| s.0).collect();
            let expected: Vec<usize> = (0..records).step_by(stride).collect();
            assert_eq!(kept, expected, "{records} records");
            assert_eq!(t.timed, records);
            assert_eq!(t.last, Some((records - 1, (records - 1) as f64 * 0.5)));
        }
    }

    /// A spooled pose reads back with its index and the exact bits it was written with.
    #[test]
    fn the_spool_keeps_every_bit() {
        let rec = Simulation::default().generate::<Tracker>();
        let mut buf = [0u8; SPOOL_RECORD];
        for (i, pose) in rec.poses.iter().enumerate() {
            let written = encode(i * 7919, pose, &mut buf);
            let (index, back, read) = decode::<Tracker>(&buf);
            assert_eq!(index, i * 7919);
            assert_eq!(read, written);
            // One bit flipped anywhere changes the checksum.
            for bit in [0, 63, 64 * 5 + 17, 64 * 12 + 63] {
                let mut bad = buf;
                bad[bit / 8] ^= 1 << (bit % 8);
                assert_ne!(checksum(&bad), written, "bit {bit}");
            }
            let bits = |p: &Pose<Tool, Tracker>| -> Vec<u64> {
                let r = p.rotation().as_slice().iter();
                r.chain(p.translation().as_slice())
                    .map(|x| x.to_bits())
                    .collect()
            };
            assert_eq!(bits(&back), bits(pose));
        }
    }
}
