#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    pivotcal_io::fuzzing::target("ros").expect("a target")(data)
});
