//! The frequency-table reader (pitch-table fits) on arbitrary bytes: no panic, and every error
//! says something.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadid::identify::FrequencyTable;

fuzz_target!(|data: &[u8]| {
    if let Err(e) = FrequencyTable::from_csv("fuzz.csv", data) {
        assert!(!e.to_string().is_empty());
    }
});
