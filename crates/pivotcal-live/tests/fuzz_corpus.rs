//! Replays the fuzz corpora and crash reproducers under `fuzz/` (docs/fuzzing.md)
//! through the decoders' fuzz entry points, on stable: no input may make a decoder panic.

#[test]
fn every_corpus_file_and_reproducer_reads_without_a_panic() {
    pivotcal_testkit::replay_fuzz_inputs(pivotcal_live::fuzzing::TARGETS, "the decoders");
}
