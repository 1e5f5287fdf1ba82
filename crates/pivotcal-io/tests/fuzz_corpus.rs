//! Replays the fuzz corpora and crash reproducers under `fuzz/` (docs/fuzzing.md)
//! through the readers' fuzz entry points, on stable: no input may make a reader panic.

#[test]
fn every_corpus_file_and_reproducer_reads_without_a_panic() {
    pivotcal_testkit::replay_fuzz_inputs(pivotcal_io::fuzzing::TARGETS, "the readers");
}
