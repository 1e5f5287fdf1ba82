//! Criterion benchmarks of the solvers on 1,000,000 in-memory poses.
use criterion::{criterion_group, criterion_main, Criterion};
use pivotcal_core::{one_step_stacked, Accumulator, Simulation, Solution, Tracker};
use std::hint::black_box;

fn solvers(c: &mut Criterion) {
    let rec = Simulation {
        poses: 1_000_000,
        ..Simulation::default()
    }
    .generate::<Tracker>();
    let mut g = c.benchmark_group("solvers_1M_poses");
    g.sample_size(10);
    g.bench_function("streaming_accumulate_and_solve", |b| {
        b.iter(|| {
            let mut acc = Accumulator::new();
            for p in &rec.poses {
                acc.add(p);
            }
            black_box(Solution::from_accumulator(&acc).unwrap())
        })
    });
    g.bench_function("one_step_stacked_qr", |b| {
        b.iter(|| black_box(one_step_stacked(&rec.poses).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, solvers);
criterion_main!(benches);
