//! Fuzz target `params_file`: see `speed_advisor_fuzz::params_file`.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| speed_advisor_fuzz::params_file(data));
