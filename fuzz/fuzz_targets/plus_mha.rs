#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    pivotcal_io::fuzzing::target("plus_mha").expect("a target")(data)
});
