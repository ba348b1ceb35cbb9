#!/usr/bin/env bash
# Streaming settings compared on the validation split, in process (fusion-replay --in-process):
# no sockets and no scheduler, a fixed number of optimiser steps a tick, the same figures on
# every run. For each "STEPS:CONFIG" (CONFIG a fusion-serve config with a "stream" object, or
# "default"), the seen categories' validation windows (8 sessions of 3.9 s; a window clip loops
# at 4 s) and validation walk, run and turn takes (6 s each), at 30 Hz with head, wrists and
# fingertips. Prints a markdown table: the answered stream's lower body against standing legs,
# the solved window's newest frame (world and pelvis-relative legs, head) and the median tick.
#
#   tools/replay/window_sweep.sh [MODEL] STEPS:CONFIG...
#
# Needs build/datasets/seen and the unpacked captures (models/README.md).
set -euo pipefail
cd "$(dirname "$0")/../.."
model=models/fusion-stream.pt
if [ $# -gt 0 ] && [[ "$1" == *.pt ]]; then model=$1; shift; fi
[ $# -gt 0 ] || { echo "usage: $0 [MODEL] STEPS:CONFIG..."; exit 2; }
out=build/window_sweep
mkdir -p "$out"
take() {  # the first validation take of that content
  local name
  name=$(grep -m1 "_$1_" build/datasets/seen/splits/val.txt)
  (find build/data/bandai2 -name "$name.bvh" || true) | sort | sed -n 1p
}
walk=$(take walk) run=$(take run) turn=$(take walk-turn-left)
for f in "$walk" "$run" "$turn"; do
  [ -n "$f" ] || { echo "unpack the captures first (tools/test.sh does)"; exit 1; }
done
echo "model: $model; validation split, in process, 30 Hz, head + wrists + fingertips"
echo
echo "| steps | config | clips | lower / standing | lower cm | skating % | window newest: lower cm | legs vs pelvis cm (standing) | head cm | tick ms |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for run_spec in "$@"; do
  steps=${run_spec%%:*} config=${run_spec#*:}
  name=$(basename "$config" .json)
  for clip in "windows:build/datasets/seen:3.9:8" "walk:$walk:6:1" "run:$run:6:1" "turn:$turn:6:1"; do
    IFS=: read -r label source seconds sessions <<< "$clip"
    json="$out/$name-$steps-$label.json"
    build/bin/fusion-replay --source "$source" --split val --sessions "$sessions" \
      --in-process "$config" --model "$model" --steps "$steps" --rate 30 --seconds "$seconds" \
      --hands tips --out "$json" > /dev/null
  done
  python3 - "$steps" "$name" "$out/$name-$steps" << 'PY'
import json, sys
steps, name, prefix = sys.argv[1:]
for label in ("windows", "walk", "run", "turn"):
    r = json.load(open(f"{prefix}-{label}.json"))
    newest = r["window_lower_by_age"][0]
    print("| %s | %s | %s | %.2f | %.2f | %.1f | %.1f | %.1f (%.1f) | %.1f | %.0f |" % (
        steps, name, label, r["mpjpe_lower_cm"] / r["mpjpe_lower_standing_cm"],
        r["mpjpe_lower_cm"], 100 * r["skating_ratio"], newest["lower_cm"],
        newest["lower_relative_cm"], newest["standing_relative_cm"], newest["head_cm"],
        r["latency_ms_p50"]))
PY
done
