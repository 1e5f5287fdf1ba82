#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    pivotcal_live::fuzzing::target("igtl_body").expect("a target")(data)
});
