//! Replays the fuzz corpora and crash reproducers under `fuzz/` (docs/fuzzing.md)
//! through the readers' fuzz entry points, on stable: no input may make a reader panic.

use std::path::{Path, PathBuf};

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

/// The files of `fuzz/corpus/NAME` and `fuzz/reproducers/NAME`.
fn inputs(name: &str) -> (usize, Vec<PathBuf>) {
    let mut files = Vec::new();
    let mut corpus = 0;
    for (k, kind) in ["corpus", "reproducers"].iter().enumerate() {
        let Ok(dir) = std::fs::read_dir(fuzz_dir().join(kind).join(name)) else {
            continue;
        };
        for e in dir {
            let p = e.unwrap().path();
            if p.is_file() {
                files.push(p);
                if k == 0 {
                    corpus += 1;
                }
            }
        }
    }
    files.sort();
    (corpus, files)
}

#[test]
fn every_corpus_file_and_reproducer_reads_without_a_panic() {
    let mut failed = Vec::new();
    for (name, entry) in pivotcal_io::fuzzing::TARGETS {
        let (corpus, files) = inputs(name);
        assert!(corpus > 0, "no corpus for the fuzz target {name}");
        for f in files {
            let data = std::fs::read(&f).unwrap();
            if std::panic::catch_unwind(|| entry(&data)).is_err() {
                failed.push(f.display().to_string());
            }
        }
    }
    assert!(failed.is_empty(), "readers panicked on: {failed:#?}");
}
