//! Fuzz target `map_csv`: see `speed_advisor_fuzz::map_csv`.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| speed_advisor_fuzz::map_csv(data));
