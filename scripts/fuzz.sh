#!/usr/bin/env bash
# Runs every cargo-fuzz target (fuzz/) for a number of executions each, on nightly.
#
#   scripts/fuzz.sh [RUNS] [TARGET...]     (default 10000000 runs, all targets)
#
# Each target starts from its committed corpus and regression inputs (fuzz/corpus/T,
# fuzz/regressions/T), plus the lab's real MAT files in ../shared/data read in place; what the
# fuzzer finds new goes to fuzz/work/T (not committed), its whole output (progress lines with the
# executions so far) to fuzz/work/T.log. A crash stops the run and leaves its
# input in fuzz/artifacts/T: add it to fuzz/regressions/T with the fix, and `cargo test --test
# fuzz_replay` keeps replaying it on stable.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
runs="${1:-10000000}"
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(csv mat schedule frequency_table stored_json request_body)
# With cargo-fuzz (installed from crates.io if missing), or else the same instrumented build by
# hand: the libFuzzer flags cargo-fuzz passes, for the host target only so that build scripts
# stay uninstrumented.
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz || true
host=x86_64-unknown-linux-gnu
if ! command -v cargo-fuzz >/dev/null; then
    RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
        -Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
        -Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing -Cdebug-assertions -Coverflow-checks" \
        cargo +nightly build --release --bins --target "$host"
fi
for t in "${targets[@]}"; do
    mkdir -p "work/$t" "artifacts/$t"
    extra=()
    [ "$t" = mat ] && [ -d ../../shared/data ] && extra=(../../shared/data/ardrone-ist2018)
    # A frequency table is tens of lines: inputs up to 8 KiB reach every path of its reader at
    # many more executions per second than 64 KiB ones; the other formats hold larger files.
    max_len=65536
    [ "$t" = frequency_table ] && max_len=8192
    flags=(-runs="$runs" -max_len="$max_len" -rss_limit_mb=2048 -timeout=10
        -artifact_prefix="artifacts/$t/" -print_final_stats=1)
    start=$(date +%s)
    if command -v cargo-fuzz >/dev/null; then
        cargo +nightly fuzz run "$t" "work/$t" "corpus/$t" "regressions/$t" "${extra[@]}" -- "${flags[@]}" 2>&1 | tee "work/$t.log" | tail -n 25
    else
        "target/$host/release/$t" "work/$t" "corpus/$t" "regressions/$t" "${extra[@]}" "${flags[@]}" 2>&1 | tee "work/$t.log" | tail -n 25
    fi
    echo "$t: $runs runs in $(( $(date +%s) - start )) s"
done
