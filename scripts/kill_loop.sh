#!/usr/bin/env bash
# Kills the server (SIGKILL) at random moments of mixed uploads, fits, renames and deletes, ROUNDS
# times (default 200), checking after each restart that SQLite's integrity check passes, every
# write answered 2xx is there and nothing unanswered is half there. CI runs 6 rounds as part of
# `cargo test`; this is the long form. Loopback only; it stops by itself.
#
#   scripts/kill_loop.sh [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
QUADID_KILL_ROUNDS="${1:-200}" cargo test --test http_durability \
    kills_at_random_moments_of_mixed_writes_lose_no_acknowledged_write -- --nocapture 2>&1 \
    | grep -E "^round|test result|panicked|lost|undone"
