//! Fuzz target `cdr_clock`: see `speed_advisor_fuzz::cdr_clock`.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| speed_advisor_fuzz::cdr_clock(data));
