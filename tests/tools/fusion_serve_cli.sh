#!/usr/bin/env bash
# fusion-serve and fusion-replay end to end, as a user runs them: the service on loopback ports
# with the default model, a real capture replayed over ZeroMQ (recorded) and the recording
# replayed over WebSocket, /metrics, a clean SIGTERM, a full service, no secret in the log; and
# the start-up errors a user meets first. Start-ups are waited for up to 60 s (the test once
# failed after 19 s beside a training run and the browser test, at the old 20 s wait).
# Usage: fusion_serve_cli.sh BIN_DIR DATA_DIR
set -euo pipefail
bin=$1
data=$2
out=$(mktemp -d)
pid=
cleanup() {
  [ -n "$pid" ] && kill "$pid" 2> /dev/null || true
  rm -rf "$out"
}
trap cleanup EXIT

port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
zin=tcp://127.0.0.1:$(port)
zout=tcp://127.0.0.1:$(port)
http=127.0.0.1:$(port)

# Start-up errors: clear messages, non-zero exits, nothing left running.
if "$bin/fusion-serve" --model "$out/missing.pt" --zmq-in "$zin" --zmq-out "$zout" \
    --http "$http" 2> "$out/err.txt"; then
  echo "a missing model must fail"; exit 1
fi
grep -q "cannot load the model" "$out/err.txt"
echo "not a model" > "$out/corrupt.pt"
if "$bin/fusion-serve" --model "$out/corrupt.pt" 2> "$out/err.txt"; then exit 1; fi
grep -q "cannot load the model" "$out/err.txt"
if "$bin/fusion-serve" --bind 0.0.0.0 2> "$out/err.txt"; then exit 1; fi
grep -q "set a token" "$out/err.txt"

"$bin/fusion-serve" --zmq-in "$zin" --zmq-out "$zout" --http "$http" --record-dir "$out/takes" \
  2> "$out/serve.txt" &
pid=$!
for _ in $(seq 300); do grep -q "ready: open" "$out/serve.txt" && break; sleep 0.2; done
grep -q "ready: open http://$http/" "$out/serve.txt"

# A walking take (legs matter), when the captures are unpacked.
clip=$( (find "$data" -name '*walk*.bvh' -path '*bandai*' 2> /dev/null || true) | sort | sed -n 1p)
[ -n "$clip" ] || echo "captures not unpacked under $data: replay part skipped"
if [ -n "$clip" ]; then
  "$bin/fusion-replay" --source "$clip" --endpoint "$zin" --subscribe "$zout" --rate 72 \
    --seconds 3 --record "$out/live.fsnrec" --out "$out/zmq.json"
  python3 - "$out/zmq.json" << 'PY'
import json, sys
r = json.load(open(sys.argv[1]))
assert r["frames_sent"] >= 200, r
assert r["poses_received"] == r["frames_sent"], r
# A subscriber that falls behind loses poses by design (high-water mark 64, newest kept): on an
# idle machine it sees nearly all, under ThreadSanitizer about 70%.
assert r["subscriber_poses"] >= 0.5 * r["frames_sent"], r
assert r["head_wrists_error_cm"] < 2.0, r
for k in ("latency_ms_p50", "latency_ms_p95", "latency_ms_p99", "latency_ms_max", "mpjpe_cm",
          "mpjpe_lower_cm", "tracked_error_cm", "dropped", "sessions"):
    assert k in r, k
# The walk's feet touch the floor: their height error there is measured, and its sign is a mean
# of the same errors, so never larger.
error, bias = r["foot_contact_height_error_cm"], r["foot_contact_height_bias_cm"]
assert 0 < error < 10 and abs(bias) <= error + 1e-9, (error, bias)
PY
  # The recording played back over WebSocket, with two sessions.
  "$bin/fusion-replay" --source "$out/live.fsnrec" --endpoint "ws://$http" --sessions 2 \
    --out "$out/ws.json"
  python3 - "$out/ws.json" << 'PY'
import json, sys
r = json.load(open(sys.argv[1]))
assert r["sessions"] == 2 and r["frames_sent"] >= 400, r
assert r["poses_received"] == r["frames_sent"], r
PY
  # Every session was recorded by the service; one becomes BVH and AMASS-style .npz.
  take=$(ls "$out/takes"/*.fsnrec | sed -n 1p)
  "$bin/fusion-data" convert "$take" --out "$out/take.bvh" > "$out/convert.txt"
  grep -q "frames at 30 fps" "$out/convert.txt"
  "$bin/fusion-data" convert "$take" --out "$out/take.npz" > /dev/null
  [ -s "$out/take.bvh" ] && [ -s "$out/take.npz" ]
  [ "$(ls "$out/takes"/*.fsnrec | wc -l)" -eq 3 ]
fi
curl -sf "http://$http/metrics" > "$out/metrics.txt"
grep -q '^fusion_tick_seconds_count' "$out/metrics.txt"
grep -q '^fusion_frames_in_total' "$out/metrics.txt"

kill -TERM "$pid"
wait "$pid"
pid=
grep -q "SIGTERM: stopping" "$out/serve.txt"
grep -q "stopped after" "$out/serve.txt"

# A full service refuses the session over its limit; the client is told why and the others'
# figures still come back.
if [ -n "$clip" ]; then
  "$bin/fusion-serve" --zmq-in "$zin" --zmq-out "$zout" --http "$http" --max-sessions 1 \
    2> "$out/serve.txt" &
  pid=$!
  for _ in $(seq 300); do grep -q "ready: open" "$out/serve.txt" && break; sleep 0.2; done
  "$bin/fusion-replay" --source "$out/live.fsnrec" --endpoint "$zin" --sessions 2 \
    --out "$out/full.json" > "$out/full.txt"
  grep -q "1 of 2 sessions refused" "$out/full.txt"
  python3 - "$out/full.json" << 'PY'
import json, sys
r = json.load(open(sys.argv[1]))
assert r["sessions_refused"] == 1 and r["sessions_unanswered"] == 0, r
assert "the service is full: 1 session open" in r["refusal"], r
assert r["frames_sent"] > 0 and r["poses_received"] == r["frames_sent"], r
PY
  kill -TERM "$pid"
  wait "$pid"
  pid=
  # Nothing listening: no session is refused, none answered, and the replay says so.
  if "$bin/fusion-replay" --source "$clip" --endpoint "$zin" --seconds 1 --out "$out/none.json" \
      > "$out/none.txt" 2>&1; then
    echo "a replay into nothing must fail"; exit 1
  fi
  grep -q "every session failed: .*no answer within" "$out/none.txt"
  # The same take through the solver in this process, twice: the same figures both times, and
  # the window's error by frame age.
  for run in 1 2; do
    "$bin/fusion-replay" --source "$clip" --in-process default --rate 30 --seconds 2 --steps 1 \
      --out "$out/in-process-$run.json" > /dev/null
  done
  python3 - "$out/in-process-1.json" "$out/in-process-2.json" << 'PY'
import json, sys
a, b = (json.load(open(f)) for f in sys.argv[1:])
assert a["frames_sent"] == 60 and a["poses_received"] == 60, a
assert a["in_process_steps"] == 1, a
for k in ("mpjpe_cm", "mpjpe_lower_cm", "tracked_error_cm", "skating_ratio"):
    assert a[k] == b[k], (k, a[k], b[k])
ages = a["window_lower_by_age"]
assert ages[0]["age_frames"] == 0 and len(ages) >= 20, ages[:3]
assert all(x["lower_cm"] > 0 and x["standing_cm"] > 0 and x["head_cm"] >= 0 for x in ages), ages
assert a["head_wrists_error_cm"] < 2.0, a
# The legs' error split into their shape (pelvis at the capture's) and the pelvis's place: each
# joint's distance is at most its shape's plus the pelvis's, so the means are too.
lower, rel, pelvis = a["mpjpe_lower_cm"], a["mpjpe_lower_relative_cm"], a["pelvis_error_cm"]
assert 0 < rel and 0 < pelvis and lower <= rel + pelvis + 1e-6, (lower, rel, pelvis)
assert 0 <= a["pelvis_height_error_cm"] <= pelvis + 1e-6, a
assert a["mpjpe_lower_standing_relative_cm"] > 0, a
# The pelvis's signed offsets along the heading and to its left are means of projections of
# its distance, so neither exceeds it; the answered lean less the captured one is the head's
# forward miss less the pelvis's, and the head is tracked to within head_wrists_error_cm * 3.
for key in ("pelvis_forward_bias_cm", "pelvis_left_bias_cm"):
    assert abs(a[key]) <= pelvis + 1e-6, (key, a[key], pelvis)
head_forward = a["lean_cm"] - a["capture_lean_cm"] + a["pelvis_forward_bias_cm"]
assert abs(head_forward) <= 3 * a["head_wrists_error_cm"] + 1e-6, (head_forward, a)
# The jitter by part of the body, the answered stream's and the capture's, both positive.
parts = ("legs", "trunk", "arms", "fingers")
for key in ("jitter_by_part", "capture_jitter_by_part"):
    assert sorted(a[key]) == sorted(parts) and all(a[key][p] > 0 for p in parts), (key, a[key])
PY
  if "$bin/fusion-replay" --source "$clip" --in-process default --endpoint "$zin" \
      --out "$out/both.json" > "$out/both.txt" 2>&1; then
    echo "--in-process with --endpoint must be refused"; exit 1
  fi
  grep -q "one of --endpoint and --in-process" "$out/both.txt"
fi

# Secrets never reach the log, even at debug level: the session token (right and wrong) and the
# CURVE secret key, with clients refused and served. (fusion-serve never reads the language
# model's API key; planner_test holds that its errors never echo it.)
if [ -n "$clip" ]; then
  export FUSION_LOG_LEVEL=debug
  "$bin/fusion-serve" --zmq-in "$zin" --zmq-out "$zout" --http "$http" \
    --token tok-must-not-leak 2> "$out/secrets.txt" &
  pid=$!
  for _ in $(seq 300); do grep -q "ready: open" "$out/secrets.txt" && break; sleep 0.2; done
  if "$bin/fusion-replay" --source "$clip" --endpoint "$zin" --seconds 1 \
      --token wrong-tok-must-not-leak --out "$out/wrong.json" > "$out/wrong.txt" 2>&1; then
    echo "a wrong token must be refused"; exit 1
  fi
  grep -q "wrong token" "$out/wrong.txt"
  "$bin/fusion-replay" --source "$clip" --endpoint "ws://$http" --seconds 1 \
    --token tok-must-not-leak --out "$out/right.json" > /dev/null
  python3 -c 'import json, sys; r = json.load(open(sys.argv[1])); assert r["poses_received"] > 0, r' \
    "$out/right.json"
  kill -TERM "$pid"
  wait "$pid"
  "$bin/fusion-serve" --curve-keygen "$out/server.key" > /dev/null
  "$bin/fusion-serve" --zmq-in "$zin" --zmq-out "$zout" --http "$http" \
    --curve-key-file "$out/server.key" 2>> "$out/secrets.txt" &
  pid=$!
  for _ in $(seq 300); do [ "$(grep -c "ready: open" "$out/secrets.txt")" -eq 2 ] && break; sleep 0.2; done
  kill -TERM "$pid"
  wait "$pid"
  pid=
  unset FUSION_LOG_LEVEL
  grep -q "refused" "$out/secrets.txt"
  [ "$(grep -c "stopped after" "$out/secrets.txt")" -eq 2 ]
  secret=$(head -1 "$out/server.key")
  [ ${#secret} -eq 40 ]
  if grep -n -F -e "must-not-leak" -e "$secret" "$out/secrets.txt"; then
    echo "a secret reached the service's log"; exit 1
  fi
fi
echo "fusion-serve CLI: ok"
