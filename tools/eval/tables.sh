#!/usr/bin/env bash
# Runs the evaluation behind README.md's results tables, most important first, and resumes:
# an entry already in a report is skipped, so a stopped run picks up where it was.
#
#   [UPTO=report] tools/eval/tables.sh [MODEL] [DATA] [OUT_DIR]
#
# Defaults: models/fusion-stream.pt, build/datasets/seen, build/eval. Writes
#   OUT_DIR/report.json (.md): every task with ik (64 windows) and fast (16 windows);
#   OUT_DIR/vr8.json (.md): the VR task with ik, fast and paper on the same 8 windows (the
#     targets' comparison), and the sequential ablation on 2 of them;
#   OUT_DIR/paper1_<task>.json (.md): the paper schedule on 1 window of every other task;
#   OUT_DIR/paper2.json (.md): the paper schedule on 2 windows of every other task.
set -euo pipefail
cd "$(dirname "$0")/../.."
model=${1:-models/fusion-stream.pt}
data=${2:-build/datasets/seen}
dir=${3:-build/eval}
eval_bin=build/bin/fusion-eval
mkdir -p "$dir"

done_already() {  # report task method
  [[ -f $1 ]] && python3 - "$1" "$2" "$3" << 'PY'
import json, sys
r = json.load(open(sys.argv[1]))
sys.exit(0 if sys.argv[3] in r.get("results", {}).get(sys.argv[2], {}) else 1)
PY
}

run() {  # report task method windows batch
  if done_already "$1" "$2" "$3"; then echo "skip $2/$3 (in $1)"; return; fi
  echo "+ $eval_bin --model $model --data $data --split test --task $2 --method $3" \
       "--max-windows $4 --batch $5 --out $1"
  "$eval_bin" --model "$model" --data "$data" --split test --task "$2" --method "$3" \
              --max-windows "$4" --batch "$5" --out "$1"
}

tasks=(vr pelvis head left_wrist right_wrist left_foot right_foot all_joints fingertips)
for t in "${tasks[@]}"; do run "$dir/report.json" "$t" ik 64 64; done
for t in "${tasks[@]}"; do run "$dir/report.json" "$t" fast 16 16; done
# UPTO=report stops here: the paper schedule below costs 5-10 CPU minutes a window.
if [ "${UPTO:-}" = report ]; then exit 0; fi
for m in ik fast paper; do run "$dir/vr8.json" vr "$m" 8 8; done
run "$dir/vr8.json" vr sequential 2 2
# The paper schedule on 1 window of every other task, one report each (runs can go in parallel).
for t in fingertips all_joints head pelvis left_wrist right_wrist left_foot right_foot; do
  run "$dir/paper1_$t.json" "$t" paper 1 1
done
for t in fingertips all_joints head pelvis left_wrist right_wrist left_foot right_foot; do
  run "$dir/paper2.json" "$t" paper 2 2
done
