#!/usr/bin/env bash
# The figures of the prior issue and the streaming issue for one model, in one run, on both
# splits: the seen categories' test split (build/datasets/seen) and the held-out categories
# (build/datasets/unseen: every wave-both-hands and raise-up-both-hands take).
#
#   tools/eval/prior_report.sh [MODEL] [OUT_DIR] [STREAM_SECONDS]
#
# DESIGNS="a.json b.json" streams only those designs (default: all of tools/replay/designs);
# BENCH=no leaves the benchmarks out; OFFLINE=no leaves out what never streams (samples, the VR
# task, window 0), whose files OUT_DIR must then hold already.
# Defaults: models/fusion-stream.pt, build/prior_report, 15. Writes OUT_DIR/
#   samples.json    64 samples at K = 10 against real validation motion, and the reconstruction
#                   curve and noise sensitivity on both test splits (fusion-sample --curve);
#   vr_seen.json, vr_unseen.json (.md)   the VR task on 8 windows of each split: ik, fast in
#                   FP32 and in bf16 (fusion-eval);
#   window0_seen.json, window0_unseen.json   `fast` on the test window the design report streams;
#   val_designs.md  the streaming designs on the validation split (the run a default is chosen
#                   on: tools/replay/design_report.sh with SPLIT=val);
#   designs/report.md                    the streaming designs on the test split and the
#                   held-out categories (the tables);
#   sessions8.json  8 sessions at 30 Hz on the seen test windows, the default design;
#   bench.txt       the training step in both precisions and the tick of each design.
set -euo pipefail
cd "$(dirname "$0")/../.."
model=${1:-models/fusion-stream.pt}
out=${2:-build/prior_report}
seconds=${3:-15}
bin=build/bin
mkdir -p "$out"
offline() {  # what never streams
  echo "+ fusion-sample --curve" >&2
  "$bin/fusion-sample" --model "$model" --count 64 --ddim-steps 10 --out "$out/samples" \
    --data build/datasets/seen --curve build/datasets/seen,build/datasets/unseen \
    --report "$out/samples.json" | tee "$out/samples.txt"
  for split in seen unseen; do
    for method in ik fast fast_bf16 fast_mixed; do
      precision=fp32 m=$method
      [ "$method" = fast_bf16 ] && precision=bf16 m=fast
      [ "$method" = fast_mixed ] && precision=mixed m=fast
      echo "+ fusion-eval $split $method" >&2
      "$bin/fusion-eval" --model "$model" --data "build/datasets/$split" --split test --task vr \
        --method "$m" --precision "$precision" --max-windows 8 --batch 8 \
        --out "$out/vr_$split.json"
    done
  done
  # The offline `fast` schedule on window 0 of each split: the window the design report streams.
  for split in seen unseen; do
    "$bin/fusion-eval" --model "$model" --data "build/datasets/$split" --split test --task vr \
      --method fast --max-windows 1 --batch 1 --out "$out/window0_$split.json"
  done
}
if [ "${OFFLINE:-yes}" != no ]; then
  offline
else
  for f in samples.json vr_seen.md vr_unseen.md window0_seen.json window0_unseen.json; do
    [ -e "$out/$f" ] || { echo "OFFLINE=no: $out/$f is missing" >&2; exit 2; }
  done
fi
# shellcheck disable=SC2086
SPLIT=val bash tools/replay/design_report.sh "$seconds" "$model" ${DESIGNS:-} > /dev/null
cp build/design_report/report.md "$out/val_designs.md"
# shellcheck disable=SC2086
bash tools/replay/design_report.sh "$seconds" "$model" ${DESIGNS:-} > /dev/null
rm -rf "$out/designs"
cp -r build/design_report "$out/designs"
source tools/replay/serve_lib.sh
start_service "$out/serve8.log" --model "$model"
"$bin/fusion-replay" --source build/datasets/seen --endpoint "$zin" --rate 30 --sessions 8 \
  --hands tips --seconds 15 --out "$out/sessions8.json" > "$out/sessions8.txt"
kill "$pid" 2> /dev/null || true
wait "$pid" 2> /dev/null || true
if [ "${BENCH:-yes}" != no ]; then
  "$bin/fusion-bench" --benchmark_filter='TrainStep|StreamTickDesign|DenoiserForward' \
    --benchmark_repetitions=3 --benchmark_report_aggregates_only=true > "$out/bench.txt"
fi
cat "$out/vr_seen.md" "$out/vr_unseen.md" "$out/val_designs.md" "$out/designs/report.md" \
  "$out/sessions8.txt"
if [ -f "$out/bench.txt" ]; then cat "$out/bench.txt"; fi
