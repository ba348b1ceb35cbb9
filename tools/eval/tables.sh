#!/usr/bin/env bash
# Runs the evaluation behind README.md's results tables, most important first, and resumes:
# an entry already in the report is skipped, so a stopped run picks up where it was.
#
#   tools/eval/tables.sh [MODEL] [DATA] [OUT]
#
# Defaults: models/fusion-stream.pt, build/datasets/full, build/eval/report.json.
set -euo pipefail
cd "$(dirname "$0")/../.."
model=${1:-models/fusion-stream.pt}
data=${2:-build/datasets/full}
out=${3:-build/eval/report.json}
eval_bin=build/bin/fusion-eval
mkdir -p "$(dirname "$out")"

done_already() {  # task method
  [[ -f $out ]] && python3 - "$out" "$1" "$2" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
sys.exit(0 if sys.argv[3] in r.get("results", {}).get(sys.argv[2], {}) else 1)
PY
}

run() {  # task method windows batch
  if done_already "$1" "$2"; then echo "skip $1/$2 (in $out)"; return; fi
  echo "+ $eval_bin --model $model --data $data --split test --task $1 --method $2" \
       "--max-windows $3 --batch $4 --out $out"
  "$eval_bin" --model "$model" --data "$data" --split test --task "$1" --method "$2" \
              --max-windows "$3" --batch "$4" --out "$out"
}

tasks=(vr pelvis head left_wrist right_wrist left_foot right_foot all_joints fingertips)
for t in "${tasks[@]}"; do run "$t" ik 64 64; done
for t in "${tasks[@]}"; do run "$t" fast 16 16; done
run vr paper 8 8
run vr sequential 4 4
run fingertips sequential 4 4
for t in fingertips all_joints head pelvis left_wrist right_wrist left_foot right_foot; do
  run "$t" paper 4 4
done
