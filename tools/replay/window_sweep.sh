#!/usr/bin/env bash
# Streaming settings compared on the validation split, in process (fusion-replay --in-process):
# no sockets and no scheduler, a fixed number of optimiser steps a tick, the same figures on
# every run. For each "STEPS:CONFIG" (CONFIG a fusion-serve config with a "stream" object, or
# "default"), the seen categories' validation windows (8 sessions of 3.9 s; a 4 s window clip
# would go on past its end) and validation walk, run, turn, one-hand wave and one-hand raise
# takes (6 s each; the last two stand, as the held-out categories do), at 30 Hz with head, wrists
# and fingertips. Prints a markdown table: the answered stream's lower body against standing legs,
# the answered legs' shape (each pose's pelvis on the capture's, and the standing legs' the same
# way) and the answered pelvis's distance, its skating and its jitter over the capture's, the
# solved window's newest frame (world and pelvis-relative legs, head), the toes' height error
# where the capture's feet are down (and its sign: + above the capture's) and the median tick.
# TAKES=N streams the first N validation takes of each content instead of one and gives each
# figure's mean over them, with the ratio's range (one take's figures move with the feedback
# between ticks: a comparison of priors or settings needs several). ONLY="wave raise" streams
# only the contents named (a quick look; the comparisons in the README stream them all).
# ONLY=held streams the held-out categories instead (every style's take 003 of the two-hand wave
# and raise, 14 takes; test-split takes of build/datasets/unseen, to compare priors on content
# they were not trained on: never to choose settings).
# RATE=HZ sends the trackers at that rate instead of 30 (the service's tables stream at 90; the
# feet's plant depends on the answer rate).
# REPLAY=BINARY streams with another build of fusion-replay (an earlier commit's, to compare code
# rather than settings; name its config differently, the reports are named after the model and
# the config).
#
#   [TAKES=N] tools/replay/window_sweep.sh [MODEL] STEPS:CONFIG...
#
# Needs build/datasets/seen and the unpacked captures (models/README.md).
set -euo pipefail
cd "$(dirname "$0")/../.."
model=models/fusion-stream.pt
if [ $# -gt 0 ] && [[ "$1" == *.pt ]]; then model=$1; shift; fi
[ $# -gt 0 ] || { echo "usage: $0 [MODEL] STEPS:CONFIG..."; exit 2; }
out=build/window_sweep
mkdir -p "$out"
takes=${TAKES:-1}
take() {  # the K-th validation take of that content
  local name
  name=$(grep "_$1_" build/datasets/seen/splits/val.txt | sed -n "$2p")
  [ -n "$name" ] || return 0
  (find build/data/bandai2 -name "$name.bvh" || true) | sort | sed -n 1p
}
only=${ONLY:-windows walk run turn wave raise}
wanted() { [[ " $only " == *" $1 "* ]]; }
for label in $only; do
  [[ " windows walk run turn wave raise held " == *" $label "* ]] ||
    { echo "ONLY: unknown content '$label' (windows walk run turn wave raise held)"; exit 2; }
done
clips=()
if wanted windows; then clips+=("windows:build/datasets/seen:3.9:8:1"); fi
for k in $(seq "$takes"); do
  for content in walk:walk run:run turn:walk-turn-left wave:wave-right-hand raise:raise-up-left-hand; do
    wanted "${content%%:*}" || continue
    f=$(take "${content#*:}" "$k")
    [ -n "$f" ] || { echo "unpack the captures first (tools/test.sh does)"; exit 1; }
    clips+=("${content%%:*}:$f:6:1:$k")
  done
done
held=0
if wanted held; then
  for category in wave-both-hands raise-up-both-hands; do
    for style in active elderly exhausted feminine masculine normal youthful; do
      f=$(find build/data/bandai2 -name "dataset-2_${category}_${style}_003.bvh" | sed -n 1p)
      [ -n "$f" ] || { echo "unpack the captures first (tools/test.sh does)"; exit 1; }
      held=$((held + 1))
      clips+=("held:$f:6:1:$held")
    done
  done
fi
rate=${RATE:-30}
echo "model: $model; validation split (held: the held-out categories), in process, $rate Hz, head + wrists + fingertips"
echo
echo "| steps | config | clips | lower / standing | lower cm | answered: legs vs pelvis cm (standing) | pelvis cm | skating % | jitter / capture's | window newest: lower cm | legs vs pelvis cm (standing) | head cm | feet in contact cm (bias) | tick ms |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
for run_spec in "$@"; do
  steps=${run_spec%%:*} config=${run_spec#*:}
  name=$(basename "$config" .json)
  prefix=$out/$(basename "$model" .pt)-$name-$steps
  [ "$rate" = 30 ] || prefix=$prefix-${rate}hz
  for clip in "${clips[@]}"; do
    IFS=: read -r label source seconds sessions k <<< "$clip"
    json="$prefix-$label-$k.json"
    "${REPLAY:-build/bin/fusion-replay}" --source "$source" --split val --sessions "$sessions" \
      --in-process "$config" --model "$model" --steps "$steps" --rate "$rate" --seconds "$seconds" \
      --hands tips --out "$json" > /dev/null
  done
  python3 - "$steps" "$name" "$prefix" "$takes" "$only" "$held" << 'PY'
import json, statistics, sys
steps, name, prefix, takes, only, held = sys.argv[1:]
for label in only.split():
    rs = [json.load(open(f"{prefix}-{label}-{k}.json"))
          for k in range(1, 2 if label == "windows" else
                         int(held if label == "held" else takes) + 1)]
    mean = lambda f: statistics.mean(f(r) for r in rs)
    ratios = [r["mpjpe_lower_cm"] / r["mpjpe_lower_standing_cm"] for r in rs]
    ratio = "%.2f" % statistics.mean(ratios)
    if len(rs) > 1: ratio += " (%.2f-%.2f)" % (min(ratios), max(ratios))
    newest = lambda key: mean(lambda r: r["window_lower_by_age"][0][key])
    # Reports written before the answered legs' split have none of it: nan.
    answered = lambda key: mean(lambda r: r.get(key, float("nan")))
    print("| %s | %s | %s | %s | %.2f | %.1f (%.1f) | %.1f | %.1f | %.2f | %.1f | %.1f (%.1f) | %.1f | %.2f (%+.2f) | %.0f |" % (
        steps, name, label if len(rs) == 1 else f"{label} x{len(rs)}", ratio,
        mean(lambda r: r["mpjpe_lower_cm"]), answered("mpjpe_lower_relative_cm"),
        answered("mpjpe_lower_standing_relative_cm"), answered("pelvis_error_cm"),
        100 * mean(lambda r: r["skating_ratio"]),
        mean(lambda r: r["jitter"] / max(r["capture_jitter"], 1e-9)),
        newest("lower_cm"), newest("lower_relative_cm"), newest("standing_relative_cm"),
        newest("head_cm"), mean(lambda r: r["foot_contact_height_error_cm"]),
        mean(lambda r: r["foot_contact_height_bias_cm"]), mean(lambda r: r["latency_ms_p50"])))
PY
done
