//! The frequency-table reader (pitch-table fits) on arbitrary bytes: no panic, and every error
//! says something.
#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::frequency_table(data));
