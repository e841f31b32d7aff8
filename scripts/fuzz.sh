#!/usr/bin/env bash
# Runs every cargo-fuzz target (fuzz/) for a number of executions each, on nightly.
#
#   scripts/fuzz.sh [RUNS] [TARGET...]     (default 10000000 runs, all targets)
#
# Each target starts from its committed corpus and regression inputs (fuzz/corpus/T,
# fuzz/regressions/T), plus the lab's real MAT files in ../shared/data read in place; what the
# fuzzer finds new goes to fuzz/work/T (not committed). A crash stops the run and leaves its
# input in fuzz/artifacts/T: add it to fuzz/regressions/T with the fix, and `cargo test --test
# fuzz_replay` keeps replaying it on stable.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
runs="${1:-10000000}"
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(csv mat schedule frequency_table)
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz
for t in "${targets[@]}"; do
    mkdir -p "work/$t" "artifacts/$t"
    extra=()
    [ "$t" = mat ] && [ -d ../../shared/data ] && extra=(../../shared/data/ardrone-ist2018)
    start=$(date +%s)
    cargo +nightly fuzz run "$t" "work/$t" "corpus/$t" "regressions/$t" "${extra[@]}" -- \
        -runs="$runs" -max_len=65536 -rss_limit_mb=2048 -timeout=10 \
        -artifact_prefix="artifacts/$t/" -print_final_stats=1 2>&1 | tail -n 25
    echo "$t: $runs runs in $(( $(date +%s) - start )) s"
done
