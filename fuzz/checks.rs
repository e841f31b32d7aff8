//! What each fuzz target checks of one input, shared by the cargo-fuzz targets
//! (fuzz/fuzz_targets, nightly) and their replay on stable (tests/fuzz_replay.rs), so that the
//! replay runs exactly the fuzzers' checks: no reader panics, and every error says where.
// Each target uses one of these.
#![allow(dead_code)]

use quadid::identify::{
    Fit, FitKind, FitSettings, FrequencyTable, HeightOptions, PitchSineOptions, PitchTableOptions,
    PitchTimeOptions, TfOptions, TheorySpec,
};
use quadid::log::{FlightLog, LogError, ReferenceSchedule};

/// The CSV reader: an error names the file.
pub fn csv(bytes: &[u8]) {
    if let Err(e) = FlightLog::from_csv("fuzz.csv", bytes, "t") {
        assert!(e.to_string().starts_with("fuzz.csv: "), "{e}");
    }
}

/// The MAT reader: an error names the file, and a located one an offset inside it.
pub fn mat(bytes: &[u8]) {
    match FlightLog::from_mat("fuzz.mat", bytes) {
        Err(LogError::Mat { offset, .. }) => assert!(offset as usize <= bytes.len()),
        Err(e) => assert!(e.to_string().starts_with("fuzz.mat: "), "{e}"),
        Ok(log) => assert!(log.len() >= 2),
    }
}

/// The reference-schedule parser: what parses prints back to the same schedule.
pub fn schedule(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    if let Ok(s) = ReferenceSchedule::parse(text) {
        let again = ReferenceSchedule::parse(&s.to_string()).expect("printed schedules parse");
        assert_eq!(again, s);
        let _ = s.sample(&[0.0, 1.0, f64::NAN]);
    }
}

/// The frequency-table reader: every error says something.
pub fn frequency_table(bytes: &[u8]) {
    if let Err(e) = FrequencyTable::from_csv("fuzz.csv", bytes) {
        assert!(!e.to_string().is_empty());
    }
}

/// The stored results of every kind (what decodes re-encodes and decodes again, and answers
/// every question the service asks of it), their settings, the fit routes' options and the
/// theory parameters.
pub fn stored_json(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    for kind in FitKind::ALL {
        if let Ok(fit) = Fit::decode(kind.as_str(), 1, text) {
            let (k, version, json) = fit.encode();
            assert_eq!(k, kind);
            let again = Fit::decode(k.as_str(), version, &json.to_string()).expect("re-decodes");
            assert_eq!(again.kind(), kind);
            let _ = (
                fit.model(),
                fit.key_parameters(),
                fit.theory(),
                fit.windows(),
            );
        }
        let _ = FitSettings::decode(kind, text);
    }
    let _ = serde_json::from_str::<HeightOptions>(text);
    let _ = serde_json::from_str::<TfOptions>(text);
    let _ = serde_json::from_str::<PitchSineOptions>(text);
    let _ = serde_json::from_str::<PitchTimeOptions>(text);
    let _ = serde_json::from_str::<PitchTableOptions>(text);
    if let Ok(spec) = serde_json::from_str::<TheorySpec>(text) {
        let _ = spec.build();
    }
}
