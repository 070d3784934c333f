//! Fuzz target `bag_mcap`: see `speed_advisor_fuzz::bag_mcap`.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| speed_advisor_fuzz::bag_mcap(data));
