//! Fuzz target `bag_sqlite`: see `speed_advisor_fuzz::bag_sqlite`.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| speed_advisor_fuzz::bag_sqlite(data));
