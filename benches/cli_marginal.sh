#!/usr/bin/env bash
# The command line's marginal cost per file: `quadid fit height` on N copies of one 866-sample
# height record against the same command on one copy, the fastest of RUNS runs each,
# (t_N - t_1) / (N - 1). Prints one line. Writes its records under a fresh temporary folder.
#
#     benches/cli_marginal.sh [N=201] [RUNS=5] [SAMPLES=866]
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-201}
runs=${2:-5}
samples=${3:-866}
cargo build --release --quiet --bin quadid --example height_records
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
target/release/examples/height_records "$dir" "$n" "$samples"
args=(fit height --kp 1 --structure free --delay none)

# The fastest of $runs runs of the command on the files given, in nanoseconds.
fastest() {
    local best=
    for _ in $(seq "$runs"); do
        local t0 t1
        t0=$(date +%s%N)
        target/release/quadid "${args[@]}" "$@" >/dev/null
        t1=$(date +%s%N)
        local t=$((t1 - t0))
        if [[ -z $best || $t -lt $best ]]; then best=$t; fi
    done
    echo "$best"
}

one=$(fastest "$dir/h001.csv")
all=$(fastest "$dir"/h*.csv)
awk -v one="$one" -v all="$all" -v n="$n" -v s="$samples" 'BEGIN {
    printf "%d files of %d samples: %.1f ms, one: %.1f ms, marginal %.3f ms a file\n",
        n, s, all / 1e6, one / 1e6, (all - one) / (n - 1) / 1e6
}'
