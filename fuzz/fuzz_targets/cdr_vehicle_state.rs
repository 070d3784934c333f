//! Fuzz target `cdr_vehicle_state`: see `speed_advisor_fuzz::cdr_vehicle_state`.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| speed_advisor_fuzz::cdr_vehicle_state(data));
