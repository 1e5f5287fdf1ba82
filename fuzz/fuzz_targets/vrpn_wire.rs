#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| pivotcal_live::fuzzing::vrpn_wire(data));
