//! What each fuzz target checks of one input, shared by the cargo-fuzz targets
//! (fuzz/fuzz_targets, nightly) and their replay on stable (tests/fuzz_replay.rs), so that the
//! replay runs exactly the fuzzers' checks: no reader panics, and every error says where.
// Each target uses one of these.
#![allow(dead_code)]

use quadid::api::limits::{MAX_IDS, MAX_POINTS, MAX_TAGS, MAX_TAG_CHARS};
use quadid::api::{
    self, CompareRequest, FitBody, ModelPatch, RequestError, SimulateRequest, TheoryRequest,
    UploadFields, ValidateRequest,
};
use quadid::identify::pitch::PitchPlanOptions;
use quadid::identify::plan::PlanOptions;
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

/// A refusal says what is wrong.
fn refused(e: RequestError) {
    assert!(!e.code.is_empty() && !e.message.is_empty(), "{e:?}");
}

/// Every route's JSON body read as the service reads it ([`quadid::api`]): decoded into its
/// request type and checked; and an upload's metadata fields. A refusal names what is wrong; what passes is within the limits
/// (ids, tags, a generated signal's points), so the route never allocates past them.
pub fn request_body(bytes: &[u8]) {
    // An upload's metadata: the bytes as every text field at once, then as the column mapping.
    if let Ok(text) = std::str::from_utf8(bytes) {
        let field = Some(text.to_string());
        let fields = UploadFields {
            name: field.clone(),
            drone: field.clone(),
            kp: field.clone(),
            notes: field.clone(),
            time: field.clone(),
            columns: field.clone(),
            reference: field,
        };
        if let Err(e) = api::parse_meta(&fields) {
            refused(e);
        }
        if let Err(e) = api::parse_mapping(text) {
            refused(e);
        }
    }
    match api::decode::<CompareRequest>(bytes).and_then(|r| r.check().map(|()| r)) {
        Ok(r) => assert!(!r.model_ids.is_empty() && r.model_ids.len() <= MAX_IDS),
        Err(e) => refused(e),
    }
    match api::decode::<SimulateRequest>(bytes).and_then(|r| r.generated()) {
        Ok(Some((t, u))) => assert!(t.len() <= MAX_POINTS && u.len() <= MAX_POINTS),
        Ok(None) => {}
        Err(e) => refused(e),
    }
    match api::decode::<ValidateRequest>(bytes).and_then(|r| r.check()) {
        Ok((ids, lags)) => assert!(!ids.is_empty() && ids.len() <= MAX_IDS && lags > 0),
        Err(e) => refused(e),
    }
    match api::decode::<ModelPatch>(bytes).and_then(ModelPatch::checked) {
        Ok(p) => {
            let tags = p.tags.unwrap_or_default();
            assert!(tags.len() <= MAX_TAGS && tags.windows(2).all(|w| w[0] < w[1]));
            assert!(tags
                .iter()
                .all(|t| !t.is_empty() && t.chars().count() <= MAX_TAG_CHARS));
        }
        Err(e) => refused(e),
    }
    // The fit routes, the theory route and the plan route read a JSON object first.
    let body = match api::decode::<serde_json::Value>(bytes) {
        Ok(body) => body,
        Err(e) => return refused(e),
    };
    match FitBody::parse(body.clone()) {
        Ok(fit) => {
            assert!(fit.log_ids.len() <= MAX_IDS);
            let options = [
                fit.options::<HeightOptions>().err(),
                fit.options::<TfOptions>().err(),
                fit.options::<PitchSineOptions>().err(),
                fit.options::<PitchTimeOptions>().err(),
                fit.options::<PitchTableOptions>().err(),
            ];
            options.into_iter().flatten().for_each(refused);
        }
        Err(e) => refused(e),
    }
    match TheoryRequest::parse(body.clone()) {
        Ok(t) => {
            let _ = t.theory.build();
        }
        Err(e) => refused(e),
    }
    if let Ok(o) = serde_json::from_value::<PlanOptions>(body.clone()) {
        if let Err(e) = quadid::identify::plan::check(&o) {
            assert!(!e.is_empty());
        }
    }
    if let Ok(o) = serde_json::from_value::<PitchPlanOptions>(body) {
        if let Err(e) = quadid::identify::pitch::plan::check(&o) {
            assert!(!e.is_empty());
        }
    }
}
