//! The two passes over a recording, through the engine's API: a file and the same poses
//! in memory give the oracle's answer; a source costly to read again is read once (pass 2
//! reads the binary copy of pass 1), a cheap one is read again in one part; exact repeats
//! are dropped in and across chunks, and rows without a pose are counted by reason.

mod common;

use common::{max_diff, one_step, Counted};
use pivotcal_core::{Pose, Simulation, SkipReason, Tool, Tracker};
use pivotcal_engine::{calibrate, Duplicates, FileSource, Options, Poses, Report, Robust};
use pivotcal_io::ReadOptions;
use std::io::Write;

/// The plain least squares: what the oracle computes.
fn plain_options() -> Options {
    Options {
        robust: Robust::None,
        ..Options::default()
    }
}

fn assert_is_oracle(r: &Report, poses: &[Pose<Tool, Tracker>], what: &str) {
    let o = one_step(poses);
    assert!(
        max_diff(&r.tip, &o.tip) < 1e-7,
        "{what}: tip {:?} {:?}",
        r.tip,
        o.tip
    );
    assert!(max_diff(&r.pivot, &o.pivot) < 1e-7, "{what}: pivot");
    let rel = pivotcal_testkit::oracle::rel;
    assert!(
        rel(r.rms_distance, o.rms_distance, 1e-12) < 1e-7,
        "{what}: rms"
    );
    assert!(
        rel(r.mean_distance, o.mean_distance, 1e-12) < 1e-7,
        "{what}"
    );
    assert!(rel(r.max_distance, o.max_distance, 1e-12) < 1e-7, "{what}");
    let var = r.residual_variance.expect("a residual variance");
    assert!(
        rel(var, o.residual_variance, 1e-12) < 1e-7,
        "{what}: variance"
    );
    assert_eq!(r.poses_used, poses.len(), "{what}");
}

/// A simulated recording written as a table, read from the file (in parallel chunks,
/// spooled between the passes) and from memory: both are the oracle's fit of the poses
/// the file holds, to the last digits.
#[test]
fn a_file_and_poses_in_memory_give_the_oracles_answer() {
    let rec = Simulation {
        poses: 3000,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sim.csv");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    writeln!(f, "time,x,y,z,qw,qx,qy,qz").unwrap();
    let mut read_back = Vec::new();
    for (i, p) in rec.poses.iter().enumerate() {
        let (t, q) = (p.translation(), p.quaternion());
        // `{}` writes the shortest text that reads back to the same f64.
        writeln!(
            f,
            "{},{},{},{},{},{},{},{}",
            i as f64 * 0.01,
            t.x,
            t.y,
            t.z,
            q.w,
            q.i,
            q.j,
            q.k
        )
        .unwrap();
        read_back.push(Pose::from_quaternion([t.x, t.y, t.z], [q.w, q.i, q.j, q.k]).unwrap());
    }
    drop(f);
    let file = FileSource::open(path.to_str().unwrap(), &ReadOptions::default()).unwrap();
    let from_file = calibrate(&file, &plain_options()).unwrap();
    let from_memory = calibrate(&Poses::new("mem", &read_back), &plain_options()).unwrap();
    assert_is_oracle(&from_file, &read_back, "file");
    assert_is_oracle(&from_memory, &read_back, "memory");
    assert_eq!(from_file.poses_total, 3000);
    // Both near the simulation's truth.
    assert!((from_file.tip - rec.tip.coords).norm() < 0.5);
    assert!((from_file.pivot - rec.pivot.coords).norm() < 0.5);
}

/// A source that is costly to read again is read once: pass 2 reads the binary copy
/// pass 1 made. One that is cheap is read in one part, and again for pass 2. Both
/// answers are the oracle's.
#[test]
fn only_a_source_costly_to_reread_is_spooled() {
    let rec = Simulation::default().generate::<Tracker>();
    for options in [plain_options(), Options::default()] {
        let costly = Counted::new(Poses::new("costly", &rec.poses), false, None);
        let r = calibrate(&costly, &options).unwrap();
        assert_eq!(
            costly.calls().len(),
            1,
            "{:?}: {:?}",
            options.robust,
            costly.calls()
        );
        let cheap = Counted::new(Poses::new("cheap", &rec.poses), true, None);
        let c = calibrate(&cheap, &options).unwrap();
        let calls = cheap.calls();
        assert!(calls.len() >= 2, "{:?}: {calls:?}", options.robust);
        assert!(calls.iter().all(|&n| n == 1), "{calls:?}");
        if options.robust == Robust::None {
            assert_is_oracle(&r, &rec.poses, "costly");
            assert_is_oracle(&c, &rec.poses, "cheap");
        } else {
            assert!((r.tip - c.tip).norm() < 1e-9);
            assert_eq!(r.poses_used, c.poses_used);
        }
    }
}

/// Poses with exact repeats: inside a chunk, at the start of a chunk (repeating the
/// previous chunk's last pose), and after a row without a pose. Dropped, each counted
/// as a duplicate, the fit that of the poses without them; kept when asked, the fit
/// that of every pose.
#[test]
fn exact_repeats_are_dropped_within_and_across_chunks() {
    let rec = Simulation {
        poses: 400,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    // 4 parts of the records below: 0..n/4 and so on. Build the records, then place
    // repeats where the parts meet.
    let mut records: Vec<Result<Pose<Tool, Tracker>, SkipReason>> =
        rec.poses.iter().map(|p| Ok(*p)).collect();
    let missing = || Err(SkipReason::Missing { tool: None });
    // Inside: pose 10 twice more.
    records.insert(11, Ok(rec.poses[10]));
    records.insert(12, Ok(rec.poses[10]));
    // After a row without a pose: pose 50, missing, pose 50 again.
    let at = records
        .iter()
        .position(|r| r.as_ref().ok() == Some(&rec.poses[50]))
        .unwrap();
    records.insert(at + 1, missing());
    records.insert(at + 2, Ok(rec.poses[50]));
    // Across each part boundary: the record at a boundary repeats the one before it.
    let n = records.len() + 3;
    for k in 1..4 {
        let b = n * k / 4;
        let prev = records[b - 1].clone();
        records.insert(b, prev);
    }
    assert_eq!(records.len(), n);
    let duplicates = 2 + 1 + 3;
    let mut unique = Vec::new();
    let mut all = Vec::new();
    let mut poses = Poses::empty("repeats", "poses in memory");
    for r in &records {
        if let Ok(p) = r {
            if unique.last() != Some(p) {
                unique.push(*p);
            }
            all.push(*p);
        }
        poses.push(None, r.clone(), None);
    }
    assert_eq!(unique.len(), rec.poses.len());
    assert_eq!(poses.len(), n);
    assert!(!poses.is_empty() && Poses::empty("none", "nothing").is_empty());
    for split in [None, Some(4)] {
        let source = Counted::new(poses.clone(), split.is_none(), split);
        let r = calibrate(&source, &plain_options()).unwrap();
        assert_eq!(r.poses_total, n);
        assert_eq!(r.skipped.get(&SkipReason::Duplicate), Some(&duplicates));
        assert_eq!(r.skipped.get(&SkipReason::Missing { tool: None }), Some(&1));
        assert_is_oracle(&r, &unique, "dropped");
        let keep = Options {
            duplicates: Duplicates::Keep,
            ..plain_options()
        };
        let r = calibrate(&Counted::new(poses.clone(), split.is_none(), split), &keep).unwrap();
        assert_eq!(r.skipped.get(&SkipReason::Duplicate), None);
        assert_is_oracle(&r, &all, "kept");
    }
}

/// Rows without a pose (a status word, a missing tool, an empty row, a pose that is no
/// rotation) are counted by reason and left out of the fit; every row is counted read.
#[test]
fn rows_without_a_pose_are_counted_by_reason() {
    let rec = Simulation::default().generate::<Tracker>();
    let reasons = [
        SkipReason::Status {
            tool: None,
            status: "MISSING".into(),
        },
        SkipReason::Missing { tool: None },
        SkipReason::Empty { tool: None },
        SkipReason::InvalidPose {
            tool: None,
            problem: "not a rotation",
        },
    ];
    let mut poses = Poses::empty("status", "poses in memory");
    let mut counts = std::collections::BTreeMap::new();
    for (i, p) in rec.poses.iter().enumerate() {
        if i % 7 == 3 {
            let why = reasons[(i / 7) % reasons.len()].clone();
            *counts.entry(why.clone()).or_insert(0usize) += 1;
            poses.push(None, Err(why), None);
        }
        poses.push(None, Ok(*p), None);
    }
    for split in [None, Some(3)] {
        let r = calibrate(
            &Counted::new(poses.clone(), split.is_none(), split),
            &plain_options(),
        )
        .unwrap();
        assert_eq!(
            r.poses_total,
            rec.poses.len() + counts.values().sum::<usize>()
        );
        assert_eq!(r.skipped, counts);
        assert_is_oracle(&r, &rec.poses, "status rows");
    }
}
