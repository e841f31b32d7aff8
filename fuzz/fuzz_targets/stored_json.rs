//! The typed JSON decoders on arbitrary bytes: a stored result of every kind (through the
//! versioned decoder, nulls read as NaN), stored settings, each fit's options as a request
//! gives them, and a theoretical model's parameters. No panic; what decodes encodes again and
//! decodes to the same kind.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadid::identify::{
    Fit, FitKind, FitSettings, HeightOptions, PitchSineOptions, PitchTableOptions,
    PitchTimeOptions, TfOptions, TheorySpec,
};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for kind in FitKind::ALL {
        if let Ok(fit) = Fit::decode(kind.as_str(), 1, text) {
            let (k, version, json) = fit.encode();
            assert_eq!(k, kind);
            let again = Fit::decode(k.as_str(), version, &json.to_string()).expect("re-decodes");
            assert_eq!(again.kind(), kind);
            let _ = (fit.model(), fit.key_parameters(), fit.theory(), fit.windows());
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
});
