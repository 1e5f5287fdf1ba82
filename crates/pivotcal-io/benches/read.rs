//! Read speed of the table reader on a 1,000,000-line `time,x,y,z,qw,qx,qy,qz` CSV
//! (the `pivotcal simulate` layout and digits, ~90 MB): one pass with `records()` and one with
//! `chunks(2)` on two threads. Throughput is reported in records per second.
//!
//! `cargo bench -p pivotcal-io --bench read`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pivotcal_io::{ReadOptions, Recording};
use std::io::{BufWriter, Write};

const N: usize = 1_000_000;

/// Writes poses on a 30 degree cone with noise-like digits, as `simulate` prints them.
fn make_file(path: &std::path::Path) {
    let mut w = BufWriter::new(std::fs::File::create(path).unwrap());
    writeln!(w, "time,x,y,z,qw,qx,qy,qz").unwrap();
    for i in 0..N {
        let a = i as f64 * 0.000_7;
        let half = 0.26 * (a * 3.1).sin();
        let (s, c) = half.sin_cos();
        let (ax, ay) = (a.cos(), a.sin());
        writeln!(
            w,
            "{:.4},{:.6},{:.6},{:.6},{:.10},{:.10},{:.10},{:.10}",
            i as f64 * 0.01,
            100.0 + 200.0 * s * ax,
            -50.0 + 200.0 * s * ay,
            1500.0 - 200.0 * c,
            c,
            s * ax,
            s * ay,
            0.0
        )
        .unwrap();
    }
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("poses_1m.csv");
    make_file(&path);
    let size = std::fs::metadata(&path).unwrap().len();
    eprintln!("file: {N} records, {:.1} MB", size as f64 / 1e6);
    let rec = Recording::open(path.to_str().unwrap(), &ReadOptions::default()).unwrap();

    let mut g = c.benchmark_group("read_table_1m");
    g.sample_size(10);
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("records", |b| {
        b.iter(|| {
            let mut n = 0usize;
            for r in rec.records().unwrap() {
                n += r.unwrap().pose.is_ok() as usize;
            }
            assert_eq!(n, N);
        })
    });
    g.bench_function("chunks2_threads", |b| {
        b.iter(|| {
            let parts = rec.chunks(2).unwrap();
            let n: usize = std::thread::scope(|s| {
                let hs: Vec<_> = parts
                    .into_iter()
                    .map(|p| {
                        s.spawn(move || p.map(|r| r.unwrap().pose.is_ok() as usize).sum::<usize>())
                    })
                    .collect();
                hs.into_iter().map(|h| h.join().unwrap()).sum()
            });
            assert_eq!(n, N);
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
