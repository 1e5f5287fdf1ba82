//! The fuzz targets live in `fuzz_targets/`; their entry points are
//! `pivotcal_io::fuzzing` and `pivotcal_live::fuzzing`. `examples/seeds.rs` writes the
//! seeds of the decoders' corpora. See docs/fuzzing.md.
