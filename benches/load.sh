#!/usr/bin/env bash
# Load figures: one release instance on SQLite beside two instances sharing one PostgreSQL
# database, under the same wrk load (2 threads, 32 connections in all, 10 s per scenario), on
# 127.0.0.1 only. It seeds each setup with a height log and a fitted model, runs the scenarios,
# prints one table, and stops everything it started. About 3 minutes.
#
#   benches/load.sh [SECONDS]
#
# Needs wrk (installed from Debian when missing) and PostgreSQL's server binaries (Debian's
# postgresql; run as the unprivileged `postgres` user when this runs as root).
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-10}"
if ! command -v wrk >/dev/null; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q wrk >/dev/null
fi
cargo build --release --quiet
bin="$PWD/target/release/quadid"
work="$(mktemp -d)"
# The servers' pids go to a file: `start` runs in a command substitution's subshell.
cleanup() {
    if [ -f "$work/pids" ]; then xargs kill <"$work/pids" 2>/dev/null || true; fi
    if [ -n "${PG_BIN:-}" ]; then as_pg "$PG_BIN/pg_ctl" -D "$work/pg" -m fast stop >/dev/null 2>&1 || true; fi
    rm -rf "$work"
}
trap cleanup EXIT
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
as_pg() { if [ "$(id -u)" = 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi; }

# PostgreSQL in a temporary folder on a free loopback port.
PG_BIN="$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1)"
[ -n "$PG_BIN" ] || { echo "PostgreSQL is not installed (apt-get install postgresql)" >&2; exit 1; }
[ "$(id -u)" = 0 ] && chown postgres "$work"
pg_port="$(free_port)"
as_pg "$PG_BIN/initdb" -D "$work/pg" -A trust -U postgres >/dev/null
as_pg "$PG_BIN/pg_ctl" -D "$work/pg" -l "$work/pg.log" -w \
    -o "-p $pg_port -k $work -c listen_addresses=127.0.0.1 -c max_connections=100" start >/dev/null
pg_url="postgres://postgres@127.0.0.1:$pg_port/postgres"

start() { # DB -> base URL
    local port; port="$(free_port)"
    RUST_LOG=warn QUADID_WORKERS=2 "$bin" serve --addr "127.0.0.1:$port" --db "$1" >/dev/null 2>&1 &
    echo $! >>"$work/pids"
    for _ in $(seq 100); do
        curl -sf "http://127.0.0.1:$port/healthz" >/dev/null && break
        sleep 0.1
    done
    echo "http://127.0.0.1:$port"
}

seed() { # BASE -> "LOG MODEL"
    local log model
    log=$(curl -sf -H 'content-type: text/csv' --data-binary @data/height_kp1.0.csv \
        "$1/api/logs?name=load.csv&kp=1.0" | python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])')
    model=$(curl -sf -H 'content-type: application/json' \
        -d "{\"log_id\": $log, \"input\": \"h_ref\", \"output\": \"h\", \"poles\": 2, \"zeros\": 0}" \
        "$1/api/fits/tf" | python3 -c 'import json,sys; print(json.load(sys.stdin)["models"][0]["id"])')
    echo "$log $model"
}

cat > "$work/post.lua" <<'LUA'
wrk.method = "POST"
wrk.headers["Content-Type"] = "application/json"
wrk.body = os.getenv("BODY")
LUA

# Uploads of a 2 000-row CSV whose bytes differ every time (one more row, its value counting
# the requests of each wrk thread of each wrk process), so each is parsed, hashed and stored.
python3 - "$work/upload.csv" <<'PY'
import math, sys
with open(sys.argv[1], "w") as f:
    f.write("t,h_ref,h,vz_ref,vz\n")
    for k in range(2000):
        t = k * 0.01
        f.write(f"{t:.6f},1.000000,{1 - math.exp(-t):.6f},0.000000,{math.exp(-t):.6f}\n")
PY
cat > "$work/upload.lua" <<'LUA'
local f = assert(io.open(os.getenv("CSV"), "rb"))
local base = f:read("*a")
f:close()
local salt, threads, n = os.getenv("SALT") or "0", 0, 0
function setup(thread)
    thread:set("tid", threads)
    threads = threads + 1
end
function request()
    n = n + 1
    local body = base .. string.format("20.000000,1,1,0,%s%d.%d\n", salt, tid, n)
    return wrk.format("POST", nil, { ["Content-Type"] = "text/csv" }, body)
end
LUA

# Starts wrk on each base for one kind of request, CONNS connections and THREADS threads in all
# split between the bases; its output files go to the array `outs` and its pids to `wpids`.
# BODY empty: GET; `upload`: the distinct-bytes CSV upload; else that JSON body is POSTed.
launch() { # GROUP CONNS THREADS PATH BODY BASE...
    local group="$1" conns="$2" threads="$3" path="$4" body="$5"; shift 5
    local c=$((conns / $#)) t=$((threads / $# > 0 ? threads / $# : 1)) i=0
    for base in "$@"; do
        i=$((i + 1))
        local out="$work/wrk-$group-$i"
        if [ "$body" = upload ]; then
            CSV="$work/upload.csv" SALT="$i" wrk -t"$t" -c"$c" -d"${secs}s" --latency \
                -s "$work/upload.lua" "$base$path" >"$out" 2>&1 &
        elif [ -n "$body" ]; then
            BODY="$body" wrk -t"$t" -c"$c" -d"${secs}s" --latency -s "$work/post.lua" "$base$path" >"$out" 2>&1 &
        else
            wrk -t"$t" -c"$c" -d"${secs}s" --latency "$base$path" >"$out" 2>&1 &
        fi
        wpids+=($!)
        eval "outs_$group+=(\"\$out\")"
    done
}

# One scenario on the given bases, the connections split between them: total req/s, worst p99.
run() { # NAME PATH BODY BASE...
    local name="$1" path="$2" body="$3"; shift 3
    local wpids=() outs_a=()
    launch a 32 2 "$path" "$body" "$@"
    wait "${wpids[@]}"
    report "$name" "${outs_a[@]}"
}

# Reads while fits run: 16 connections GET the model while 16 others fit, on the same bases.
run_beside_fits() { # NAME PATH FIT_BODY BASE...
    local name="$1" path="$2" fit="$3"; shift 3
    local wpids=() outs_a=() outs_b=()
    launch a 16 1 "$path" "" "$@"
    launch b 16 1 "/api/fits/tf" "$fit" "$@"
    wait "${wpids[@]}"
    report "$name" "${outs_a[@]}"
    report "  the fits beside them" "${outs_b[@]}"
}

report() { # NAME WRK_OUTPUT...
    python3 - "$@" <<'PY'
import re, sys
name, files = sys.argv[1], sys.argv[2:]
rps, p99, errors = 0.0, 0.0, 0
def ms(v, unit):
    return float(v) * {"us": 1e-3, "ms": 1.0, "s": 1e3}[unit]
for f in files:
    text = open(f).read()
    m = re.search(r"Requests/sec:\s+([\d.]+)", text)
    rps += float(m.group(1)) if m else 0.0
    m = re.search(r"99%\s+([\d.]+)(us|ms|s)\b", text)
    p99 = max(p99, ms(*m.groups()) if m else float("nan"))
    m = re.search(r"Non-2xx or 3xx responses:\s+(\d+)", text)
    errors += int(m.group(1)) if m else 0
    m = re.search(r"Socket errors:.*", text)
    if m: errors += sum(int(x) for x in re.findall(r"\d+", m.group(0)))
print(f"{name}\t{rps:,.0f}\t{p99:.1f}\t{errors}")
PY
}

sqlite_base="$(start "$work/load.db")"
read -r s_log s_model <<<"$(seed "$sqlite_base")"
pg_a="$(start "$pg_url")"
pg_b="$(start "$pg_url")"
read -r p_log p_model <<<"$(seed "$pg_a")"

scenarios() { # LOG MODEL BASE...
    local log="$1" model="$2"; shift 2
    local tf="{\"log_id\": $log, \"input\": \"h_ref\", \"output\": \"h\", \"poles\": 2, \"zeros\": 0}"
    run "GET /healthz" "/healthz" "" "$@"
    run "GET a stored model" "/api/models/$model" "" "$@"
    run "1001-point step" "/api/models/$model/step?t_end=10&dt=0.01" "" "$@"
    run "tf fit of a stored log (stored)" "/api/fits/tf" "$tf" "$@"
    run "height fit, defaults (best), stored" "/api/fits/height" "{\"log_id\": $log}" "$@"
    run "upload a 2 000-row CSV, distinct bytes" "/api/logs?name=load.csv" upload "$@"
    run_beside_fits "GET a stored model while tf fits run" "/api/models/$model" "$tf" "$@"
}

echo "# $(nproc) CPUs, wrk 2 threads x 32 connections in all, ${secs} s per row, release build"
echo -e "setup\tscenario\treq/s\tp99 ms\terrors"
scenarios "$s_log" "$s_model" "$sqlite_base" | sed 's/^/1 instance, SQLite\t/'
scenarios "$p_log" "$p_model" "$pg_a" "$pg_b" | sed 's/^/2 instances, PostgreSQL\t/'
