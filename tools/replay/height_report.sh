#!/usr/bin/env bash
# The body height estimated from the tracking (issue 19): the test split's walking, turning and
# running takes and a held-out two-hand raise, each streamed at eye heights of 1.45, 1.65 and
# 1.85 m (EYES="..." for others; fusion-replay --eye-height: the take scaled about the floor)
# with no height at SessionOpen (--body-height 0), in process at 30 Hz with head, wrists and
# fingertips (the default design, 4 steps a tick). Prints a markdown table: the estimate 5 s in against the truth, its largest change between two
# answers, and the feet's height error while the capture's foot is in contact, with the
# estimate and with the estimate off (the default body's height, as before issue 19).
#
#   [SPLIT=val] tools/replay/height_report.sh [MODEL [SECONDS]]   (default models/fusion-stream.pt, 8 s)
#
# SPLIT=val streams validation takes instead (test_clips.sh): the run to choose a setting on.
#
# Needs build/datasets/seen and the unpacked captures (models/README.md).
set -euo pipefail
cd "$(dirname "$0")/../.."
model=${1:-models/fusion-stream.pt}
seconds=${2:-8}
out=build/height_report
mkdir -p "$out"
echo '{"stream": {"calibrate_height": false}}' > "$out/fixed.json"
source tools/replay/test_clips.sh
echo "model: $model; $split split; in process, 30 Hz, head + wrists + fingertips, no height at SessionOpen"
echo
echo "| eye height m | clip | true height m | estimate at 5 s m | error at 5 s % | error, last second % | largest step mm | feet in contact cm (default body) | lower / standing (default body) |"
echo "|---|---|---|---|---|---|---|---|---|"
for eye in ${EYES:-1.45 1.65 1.85}; do
  for clip in "${clips[@]}"; do
    label=${clip%%:*} source=${clip#*:}
    json="$out/${label// /_}-$eye.json"
    for config in default "$out/fixed.json"; do
      build/bin/fusion-replay --source "$source" --in-process "$config" --model "$model" \
        --rate 30 --seconds "$seconds" --hands tips --eye-height "$eye" --steps 4 --body-height 0 \
        --out "${json%.json}-$(basename "$config" .json).json" > /dev/null
    done
    python3 - "${json%.json}" "$label" << 'PY'
import json, sys
r = json.load(open(sys.argv[1] + "-default.json"))
f = json.load(open(sys.argv[1] + "-fixed.json"))
ratio = lambda x: x["mpjpe_lower_cm"] / x["mpjpe_lower_standing_cm"]
print("| %.2f | %s | %.3f | %.3f | %.1f | %.1f | %.1f | %.2f (%.2f) | %.2f (%.2f) |" % (
    r["eye_height_m"], sys.argv[2], r["body_height_m_true"], r["body_height_m_at_5s"],
    r["height_error_pct_at_5s"], r["height_error_pct_last_s"], r["height_step_max_mm"],
    r["foot_contact_height_error_cm"], f["foot_contact_height_error_cm"], ratio(r), ratio(f)))
PY
  done
done
