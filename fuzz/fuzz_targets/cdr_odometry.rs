//! Fuzz target `cdr_odometry`: see `speed_advisor_fuzz::cdr_odometry`.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| speed_advisor_fuzz::cdr_odometry(data));
