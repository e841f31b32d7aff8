#!/usr/bin/env bash
# The soak run: SECS (default 600) of mixed traffic with the hostile probes mixed in, against
# the release server on loopback, checking /healthz within 50 ms throughout and memory and open
# files flat (see tests/soak.rs). CI runs the same test for 20 s on the debug build with a
# looser /healthz bound. It stops by itself.
#
#   scripts/soak.sh [SECS]
set -euo pipefail
cd "$(dirname "$0")/.."
QUADID_SOAK_SECS="${1:-600}" QUADID_SOAK_HEALTH_MS="${QUADID_SOAK_HEALTH_MS:-50}" \
    cargo test --release --test soak -- --nocapture 2>&1 | grep -E "^soak|test result|panicked|grew|took"
