//! The MAT v5 reader (compressed elements and nested arrays included) on arbitrary bytes
//! behind a valid header: no panic, and every error names the file.
#![no_main]

#[path = "../checks.rs"]
mod checks;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // Half the inputs keep their own first bytes, half get the header, so that the fuzzer
    // spends its time past the header check as well as on it.
    let mut bytes = data.to_vec();
    if data.first().is_some_and(|b| b & 1 == 0) {
        let mut header = b"MATLAB 5.0 MAT-file, fuzz".to_vec();
        header.resize(124, b' ');
        header.extend([0x00, 0x01, b'I', b'M']);
        header.extend_from_slice(&data[1..]);
        bytes = header;
    }
    checks::mat(&bytes);
});
