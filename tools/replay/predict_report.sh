#!/usr/bin/env bash
# Poses for the display time (issue 19): the test split's walking, turning and running takes and
# a held-out two-hand raise at 90 Hz with head, wrists and fingertips, each answer scored
# against the capture LOOK ms after its tracker frame (when a headset shows it), with frames
# that say so (predicted_display_time_us: the service answers for that time) and without (the
# current pose, the baseline), for look-aheads of 20 and 40 ms. The floor is the error at each
# tracker frame's own time (no look-ahead) over the current pose's: what no prediction of the
# trackers removes (the legs' and the spine's error at every time). In process (the same figures
# every run; 4 steps a tick), then once through fusion-serve on loopback for the latency.
#
#   [SPLIT=val] [SETTINGS=FILE.json] tools/replay/predict_report.sh [MODEL [SECONDS]]   (default models/fusion-stream.pt, 8 s)
#
# SPLIT=val streams validation takes instead (test_clips.sh): the run to choose a setting on.
# SETTINGS=FILE.json runs the in-process part on those settings (fusion-replay --in-process)
# instead of the defaults.
#
# Needs build/datasets/seen and the unpacked captures (models/README.md).
set -euo pipefail
cd "$(dirname "$0")/../.."
model=${1:-models/fusion-stream.pt}
seconds=${2:-8}
settings=${SETTINGS:-default}
out=build/predict_report
mkdir -p "$out"
source tools/replay/test_clips.sh
echo "model: $model; settings: $settings; $split split; in process, 90 Hz, head + wrists + fingertips; error against the capture at the display time"
echo
echo "| look-ahead ms | clip | MPJPE cm: predicted (current) | ratio | floor | head + wrists cm: predicted (current) | ratio | jitter: predicted (current) | ratio |"
echo "|---|---|---|---|---|---|---|---|---|"
for clip in "${clips[@]}"; do
  label=${clip%%:*} source=${clip#*:}
  build/bin/fusion-replay --source "$source" --in-process "$settings" --model "$model" --steps 4 \
    --rate 90 --seconds "$seconds" --hands tips --predict no --out "$out/${label// /_}-0.json" > /dev/null
done
for look in 20 40; do
  for clip in "${clips[@]}"; do
    label=${clip%%:*} source=${clip#*:}
    base="$out/${label// /_}-$look"
    for predict in yes no; do
      build/bin/fusion-replay --source "$source" --in-process "$settings" --model "$model" \
        --steps 4 --rate 90 --seconds "$seconds" --hands tips --look-ahead-ms "$look" \
        --predict "$predict" --out "$base-$predict.json" > /dev/null
    done
    python3 - "$base" "$look" "$label" "$out/${label// /_}-0.json" << 'PY'
import json, sys
p = json.load(open(sys.argv[1] + "-yes.json"))
c = json.load(open(sys.argv[1] + "-no.json"))
own = json.load(open(sys.argv[4]))
row = [sys.argv[2], sys.argv[3]]
for key in ("mpjpe_cm", "head_wrists_error_cm", "jitter"):
    fmt = "%.0f (%.0f)" if key == "jitter" else "%.2f (%.2f)"
    row += [fmt % (p[key], c[key]), "%.3f" % (p[key] / c[key])]
    if key == "mpjpe_cm":
        row.append("%.2f" % (own[key] / c[key]))
print("| " + " | ".join(row) + " |")
PY
  done
done
echo
# The latency through the service, predicting 40 ms ahead.
source tools/replay/serve_lib.sh
start_service "$out/serve.log" --model "$model"
build/bin/fusion-replay --source "$walk" --endpoint "$zin" --rate 90 --seconds "$seconds" \
  --hands tips --look-ahead-ms 40 --out "$out/service.json" > /dev/null
python3 - "$out/service.json" "${clips[0]%%:*}" << 'PY'
import json, sys
r = json.load(open(sys.argv[1]))
print("Through fusion-serve (%s, 40 ms ahead, 90 Hz): %d of %d answered, latency p50 "
      "%.2f ms, p99 %.2f ms; MPJPE at the display time %.2f cm" % (sys.argv[2],
          r["poses_received"], r["frames_sent"], r["latency_ms_p50"], r["latency_ms_p99"],
          r["mpjpe_cm"]))
PY
