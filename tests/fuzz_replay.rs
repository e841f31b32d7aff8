//! The fuzz corpora and regression inputs (fuzz/corpus, fuzz/regressions), replayed on stable
//! through the same entry points as the cargo-fuzz targets, then many deterministic mutations
//! of them: no reader panics, and every error names the file (MAT errors an offset inside it).

#[path = "../fuzz/checks.rs"]
mod checks;

use checks::{csv, frequency_table, mat, request_body, schedule, stored_json};
use std::path::{Path, PathBuf};

fn inputs(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut out = Vec::new();
    for dir in ["corpus", "regressions"] {
        let Ok(entries) = std::fs::read_dir(root.join(dir).join(target)) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_file() {
                let bytes = std::fs::read(&path).expect("read input");
                out.push((path, bytes));
            }
        }
    }
    out.sort();
    assert!(!out.is_empty(), "no inputs for {target}");
    out
}

/// xorshift64*: the same mutations on every run, so a failure reproduces.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One to four edits of the kinds a fuzzer makes: bit flips, telling bytes, inserted,
/// deleted, repeated or cut spans; `keep` leading bytes (a MAT header) are left alone.
fn mutate(seed: &[u8], rng: &mut Rng, keep: usize) -> Vec<u8> {
    const TELLING: [u8; 12] = [
        0, 0xff, 0x7f, 0x80, b',', b';', b'\n', b'\r', b'"', b'@', b'-', b'9',
    ];
    let mut b = seed.to_vec();
    for _ in 0..=rng.below(4) {
        let len = b.len();
        let at = keep.min(len) + rng.below(len.saturating_sub(keep) + 1);
        match rng.below(6) {
            0 if at < len => b[at] ^= 1 << rng.below(8),
            1 if at < len => b[at] = TELLING[rng.below(TELLING.len())],
            2 => {
                let n = 1 + rng.below(8);
                let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                b.splice(at..at, bytes);
            }
            3 if at < len => {
                let end = (at + 1 + rng.below(16)).min(len);
                b.drain(at..end);
            }
            4 if at < len => {
                let end = (at + 1 + rng.below(32)).min(len);
                let span = b[at..end].to_vec();
                b.splice(at..at, span);
            }
            _ => b.truncate(at),
        }
    }
    b
}

fn replay_and_mutate(target: &str, run: fn(&[u8]), keep: usize, per_seed: usize) {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for (path, seed) in inputs(target) {
        run(&seed);
        for _ in 0..per_seed {
            let input = mutate(&seed, &mut rng, keep);
            let outcome = std::panic::catch_unwind(|| run(&input));
            assert!(
                outcome.is_ok(),
                "{target}: a mutation of {} panics; input (hex): {}",
                path.display(),
                input.iter().map(|b| format!("{b:02x}")).collect::<String>()
            );
        }
    }
}

#[test]
fn csv_inputs_and_their_mutations_never_panic_and_errors_name_the_file() {
    replay_and_mutate("csv", csv, 0, 250);
}

#[test]
fn mat_inputs_and_their_mutations_never_panic_and_errors_are_located() {
    replay_and_mutate("mat", mat, 0, 100);
    replay_and_mutate("mat", mat, 128, 600);
}

#[test]
fn the_lab_mat_files_and_their_mutations_never_panic_where_they_are_present() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/ardrone-ist2018");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        println!("skipped: no {}", dir.display());
        return;
    };
    let mut rng = Rng(7);
    for path in entries.flatten().map(|e| e.path()) {
        if path.extension().is_some_and(|x| x == "mat") {
            let seed = std::fs::read(&path).expect("read");
            mat(&seed);
            for _ in 0..15 {
                mat(&mutate(&seed, &mut rng, 128));
            }
        }
    }
}

#[test]
fn schedule_inputs_and_their_mutations_never_panic_and_print_back() {
    replay_and_mutate("schedule", schedule, 0, 2000);
}

#[test]
fn frequency_tables_and_their_mutations_never_panic() {
    replay_and_mutate("frequency_table", frequency_table, 0, 1000);
}

#[test]
fn stored_results_settings_and_options_and_their_mutations_never_panic() {
    replay_and_mutate("stored_json", stored_json, 0, 300);
}

#[test]
fn request_bodies_and_their_mutations_never_panic_and_stay_within_the_limits() {
    replay_and_mutate("request_body", request_body, 0, 300);
}

/// The request corpus starts the fuzzer inside each route's accepting path: every seed is a
/// body its route takes, named by its route.
#[test]
fn each_request_seed_is_a_body_its_route_accepts() {
    use quadid::api::{self, CompareRequest, FitBody, ModelPatch, SimulateRequest};
    use quadid::api::{TheoryRequest, ValidateRequest};
    use quadid::identify::{pitch::PitchPlanOptions, plan::PlanOptions, TfOptions};
    use quadid::identify::{HeightOptions, PitchSineOptions, PitchTableOptions, PitchTimeOptions};
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus/request_body");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).expect("the request corpus") {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let bytes = std::fs::read(&path).unwrap();
        let body = || api::decode::<serde_json::Value>(&bytes).unwrap();
        let fit = || FitBody::parse(body()).unwrap();
        let said = |e: &dyn std::fmt::Display| e.to_string();
        let decoded: Result<(), String> = match name.as_str() {
            "compare" => api::decode::<CompareRequest>(&bytes)
                .and_then(|r| r.check())
                .map_err(|e| said(&e)),
            n if n.starts_with("simulate") => api::decode::<SimulateRequest>(&bytes)
                .and_then(|r| r.generated())
                .map(drop)
                .map_err(|e| said(&e)),
            "validate" => api::decode::<ValidateRequest>(&bytes)
                .and_then(|r| r.check())
                .map(drop)
                .map_err(|e| said(&e)),
            "patch" => api::decode::<ModelPatch>(&bytes)
                .and_then(ModelPatch::checked)
                .map(drop)
                .map_err(|e| said(&e)),
            n if n.starts_with("theory") => TheoryRequest::parse(body())
                .map_err(|e| said(&e))
                .and_then(|t| t.theory.build().map(drop).map_err(|e| said(&e))),
            "fit_height" => fit()
                .options::<HeightOptions>()
                .map(drop)
                .map_err(|e| said(&e)),
            "fit_tf" => fit().options::<TfOptions>().map(drop).map_err(|e| said(&e)),
            "fit_pitch_sine" => fit()
                .options::<PitchSineOptions>()
                .map(drop)
                .map_err(|e| said(&e)),
            n if n.starts_with("fit_pitch_table") => fit()
                .options::<PitchTableOptions>()
                .map(drop)
                .map_err(|e| said(&e)),
            "fit_pitch_time" => fit()
                .options::<PitchTimeOptions>()
                .map(drop)
                .map_err(|e| said(&e)),
            "plan_height" => serde_json::from_value::<PlanOptions>(body())
                .map_err(|e| said(&e))
                .and_then(|o| quadid::identify::plan::check(&o)),
            "plan_pitch" => serde_json::from_value::<PitchPlanOptions>(body())
                .map_err(|e| said(&e))
                .and_then(|o| quadid::identify::pitch::plan::check(&o)),
            n if n.starts_with("upload_columns") => {
                let text = std::str::from_utf8(&bytes).unwrap();
                api::parse_mapping(text).map(drop).map_err(|e| said(&e))
            }
            "upload_reference" => {
                let reference = Some(String::from_utf8(bytes.clone()).unwrap());
                let fields = api::UploadFields {
                    reference,
                    ..Default::default()
                };
                api::parse_meta(&fields).map(drop).map_err(|e| said(&e))
            }
            other => panic!("{other}: name a request seed by its route"),
        };
        if let Err(e) = decoded {
            panic!("{}: not a body its route accepts: {e}", path.display());
        }
        seen += 1;
    }
    assert!(seen >= 12, "only {seen} request seeds");
}
