#!/bin/bash
# Runs again, on a fresh server, the fits whose results quadid 0.1 stored in
# tests/fixtures/models_0.1.json, and compares every result, setting, system and window with
# them. The results' JSON has changed shape since 0.1 (typed results), so against those
# fixtures every result differs; to check that a change leaves the numbers alone, run it once
# before the change and keep its models, then once after it with them as the baseline:
#
#   scripts/same_results.sh && cp ${TMPDIR:-/tmp}/quadid-same.json before.json   # old build
#   scripts/same_results.sh before.json                                          # new build
#
# which compares every field of every model but its id and creation time: "differences: 0".
# Needs target/debug/quadid (cargo build) and curl.
baseline="${1:+$(realpath "$1")}"
cd "$(dirname "$0")/.."
rm -f ${TMPDIR:-/tmp}/quadid-same.db*
target/debug/quadid serve --addr 127.0.0.1:18556 --db ${TMPDIR:-/tmp}/quadid-same.db > ${TMPDIR:-/tmp}/quadid-same.log 2>&1 &
PID=$!
sleep 2
B=http://127.0.0.1:18556; J='Content-Type: application/json'
curl -s -F file=@data/height_kp1.0.csv -F kp=1.0 -F drone=ardrone-7 -F columns=input=h_ref,output=h $B/api/logs > /dev/null
curl -s -F file=@data/pitch_sines.csv -F columns=input=theta_ref,output=theta $B/api/logs > /dev/null
curl -s -F file=@data/pitch_pulse.csv $B/api/logs >/dev/null
curl -s -F file=@data/height_kp2.4.csv -F kp=2.4 -F columns=output=h -F reference=0@0,1@5 $B/api/logs >/dev/null
post() { curl -s -H "$J" $B$1 -d "$2" > /dev/null; }
post /api/fits/height '{"log_id": 1}'
post /api/fits/height '{"log_id": 1, "structure":"free","name":"free one","notes":"n"}'
post /api/fits/pitch-sine '{"log_id": 2}'
post /api/fits/pitch-time '{"log_id": 3, "input":"theta_ref","output":"theta"}'
post /api/fits/tf '{"log_ids": [1], "input": "h_ref", "output": "h", "poles": 2, "zeros": 0}'
post /api/models/theory '{"kind": "height", "mass": 0.42, "kp": 1.0, "kd": 1.3}'
post /api/models/theory '{"kind": "pitch", "k": 1.8838, "a": 2.8285, "wn": 3.4057, "zeta": 0.4872}'
post /api/fits/height '{"log_id": 4}'
post /api/fits/tf '{"log_ids": [4], "poles": 2, "zeros": 1, "delay":"estimate"}'
post /api/fits/pitch-table '{"table": {"points": [{"w": 1, "ref_amp": 0.2, "meas_amp": 0.101}, {"w": 2, "ref_amp": 0.2, "meas_amp": 0.131},{"w": 3, "ref_amp": 0.2, "meas_amp": 0.15},{"w": 5, "ref_amp": 0.5, "meas_amp": 0.255}, {"w": 7, "ref_amp": 0.5, "meas_amp": 0.19}, {"w": 10, "ref_amp": 0.5, "meas_amp": 0.118}]}}'
post /api/fits/height '{"log_ids": [1,4], "each": true}'
post /api/fits/height '{"log_ids": [1,4], "kp":[1.0,2.4], "joint": true}'
curl -s "$B/api/models?limit=100" > ${TMPDIR:-/tmp}/quadid-same.json
kill $PID
python3 - "${TMPDIR:-/tmp}/quadid-same.json" "$baseline" <<'PY'
import json, sys
new=json.load(open(sys.argv[1]))['models']
if sys.argv[2]:
    old=json.load(open(sys.argv[2]))['models']
    assert len(old)==len(new), (len(old),len(new))
    bad=0
    def compare(o, n, path):
        global bad
        if isinstance(o, dict) and isinstance(n, dict):
            for k in sorted(set(o) | set(n)):
                if path or k not in ('id', 'created_at'):
                    compare(o.get(k), n.get(k), f'{path}.{k}' if path else k)
        elif isinstance(o, list) and isinstance(n, list) and len(o) == len(n):
            for i, (a, b) in enumerate(zip(o, n)):
                compare(a, b, f'{path}[{i}]')
        elif o != n:
            bad += 1
            if bad <= 20: print(path, o, n)
    for o,n in zip(old,new):
        compare(o, n, '')
    print('models compared:',len(old),'differences:',bad)
    sys.exit(0)
old=json.load(open('tests/fixtures/models_0.1.json'))
assert len(old)==len(new), (len(old),len(new))
bad=0
for o,n in zip(old,new):
    for k in ['kind','name','method','status','fit_percent']:
        if o[k]!=n[k]: print(o['id'],k,o[k],n[k]); bad+=1
    for k in ['result','settings','tf','window']:
        ov=json.loads(o[k]) if o[k] is not None else None
        if ov!=n[k]: print(o['id'],k,'differs'); bad+=1
print('models compared:',len(old),'differences:',bad)
PY
