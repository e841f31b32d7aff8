//! The reference-schedule parser on arbitrary text: no panic; what parses samples and prints
//! back to a schedule that parses to the same steps.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadid::log::ReferenceSchedule;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(s) = ReferenceSchedule::parse(text) {
        let again = ReferenceSchedule::parse(&s.to_string()).expect("printed schedules parse");
        assert_eq!(again, s);
        let _ = s.sample(&[0.0, 1.0, f64::NAN]);
    }
});
