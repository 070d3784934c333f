//! Fuzz target `cdr_stop_target`: see `speed_advisor_fuzz::cdr_stop_target`.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| speed_advisor_fuzz::cdr_stop_target(data));
