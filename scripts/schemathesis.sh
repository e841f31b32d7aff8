#!/usr/bin/env bash
# Generated requests against a fresh server on loopback: schemathesis (PyPI) with all checks,
# without and with a token. Bounded: -n cases per operation and a wall-clock limit per run.
#
#   scripts/schemathesis.sh [CASES_PER_OPERATION]      (default 60)
#
# Installs schemathesis into .venv-schemathesis on first use; the server is the debug build
# unless QUADID_BIN names another binary. Reports and server logs go to target/schemathesis/.
#
# Every check runs but positive_data_acceptance: it expects a 2xx for any request the schema
# allows, and whether a column exists in a log, a window lies inside it or t_end/dt stays within
# 100 000 points depends on data no schema can state; those are 400s that name the problem.
# Server errors, responses off their schema and undocumented status codes all count.
set -euo pipefail
cd "$(dirname "$0")/.."
cases="${1:-60}"
venv=.venv-schemathesis
if [ ! -x "$venv/bin/st" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q schemathesis
fi
bin="${QUADID_BIN:-target/debug/quadid}"
[ -x "$bin" ] || cargo build
out=target/schemathesis
mkdir -p "$out"

run() { # run NAME [TOKEN]
    local name=$1 token=${2:-} port dir pid status=0
    dir=$(mktemp -d)
    port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
    QUADID_TOKEN="$token" QUADID_COMPUTE_TIMEOUT=10 "$bin" serve --addr "127.0.0.1:$port" --db "$dir/st.db" \
        >"$out/$name.server.log" 2>&1 &
    pid=$!
    for _ in $(seq 100); do curl -sf "http://127.0.0.1:$port/healthz" >/dev/null && break; sleep 0.1; done
    local auth=()
    [ -n "$token" ] && auth=(-H "Authorization: Bearer $token")
    timeout 600 "$venv/bin/st" run "http://127.0.0.1:$port/api/openapi.json" \
        --url "http://127.0.0.1:$port" --checks all --exclude-checks positive_data_acceptance -n "$cases" --max-response-time 10 \
        "${auth[@]}" --report junit --report-junit-path "$out/$name.junit.xml" >"$out/$name.txt" 2>&1 || status=$?
    kill "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
    rm -rf "$dir"
    tail -n 30 "$out/$name.txt"
    return $status
}

status=0
run open || status=$?
run token "s3cret-$$" || status=$?
exit $status
