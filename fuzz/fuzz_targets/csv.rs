//! The CSV log reader on arbitrary bytes: no panic, and every error names the file.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadid::log::FlightLog;

fuzz_target!(|data: &[u8]| {
    if let Err(e) = FlightLog::from_csv("fuzz.csv", data, "t") {
        assert!(e.to_string().starts_with("fuzz.csv: "), "{e}");
    }
});
