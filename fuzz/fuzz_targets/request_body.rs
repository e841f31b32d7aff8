//! Every route's JSON request body through the service's own reading of it: the comparison,
//! simulation, validation and plan bodies, a model's patch, a theory model, and the fit routes'
//! envelope with each fit's options. No panic; a refusal names what is wrong; what is accepted
//! is within the per-request limits.
#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::request_body(data));
