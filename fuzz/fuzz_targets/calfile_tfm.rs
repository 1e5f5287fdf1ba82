#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    pivotcal_io::fuzzing::target("calfile_tfm").expect("a target")(data)
});
