//! Tests on the four real AR.Drone 2.0 lab logs (read in place, skipped where absent).

use crate::log::mat::{self, Value};
use crate::log::FlightLog;

const DIR: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/data/ardrone-ist2018/"
);
const FILES: [&str; 4] = [
    "height_step_0_5_1_0.mat",
    "height_step_1_0_0_5.mat",
    "height_step_2_4_0_25.mat",
    "height_step_3_2_0_2.mat",
];

/// The bytes of each real log, or `None` (with a note) when the data folder is absent.
fn real_files(test: &str) -> Option<Vec<(&'static str, Vec<u8>)>> {
    if !std::path::Path::new(DIR).is_dir() {
        println!("{test}: skipped, {DIR} does not exist");
        return None;
    }
    let read = |f: &'static str| std::fs::read(format!("{DIR}{f}")).map(|b| (f, b));
    Some(
        FILES
            .iter()
            .map(|f| read(f).unwrap_or_else(|e| panic!("{f}: {e}")))
            .collect(),
    )
}

#[test]
fn the_four_real_logs_load_with_nine_columns_and_sane_statistics() {
    let Some(files) = real_files("real logs") else {
        return;
    };
    for (name, bytes) in files {
        let log = FlightLog::from_bytes(name, &bytes, "t").unwrap_or_else(|e| panic!("{e}"));
        let names: Vec<String> = (1..=9).map(|i| format!("states:{i}")).collect();
        assert_eq!(log.column_names(), names, "{name}");
        assert_eq!(log.dropped_leading_rows(), 10, "{name}");
        assert_eq!(log.dropped_duplicate_rows(), 0, "{name}");
        let dt: Vec<f64> = log.time().windows(2).map(|w| w[1] - w[0]).collect();
        let (lo, hi) = dt
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &d| (a.min(d), b.max(d)));
        assert!(
            (log.sample_time() - 0.065).abs() < 1e-9,
            "{name}: {}",
            log.sample_time()
        );
        assert!(log.is_uniform(1e-9), "{name}");
        let h = log.column("states:9").unwrap_or_default();
        let h_max = h.iter().fold(f64::MIN, |a, &b| a.max(b));
        assert!((1.0..=2.5).contains(&h_max), "{name}: max height {h_max}");
        let flight = log.window(6.0, 25.0).unwrap_or_else(|e| panic!("{e}"));
        let held = log.held_fraction("states:9").unwrap_or(f64::NAN);
        let airborne = airborne_held_fraction(&log);
        let held_flight = flight.held_fraction("states:9").unwrap_or(f64::NAN);
        println!(
            "{name}: {} samples kept, {} leading zero rows dropped, t {:.3}..{:.3} s, dt min/median/max {lo:.15}/{:.15}/{hi:.15}, h max {h_max:.3} m, held h {:.1} % (6-25 s: {:.1} %, airborne: {:.1} %)",
            log.len(), log.dropped_leading_rows(), log.time()[0], log.time()[log.len() - 1],
            log.sample_time(), 100.0 * held, 100.0 * held_flight, 100.0 * airborne
        );
    }
}

/// Held fraction of the height between the first and the last sample above 0.2 m.
fn airborne_held_fraction(log: &FlightLog) -> f64 {
    let h = log.column("states:9").unwrap_or_default();
    let first = h.iter().position(|&x| x > 0.2).unwrap_or(0);
    let last = h.iter().rposition(|&x| x > 0.2).unwrap_or(0);
    let (t0, t1) = (log.time()[first], log.time()[last]);
    let flight = log.window(t0, t1).unwrap_or_else(|e| panic!("{e}"));
    println!("{}: airborne {t0:.3}..{t1:.3} s", log.name());
    flight.held_fraction("states:9").unwrap_or(f64::NAN)
}

#[test]
fn the_real_logs_first_rows_are_the_kits_zero_rows() {
    let Some(files) = real_files("first rows") else {
        return;
    };
    for (name, bytes) in files {
        let vars = mat::parse(name, &bytes).unwrap_or_else(|e| panic!("{e}"));
        let names: Vec<&str> = vars.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names, vec!["states"], "{name}");
        let values = vars[0]
            .value
            .field("signals")
            .and_then(|s| s.field("values"));
        let Some(Value::Numeric { dims, data }) = values else {
            panic!("{name}: no values")
        };
        let n = dims[0];
        let row = |r: usize| (0..9).map(|c| data[c * n + r]).collect::<Vec<f64>>();
        for r in 0..12 {
            println!("{name} row {:2}: {:?}", r + 1, row(r));
        }
        assert!((0..10).all(|r| row(r).iter().all(|&x| x == 0.0)), "{name}");
        assert!(row(10).iter().any(|&x| x != 0.0), "{name}");
    }
}

/// The real file's compressed variable, stored uncompressed, so that damage hits the parser
/// itself rather than only the zlib checksum.
fn uncompressed(bytes: &[u8]) -> Vec<u8> {
    let z = bytes.get(136..).unwrap_or_default();
    let inner = miniz_oxide::inflate::decompress_to_vec_zlib(z).unwrap_or_default();
    [bytes.get(..128).unwrap_or_default(), &inner].concat()
}

#[test]
fn truncated_or_damaged_real_files_give_errors_not_panics() {
    let Some(files) = real_files("robustness") else {
        return;
    };
    let (name, bytes) = &files[1];
    let plain = uncompressed(bytes);
    assert!(
        FlightLog::from_mat(name, &plain).is_ok(),
        "the uncompressed copy reads"
    );
    for data in [bytes, &plain] {
        let cuts = (0..600).chain((600..data.len()).step_by(97));
        for cut in cuts {
            let r = FlightLog::from_bytes(name, &data[..cut], "t");
            assert!(r.is_err(), "cut at {cut} of {} still reads", data.len());
        }
    }
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut flips = 0;
    for i in 0..3000usize {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        // The first 600 bytes hold every tag and header; past them, sample at random.
        let at = if i < 600 {
            i
        } else {
            (seed as usize) % plain.len()
        };
        let mut damaged = plain.clone();
        damaged[at] ^= 1 << (seed % 8) as u8;
        if FlightLog::from_mat(name, &damaged).is_err() {
            flips += 1;
        }
        let mut zipped = bytes.clone();
        zipped[(seed as usize / 7) % bytes.len()] ^= 0xff;
        let _ = FlightLog::from_mat(name, &zipped);
    }
    println!("robustness: {flips} of 3000 single-bit flips were errors, none panicked");
}

#[test]
fn a_real_log_round_trips_through_csv() {
    let Some(files) = real_files("csv round trip") else {
        return;
    };
    let (name, bytes) = &files[0];
    let log = FlightLog::from_mat(name, bytes).unwrap_or_else(|e| panic!("{e}"));
    let again =
        FlightLog::from_csv(name, log.to_csv().as_bytes(), "t").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(again.time(), log.time());
    for c in log.column_names() {
        assert_eq!(again.column(c).ok(), log.column(c).ok(), "{c}");
    }
}
