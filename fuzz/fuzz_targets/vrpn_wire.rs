#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    pivotcal_live::fuzzing::target("vrpn_wire").expect("a target")(data)
});
