//! How fast the live path is: decoding messages (per second, from memory, so the
//! figure is the client's own cost, not the network's) and the per-pose live update
//! (Welford add, and add + full 3x3 solve with covariance), to compare with a
//! 1-2 kHz tracker.
//!
//! `CARGO_TARGET_DIR=target-live cargo bench -p pivotcal-live --bench live` on the
//! 2-core dev machine (loaded, so figures are lower bounds): TRANSFORM 1.6 M msg/s,
//! TRANSFORM v3 + metadata 1.1 M msg/s, TDATA (2 tools) 1.06 M msg/s, VRPN Pos_Quat
//! 20 M msg/s (all including pose validation); Welford add 49 M poses/s; add + solve +
//! 95% ellipsoid after every pose 265 k poses/s (3.8 us). A 2 kHz tracker thus costs
//! about 0.1% of one core to decode and under 1% to re-solve after every pose (the live
//! display re-solves at 10 Hz).
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pivotcal_core::{Accumulator, Calibration, Pose, ResidualStats, Solution, Tool, Tracker};
use pivotcal_live::igtl::body::{
    encode_message, pose_from_twelve, tdata_content, transform_content, twelve_from_pose, Content,
    TrackingElement,
};
use pivotcal_live::igtl::reader::{Item, MessageReader};
use pivotcal_live::testing::pivoting_poses;
use pivotcal_live::vrpn::wire::{encode_message as vrpn_message, messages, PosQuat};
use std::hint::black_box;

const N: usize = 10_000;

fn decode_igtl(bytes: &[u8]) -> usize {
    let mut r = MessageReader::new(bytes);
    let mut poses = 0;
    while let Ok(Some(item)) = r.poll() {
        if let Item::Message { body, .. } = item {
            match body.content {
                Content::Transform(v) => {
                    poses += pose_from_twelve(&v).is_ok() as usize;
                }
                Content::TrackingData(els) => {
                    for e in els {
                        poses += pose_from_twelve(&e.values).is_ok() as usize;
                    }
                }
                _ => {}
            }
        }
    }
    poses
}

/// One TRANSFORM message per pose, in header `version`, with `metadata` (v3).
fn transform_stream(
    poses: &[Pose<Tool, Tracker>],
    version: u16,
    metadata: &[(&str, &str)],
) -> Vec<u8> {
    poses
        .iter()
        .enumerate()
        .flat_map(|(i, p)| {
            let content = transform_content(&twelve_from_pose(p));
            encode_message(
                version,
                "TRANSFORM",
                "StylusToTracker",
                i as f64,
                &content,
                metadata,
            )
        })
        .collect()
}

fn decoding(c: &mut Criterion) {
    let poses = pivoting_poses(N, [0.0, 0.0, 150.0], [10.0, 20.0, -900.0]);
    let transforms = transform_stream(&poses, 1, &[]);
    let transforms_v3 = transform_stream(&poses, 2, &[("TransformStatus", "OK")]);
    let tdata: Vec<u8> = poses
        .chunks(2)
        .enumerate()
        .flat_map(|(i, pair)| {
            let els: Vec<_> = pair
                .iter()
                .zip(["Stylus", "Reference"])
                .map(|(p, name)| TrackingElement {
                    name: name.into(),
                    kind: 2,
                    values: twelve_from_pose(p),
                })
                .collect();
            encode_message(1, "TDATA", "Tracker", i as f64, &tdata_content(&els), &[])
        })
        .collect();
    let vrpn: Vec<u8> = poses
        .iter()
        .enumerate()
        .flat_map(|(i, p)| {
            vrpn_message(i as f64, 1, 4, i as u32, &PosQuat::from_pose(0, p).encode())
        })
        .collect();

    let mut g = c.benchmark_group("decode");
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("igtl_transform_v2", |b| {
        b.iter(|| assert_eq!(decode_igtl(black_box(&transforms)), N))
    });
    g.bench_function("igtl_transform_v3_metadata", |b| {
        b.iter(|| assert_eq!(decode_igtl(black_box(&transforms_v3)), N))
    });
    g.throughput(Throughput::Elements((N / 2) as u64));
    g.bench_function("igtl_tdata_2_tools", |b| {
        b.iter(|| assert_eq!(decode_igtl(black_box(&tdata)), N))
    });
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("vrpn_pos_quat", |b| {
        b.iter(|| {
            let mut ok = 0;
            for m in messages(black_box(&vrpn)) {
                let (_, p) = m.unwrap();
                let pq = PosQuat::decode(p).unwrap();
                let [x, y, z, w] = pq.quaternion_xyzw;
                ok += Pose::<Tool, Tracker>::from_quaternion(pq.position, [w, x, y, z]).is_ok()
                    as usize;
            }
            assert_eq!(ok, N);
        })
    });
    g.finish();
}

fn live_update(c: &mut Criterion) {
    let poses = pivoting_poses(N, [0.0, 0.0, 150.0], [10.0, 20.0, -900.0]);
    let mut g = c.benchmark_group("live_update");
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("accumulator_add", |b| {
        b.iter(|| {
            let mut acc = Accumulator::<Tracker>::new();
            for p in &poses {
                acc.add(black_box(p));
            }
            black_box(acc)
        })
    });
    // Worst case: a full solve (with covariance and 95% ellipsoid) after every pose.
    g.bench_function("add_solve_ellipsoid_every_pose", |b| {
        b.iter(|| {
            let mut acc = Accumulator::<Tracker>::new();
            let mut r = 0.0;
            for p in &poses {
                acc.add(black_box(p));
                if acc.len() >= 10 {
                    if let Ok(sol) = Solution::from_accumulator(&acc) {
                        let cal = Calibration::new(sol, &ResidualStats::new());
                        r += cal.tip_ellipsoid(0.95).semi_axes[0];
                    }
                }
            }
            black_box(r)
        })
    });
    g.finish();
}

criterion_group!(benches, decoding, live_update);
criterion_main!(benches);
