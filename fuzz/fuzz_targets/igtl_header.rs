#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    pivotcal_live::fuzzing::target("igtl_header").expect("a target")(data)
});
