#!/usr/bin/env bash
# The streaming figures in README.md: fusion-serve on loopback with the default model, and
# fusion-replay at each rate, session count and transport, on a walking take and on the
# prepared test windows. Writes build/stream_report/report.md (and one JSON per run).
#
#   tools/replay/streaming_report.sh [SECONDS]      (default 20 s per run)
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds=${1:-20}
bin=build/bin
out=build/stream_report
mkdir -p "$out"
walk=$( (find build/data -name '*walk-turn-left*.bvh' -path '*bandai*' || true) | sort | sed -n 1p)
[ -n "$walk" ] || { echo "unpack the captures first (tools/test.sh does)"; exit 1; }
source tools/replay/serve_lib.sh
start_service "$out/serve.log"

row() {  # name source endpoint rate sessions hands [extra flags]
  local name=$1 source=$2 endpoint=$3 rate=$4 sessions=$5 hands=$6; shift 6
  echo "+ fusion-replay --source $source --endpoint $endpoint --rate $rate --sessions $sessions" \
       "--hands $hands --seconds $seconds $*" >&2
  "$bin/fusion-replay" --source "$source" --endpoint "$endpoint" --rate "$rate" \
    --sessions "$sessions" --hands "$hands" --seconds "$seconds" "$@" --out "$out/$name.json" >&2
  python3 - "$out/$name.json" "$name" << 'PY'
import json, sys
r = json.load(open(sys.argv[1]))
print("| %s | %d | %g | %s | %.2f | %.2f | %.2f | %.2f | %d | %.2f | %.2f | %.2f | %.2f | %.2f |" % (
    sys.argv[2], r["sessions"], r["rate_hz"], r["hands"], r["latency_ms_p50"],
    r["latency_ms_p95"], r["latency_ms_p99"], r["latency_ms_max"], r["dropped"],
    r["head_wrists_error_cm"], r["fingertip_error_cm"], r["mpjpe_cm"], r["mpjpe_lower_cm"],
    r["mpjpe_lower_standing_cm"]))
PY
}
{
  echo "| run | sessions | Hz | hands | p50 ms | p95 ms | p99 ms | max ms | dropped | head+wrists cm | fingertips cm | MPJPE cm | lower cm | standing legs cm |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
  for rate in 30 72 90 120; do row "walk-zmq-${rate}hz" "$walk" "$zin" "$rate" 1 tips; done
  row walk-ws-90hz "$walk" "ws://$http" 90 1 tips
  row walk-zmq-90hz-joints "$walk" "$zin" 90 1 joints
  row walk-zmq-90hz-noise "$walk" "$zin" 90 1 tips --noise-cm 0.5 --dropout-every 5 --dropout-seconds 1
  row test-zmq-90hz "build/datasets/seen" "$zin" 90 1 tips
  row test-zmq-90hz-x2 "build/datasets/seen" "$zin" 90 2 tips
  row test-zmq-90hz-x4 "build/datasets/seen" "$zin" 90 4 tips
  row test-zmq-30hz-x4 "build/datasets/seen" "$zin" 30 4 tips
} > "$out/report.md"
curl -sf "http://$http/metrics" > "$out/metrics.txt"
grep -E '^fusion_(tick_seconds_(sum|count)|ticks_total|optimizer_steps_per_tick)' "$out/metrics.txt" >> "$out/report.md" || true
cat "$out/report.md"
