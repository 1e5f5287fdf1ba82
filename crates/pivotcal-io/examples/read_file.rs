//! Times reading a recording: one pass with `records()` and one with `chunks(2)` on two
//! threads, as `calibrate` does.
//!
//! `cargo run --release -p pivotcal-io --example read_file -- poses.csv`

use pivotcal_io::{ReadOptions, Recording};
use std::time::Instant;

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: read_file FILE");
        std::process::exit(2);
    };
    let t0 = Instant::now();
    let rec = match Recording::open(&path, &ReadOptions::default()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    println!(
        "open: {:.1} ms ({})",
        t0.elapsed().as_secs_f64() * 1e3,
        rec.info().description
    );
    for _ in 0..3 {
        let t = Instant::now();
        let n = rec
            .records()
            .unwrap()
            .filter(|r| r.as_ref().is_ok_and(|r| r.pose.is_ok()))
            .count();
        let one = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let parts = rec.chunks(2).unwrap();
        let m: usize = std::thread::scope(|s| {
            let hs: Vec<_> = parts
                .into_iter()
                .map(|p| {
                    s.spawn(move || {
                        p.filter(|r| r.as_ref().is_ok_and(|r| r.pose.is_ok()))
                            .count()
                    })
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).sum()
        });
        let two = t.elapsed().as_secs_f64();
        assert_eq!(n, m);
        println!(
            "{n} poses: records() {:.1} ms ({:.2} M/s), chunks(2) on 2 threads {:.1} ms ({:.2} M/s)",
            one * 1e3,
            n as f64 / one / 1e6,
            two * 1e3,
            n as f64 / two / 1e6
        );
    }
}
