//! The reference-schedule parser on arbitrary text: no panic; what parses samples and prints
//! back to a schedule that parses to the same steps.
#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::schedule(data));
