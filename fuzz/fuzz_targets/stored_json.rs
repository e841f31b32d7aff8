//! The typed JSON decoders on arbitrary bytes: a stored result of every kind (through the
//! versioned decoder, nulls read as NaN), stored settings, each fit's options as a request
//! gives them, and a theoretical model's parameters. No panic; what decodes encodes again and
//! decodes to the same kind.
#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::stored_json(data));
