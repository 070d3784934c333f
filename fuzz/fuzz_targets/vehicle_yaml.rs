//! Fuzz target `vehicle_yaml`: see `speed_advisor_fuzz::vehicle_yaml`.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| speed_advisor_fuzz::vehicle_yaml(data));
