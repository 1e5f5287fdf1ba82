//! `cargo run --release -p pivotcal-validate --bin trackers [-- --recordings N --only TEXT --grid]`
//!
//! Calibrates recordings of the independent tracker simulator under each condition of
//! `pivotcal_validate::trackers::conditions` and prints the Markdown table of
//! docs/accuracy.md's section on real trackers' errors; `--grid` the recording sizes
//! and cones of that section.
use pivotcal_validate::trackers::{conditions, coverage, grid, table};

fn main() {
    let mut recordings = 1000;
    let mut only: Option<String> = None;
    let mut sizes = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--recordings" => recordings = args.next().and_then(|v| v.parse().ok()).unwrap_or(1000),
            "--only" => only = args.next(),
            "--grid" => sizes = true,
            _ => {
                eprintln!("usage: trackers [--recordings N] [--only TEXT] [--grid]");
                std::process::exit(2);
            }
        }
    }
    let mut conds = if sizes { grid() } else { conditions() };
    if let Some(o) = &only {
        conds.retain(|c| c.name.contains(o.as_str()));
    }
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(2);
    let mut scores = Vec::new();
    for c in &conds {
        let s = coverage(c, recordings, threads);
        eprintln!(
            "{}: {:.3} covered, {} refused",
            c.name, s.covered, s.refused
        );
        scores.push(s);
    }
    print!("{}", table(&conds, &scores));
}
