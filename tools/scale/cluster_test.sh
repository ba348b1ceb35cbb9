#!/usr/bin/env bash
# Two fusion-serve instances behind the real HAProxy (deploy/haproxy/haproxy.cfg) on loopback,
# started here and stopped on exit (README "Scaling out"):
#   1. direct: 4 sessions on each instance at 30 Hz, no balancer, over WebSocket and over ZeroMQ
#      (the latency to compare with);
#   2. WebSocket through the balancer: 8 sessions at 30 Hz; spread over both instances (each
#      one's own /metrics), every frame answered;
#   3. ZeroMQ through the balancer (TCP mode): the same;
#   4. failover, over WebSocket and over ZeroMQ: 8 sessions, one instance killed (SIGKILL) a third of the way in; its sessions
#      reopen on the other within 1 s: frames unanswered per moved session, and the time from
#      its last answer off a solved window to the first one off a new window;
#   5. drain, over both: 8 sessions, one instance sent SIGTERM a third of the way in; no session gets an
#      error, every one of its sessions moves, and it exits by itself, with status 0.
# Fails (exit 1) when any of that does not hold. Writes build/scale/cluster.md and the reports.
#
#   tools/scale/cluster_test.sh [STEADY_S] [PHASE_S]   (defaults 60 and 24; CTest runs 12 and 12)
set -euo pipefail
cd "$(dirname "$0")/../.."
steady_s=${1:-60}
phase_s=${2:-24}
bin=build/bin
out=build/scale
mkdir -p "$out"
# One walking take for every session (the load matters here, not the motion).
data=$( (find build/data/bandai2 -name '*walk*.bvh' 2> /dev/null || true) | sort | sed -n 1p)
command -v haproxy > /dev/null || { echo "cluster_test: haproxy is not installed (tools/setup.sh)"; exit 1; }
[ -n "$data" ] || { echo "cluster_test: no capture under build/data (tools/test.sh unpacks them)"; exit 1; }
source tools/scale/cluster_lib.sh
trap stop_all EXIT

start_instance 1
start_instance 2
start_balancer
failures=()
fail() { failures+=("$1"); echo "cluster_test: FAILED: $1" >&2; }

replay() {  # replay NAME ENDPOINT SESSIONS SECONDS [FLAG...]
  local name=$1 endpoint=$2 sessions=$3 seconds=$4; shift 4
  "$bin/fusion-replay" --source "$data" --endpoint "$endpoint" --rate 30 --sessions "$sessions" \
    --seconds "$seconds" --out "$out/$name.json" "$@" > "$out/$name.txt" 2>&1
}
field() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])" "$out/$1.json" "$2"; }
sessions_on() { metric "$1" fusion_sessions; }

# 1. Direct, the same load on each instance, over each transport.
direct() {  # direct NAME URL1 URL2
  replay "$1-1" "$2" 4 "$steady_s" --session-prefix "$1-a-" &
  local r1=$!
  replay "$1-2" "$3" 4 "$steady_s" --session-prefix "$1-b-" &
  local r2=$!
  wait $r1 || fail "$1-1: fusion-replay failed (see $out/$1-1.txt)"
  wait $r2 || fail "$1-2: fusion-replay failed (see $out/$1-2.txt)"
  sleep 3  # idle-timeout 2 s: the direct sessions close
}
direct direct-ws "ws://127.0.0.1:${http[1]}" "ws://127.0.0.1:${http[2]}"
direct direct-zmq "tcp://127.0.0.1:${zmq[1]}" "tcp://127.0.0.1:${zmq[2]}"

# 2. and 3. Through the balancer; the sessions per instance sampled halfway.
spread() {  # spread NAME ENDPOINT
  replay "$1" "$2" 8 "$steady_s" --session-prefix "$1-" &
  local r=$!
  sleep "$(python3 -c "print($steady_s / 2)")"
  local a b
  a=$(sessions_on 1); b=$(sessions_on 2)
  wait $r || fail "$1: fusion-replay failed (see $out/$1.txt)"
  echo "$a $b" > "$out/$1.spread"
  [ "$a" -ge 1 ] && [ "$b" -ge 1 ] || fail "$1: the sessions are not spread ($a and $b)"
  [ "$((a + b))" -eq 8 ] || fail "$1: $((a + b)) sessions open on the instances, not 8"
  [ "$(field "$1" unanswered)" -eq 0 ] || fail "$1: $(field "$1" unanswered) frames unanswered"
  [ "$(field "$1" errors)" -eq 0 ] || fail "$1: $(field "$1" errors) errors"
  sleep 3
}
spread balanced-ws "ws://$lb_ws"
spread balanced-zmq "tcp://$lb_zmq"

# 4. and 5. An instance goes away during the run; the one with more sessions.
lose_one() {  # lose_one NAME SIGNAL ENDPOINT
  local name=$1 signal=$2 endpoint=$3
  replay "$name" "$endpoint" 8 "$phase_s" --session-prefix "$name-" &
  local r=$!
  sleep "$(python3 -c "print($phase_s / 3)")"
  local a b victim other
  a=$(sessions_on 1); b=$(sessions_on 2)
  if [ "$a" -ge "$b" ]; then victim=1 other=2; else victim=2 other=1; fi
  echo "$a $b $victim" > "$out/$name.before"
  local t0
  t0=$(date +%s.%N)
  kill -"$signal" "${pid[$victim]}"
  local status=0
  { wait "${pid[$victim]}"; } 2> /dev/null || status=$?
  local exited_s
  exited_s=$(python3 -c "print('%.2f' % ($(date +%s.%N) - $t0))")
  sleep 2
  local after
  after=$(sessions_on "$other")
  wait $r || fail "$name: fusion-replay failed (see $out/$name.txt)"
  echo "$victim $status $exited_s $after" > "$out/$name.after"
  [ "$after" -eq 8 ] || fail "$name: $after sessions on the instance left, not 8"
  python3 - "$out/$name.json" "$name" "$signal" << 'PY' || fail "$name: see above"
import json, sys
r = json.load(open(sys.argv[1]))
moved = [s for s in r["per_session"] if s["reopened"] > 0]
bad = []
if not moved:
    bad.append("no session moved")
for s in moved:
    if s["max_gap_ms"] > 1000:
        bad.append(f"{s['session']} was answered again only after {s['max_gap_ms']:.0f} ms")
if sys.argv[3] == "TERM" and r["errors"] > 0:
    bad.append(f"{r['errors']} errors during a drain: {r.get('first_error')}")
for b in bad:
    print(f"{sys.argv[2]}: {b}", file=sys.stderr)
sys.exit(1 if bad else 0)
PY
  if [ "$signal" = TERM ]; then
    [ "$status" -eq 0 ] || fail "$name: the drained instance exited with status $status"
  fi
  start_instance "$victim"
  wait_up 2
  sleep 3
}
lose_one failover-ws KILL "ws://$lb_ws"
lose_one drain-ws TERM "ws://$lb_ws"
lose_one failover-zmq KILL "tcp://$lb_zmq"
lose_one drain-zmq TERM "tcp://$lb_zmq"

python3 tools/scale/cluster_table.py "$out" "$steady_s" "$phase_s" > "$out/cluster.md"
cat "$out/cluster.md"
if [ ${#failures[@]} -gt 0 ]; then
  printf 'cluster_test: %d failed:\n' ${#failures[@]}
  printf '  %s\n' "${failures[@]}"
  exit 1
fi
echo "cluster_test: passed"
