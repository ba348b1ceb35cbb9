#!/usr/bin/env bash
# fusion-train, fusion-sample and fusion-eval end to end on a small real dataset with the tiny
# config: train, stop, resume, sample with a report, evaluate every method; and the errors a
# user meets first.
# Usage: fusion_train_cli.sh BIN_DIR DATA_DIR
set -euo pipefail
bin=$1
data=$2
source "$(dirname "$0")/captures.sh"
require_captures "$data"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

"$bin/fusion-data" prepare --body "$data/bandai2" --hands "$data/manipnet" --out "$out/ds" \
  --limit 20 > /dev/null
"$bin/fusion-train" --data "$out/ds" --config tiny --steps 20 --out "$out/m.pt" --batch 4 \
  --val-every 10 --save-every 10 2> "$out/train.txt"
grep -q "step 20/20" "$out/train.txt"
"$bin/fusion-train" --data "$out/ds" --steps 30 --out "$out/m.pt" --resume "$out/m.pt" \
  2> "$out/resume.txt"
grep -q "resumed .* at step 20" "$out/resume.txt"
grep -q "step 30/30" "$out/resume.txt"
# The loss log keeps the first run's rows and adds the second's; the plot is written next to it.
[ "$(grep -c '^20,' "$out/m.pt.csv")" -eq 1 ] && grep -q '^30,' "$out/m.pt.csv"
grep -q "<svg" "$out/m.pt.svg"
# The reconstruction curve is logged at each validation and kept over the resume; --export
# writes the inference file (the averaged weights, no optimiser state); bf16 steps run.
grep -q '^20,250,' "$out/m.pt.recon.csv" && grep -q '^20,275,' "$out/m.pt.recon.csv" &&
  grep -q '^30,0,' "$out/m.pt.recon.csv"
# A warm restart: a new warm-up and cosine from the checkpoint's step; a later resume keeps
# the checkpoint's options again.
"$bin/fusion-train" --data "$out/ds" --steps 32 --out "$out/m.pt" --resume "$out/m.pt" \
  --restart-schedule --lr 5e-4 --warmup 2 --decay-steps 10 2> "$out/restart.txt"
grep -q "schedule restarted at step 30: peak 0.0005 after 2 warm-up steps, cosine to step 40" \
  "$out/restart.txt"
if grep -q "ignored" "$out/restart.txt"; then echo "restart flags were ignored"; exit 1; fi
"$bin/fusion-train" --data "$out/ds" --steps 33 --out "$out/m.pt" --resume "$out/m.pt" \
  --lr 1e-3 2> "$out/after_restart.txt"
grep -q -- "--lr ignored" "$out/after_restart.txt"
# A branch that trains only the high noise levels; a level past the schedule is refused.
"$bin/fusion-train" --data "$out/ds" --steps 34 --out "$out/m.pt" --resume "$out/m.pt" \
  --restart-schedule --min-level 200 2> "$out/branch.txt"
grep -q "noise levels 200 and up" "$out/branch.txt"
# A branch with a skip path for the nearly clean levels; its resume keeps it.
"$bin/fusion-train" --data "$out/ds" --steps 35 --out "$out/r.pt" --resume "$out/m.pt" \
  --restart-schedule --skip-error 0.1 2> "$out/skip.txt"
grep -q "a skip path with F's error 0.1 from here" "$out/skip.txt"
"$bin/fusion-train" --data "$out/ds" --steps 36 --out "$out/r.pt" --resume "$out/r.pt" \
  --export "$out/r_prior.pt" 2> "$out/skip_resume.txt"
grep -q "step 36/36" "$out/skip_resume.txt"
grep -q "the skip path, F's error 0.1" "$out/skip_resume.txt"
if grep -q "the skip path" "$out/train.txt"; then echo "a skip path without the flag"; exit 1; fi
if "$bin/fusion-train" --data "$out/ds" --steps 37 --out "$out/r.pt" --resume "$out/r.pt" \
  --restart-schedule --skip-error 2 2> "$out/bad_skip.txt"; then
  echo "--skip-error 2 accepted"; exit 1
fi
grep -q -- "--skip-error 2: expected at most 1" "$out/bad_skip.txt"
"$bin/fusion-sample" --model "$out/r_prior.pt" --count 1 --ddim-steps 1 --out "$out/s5" \
  --curve "$out/ds" --report "$out/skip_curve.json" > /dev/null
grep -q '"mpjpe_cm"' "$out/skip_curve.json"
# --init: a new run from an exported prior (r_prior.pt, step 36, with its skip path), at its
# step, under a fresh optimiser and the flags' schedule; the checkpoint it writes resumes.
"$bin/fusion-train" --data "$out/ds" --init "$out/r_prior.pt" --steps 39 --out "$out/i.pt" \
  --lr 1e-4 --warmup 2 --decay-steps 10 2> "$out/init.txt"
grep -q "a new run from .*r_prior.pt at step 36: peak 0.0001 after 2 warm-up steps, cosine to step 46" \
  "$out/init.txt"
grep -q "step 39/39" "$out/init.txt" && grep -q "the skip path, F's error 0.1" "$out/init.txt"
"$bin/fusion-train" --data "$out/ds" --steps 40 --out "$out/i.pt" --resume "$out/i.pt" \
  2> "$out/init_resume.txt"
grep -q "resumed .* at step 39" "$out/init_resume.txt" && grep -q "step 40/40" "$out/init_resume.txt"
# --grow-layers: the same prior two layers deeper, the checkpoint it writes the deeper one's.
"$bin/fusion-train" --data "$out/ds" --init "$out/r_prior.pt" --grow-layers 2 --steps 37 \
  --out "$out/g.pt" --lr 1e-4 --warmup 2 --decay-steps 10 2> "$out/grow.txt"
grep -q "encoder layers, 2 of them new" "$out/grow.txt" && grep -q "step 37/37" "$out/grow.txt"
"$bin/fusion-train" --data "$out/ds" --steps 38 --out "$out/g.pt" --resume "$out/g.pt" \
  2> "$out/grow_resume.txt"
grep -q "step 38/38" "$out/grow_resume.txt"
# The checkpoint is the deeper network's: more parameters than the prior's run, and the same again
# on the resume.
params() { grep -o "[0-9]* parameters" "$1" | sed -n 1p; }
[ "$(params "$out/grow.txt")" != "$(params "$out/init.txt")" ] || { echo "--grow-layers: no new parameters"; exit 1; }
[ "$(params "$out/grow.txt")" = "$(params "$out/grow_resume.txt")" ] || { echo "the deeper checkpoint resumed at another size"; exit 1; }
if "$bin/fusion-train" --data "$out/ds" --init "$out/r_prior.pt" --grow-layers 17 --steps 37 \
  --out "$out/g2.pt" 2> "$out/bad_grow_count.txt"; then
  echo "--grow-layers 17 accepted"; exit 1
fi
grep -q -- "--grow-layers 17: expected at most 16" "$out/bad_grow_count.txt"
if "$bin/fusion-train" --data "$out/ds" --steps 39 --out "$out/g.pt" --resume "$out/g.pt" \
  --grow-layers 1 2> "$out/bad_grow.txt"; then
  echo "--grow-layers with --resume accepted"; exit 1
fi
grep -q -- "--grow-layers: only with --init" "$out/bad_grow.txt"
if "$bin/fusion-train" --data "$out/ds" --init "$out/r_prior.pt" --resume "$out/i.pt" --steps 41 \
  --out "$out/i.pt" 2> "$out/bad_init.txt"; then
  echo "--init with --resume accepted"; exit 1
fi
grep -q -- "--init and --resume: one or the other" "$out/bad_init.txt"
# --device: one it does not know is named; cuda either trains (a CUDA LibTorch with a GPU) or says
# why not.
if "$bin/fusion-train" --data "$out/ds" --steps 35 --out "$out/d.pt" --resume "$out/m.pt" \
  --device tpu 2> "$out/bad_device.txt"; then
  echo "--device tpu accepted"; exit 1
fi
grep -q -- "--device 'tpu': expected cpu or cuda" "$out/bad_device.txt"
if "$bin/fusion-train" --data "$out/ds" --steps 37 --out "$out/d.pt" --resume "$out/m.pt" \
  --device cuda 2> "$out/cuda.txt"; then
  grep -q "step 37/37" "$out/cuda.txt"
else
  grep -q -- "--device cuda: this build's LibTorch sees no CUDA device" "$out/cuda.txt"
fi
if "$bin/fusion-train" --data "$out/ds" --steps 35 --out "$out/m.pt" --resume "$out/m.pt" \
  --restart-schedule --min-level 300 2> "$out/bad_level.txt"; then
  echo "--min-level 300 accepted"; exit 1
fi
grep -q -- "--min-level 300: expected a whole level below 300" "$out/bad_level.txt"
# A branch with the pelvis at a finer scale; a fresh run, whose statistics are its dataset's,
# refuses it.
"$bin/fusion-train" --data "$out/ds" --steps 35 --out "$out/rs.pt" --resume "$out/m.pt" \
  --restart-schedule --rescale-root 2 2> "$out/rescale.txt"
grep -q "the pelvis's place normalised by its spread / 2 from here" "$out/rescale.txt"
grep -q "step 35/35" "$out/rescale.txt"
if "$bin/fusion-train" --data "$out/ds" --config tiny --steps 2 --out "$out/rf.pt" --batch 4 \
  --rescale-root 2 2> "$out/bad_rescale.txt"; then
  echo "--rescale-root accepted on a fresh run"; exit 1
fi
grep -q -- "--rescale-root: only a branch of a trained run" "$out/bad_rescale.txt"
# Sub-window steps (--crop-frames): the flags are kept in the checkpoint, and a resume without
# them goes on with them; the 40-frame curve is measured alone and in context.
"$bin/fusion-train" --data "$out/ds" --config tiny --steps 6 --out "$out/c.pt" --batch 4 \
  --val-every 3 --save-every 3 --crop-frames 40 --crop-share 1 2> "$out/crop.txt"
grep -q "100% of the steps on sub-windows of 40 frames" "$out/crop.txt"
grep -q "step 6/6" "$out/crop.txt"
# The small set's short runs are partial windows, and the sub-window steps draw from them.
grep -Eq "[1-9][0-9]* of [1-9][0-9]* partial training windows \(short clips that move\)" \
  "$out/crop.txt"
"$bin/fusion-train" --data "$out/ds" --steps 8 --out "$out/c.pt" --resume "$out/c.pt" \
  2> "$out/crop_resume.txt"
grep -q "100% of the steps on sub-windows of 40 frames" "$out/crop_resume.txt"
grep -q "step 8/8" "$out/crop_resume.txt"
"$bin/fusion-sample" --model "$out/c.pt" --count 1 --ddim-steps 1 --out "$out/s4" \
  --curve "$out/ds" --curve-frames 40 --report "$out/crop_curve.json" \
  > /dev/null
grep -q '"in_context_mpjpe_cm"' "$out/crop_curve.json"
"$bin/fusion-train" --data "$out/ds" --config tiny --steps 4 --out "$out/b.pt" --batch 4 \
  --val-every 2 --save-every 2 --precision bf16 --export "$out/b_prior.pt" 2> "$out/bf16.txt"
grep -q "step 4/4" "$out/bf16.txt"
[ "$(stat -c %s "$out/b_prior.pt")" -lt "$(stat -c %s "$out/b.pt")" ]
"$bin/fusion-sample" --model "$out/b_prior.pt" --count 1 --ddim-steps 1 --out "$out/s3" \
  --curve "$out/ds" --report "$out/curve.json" > "$out/curve.txt"
grep -q '"sensitivity"' "$out/curve.json" && grep -q "ramp" "$out/curve.txt"

"$bin/fusion-sample" --model "$out/m.pt" --count 2 --ddim-steps 3 --out "$out/samples" \
  --data "$out/ds" --report "$out/report.json"
[ -f "$out/samples/sample_000.bvh" ] && [ -f "$out/samples/sample_001.npz" ]
"$bin/fusion-sample" --model "$out/m.pt" --count 1 --ddim-steps 1 --out "$out/one/walk.bvh" \
  > /dev/null
[ -f "$out/one/walk_000.bvh" ] && [ -f "$out/one/walk_000.npz" ]
grep -q '"foot_skating_ratio"' "$out/report.json"
"$bin/fusion-data" convert "$out/samples/sample_000.npz" --out "$out/back.bvh" > /dev/null

# fusion-eval: every method on two windows (a short schedule for the DNO ones), one report.
cat > "$out/short.json" <<'JSON'
{"name": "short", "stages": [{"steps": 4, "ddim_steps": 2, "learning_rate": 0.04,
 "warmup": 1, "decay": 2, "weights": {"close": 1, "likelihood": 0.5, "orientation": 1}}]}
JSON
for method in ik sequential short; do
  extra=()
  [ "$method" != ik ] && extra=(--schedule "$out/short.json")
  [ "$method" = sequential ] || [ "$method" = ik ] || method=paper
  "$bin/fusion-eval" --model "$out/m.pt" --data "$out/ds" --split train --task vr \
    --method "$method" "${extra[@]}" --max-windows 2 --batch 2 --out "$out/eval/report.json" \
    2> /dev/null
done
grep -q '| ik |' "$out/eval/report.md" && grep -q '| sequential |' "$out/eval/report.md" \
  && grep -q '| short |' "$out/eval/report.md"
grep -q '"mpjpe_lower_cm"' "$out/eval/report.json" && grep -q '"capture_jitter"' "$out/eval/report.json"
grep -q "jitter (capture)" "$out/eval/report.md"
# Every window's figures are listed, by its row in the split's windows.csv, and the worst named.
python3 -c 'import json, sys
m = json.load(open(sys.argv[1]))["results"]["vr"]["ik"]
r = m["per_window"]
assert [w["window"] > 0 for w in r] == [False, True], r
# Each window has every per-window figure, whose means are the figures of the method.
for k in ("avg_error_cm", "loc_err_5", "skating_ratio", "mpjpe_hands_cm", "mpjve_cm_s", "jitter"):
    assert abs(sum(w[k] for w in r) / len(r) - m[k]) < 1e-6 * max(1, abs(m[k])), (k, m[k], r)' \
  "$out/eval/report.json"
grep -Eq -- "- ik: worst window [0-9]+, avg error" "$out/eval/report.md"
# One window again, by that number: its figures are the list's.
last=$(python3 -c 'import json, sys
print(json.load(open(sys.argv[1]))["results"]["vr"]["ik"]["per_window"][1]["window"])' \
  "$out/eval/report.json")
"$bin/fusion-eval" --model "$out/m.pt" --data "$out/ds" --split train --task vr --method ik \
  --window "$last" --out "$out/one/report.json" 2> /dev/null
python3 -c 'import json, sys
a = json.load(open(sys.argv[1]))["results"]["vr"]["ik"]["per_window"][1]
b = json.load(open(sys.argv[2]))["results"]["vr"]["ik"]
assert b["windows"] == 1 and b["per_window"][0]["window"] == a["window"], b
assert abs(b["avg_error_cm"] - a["avg_error_cm"]) < 1e-6, (a, b)' \
  "$out/eval/report.json" "$out/one/report.json"

# Errors: a missing dataset, a wrong config, a corrupt checkpoint.
set +e
"$bin/fusion-train" --data "$out/none" --config tiny --steps 1 --out "$out/x.pt" 2> "$out/e1.txt"
[ $? -eq 1 ] && grep -q "run fusion-data prepare first" "$out/e1.txt" || { cat "$out/e1.txt"; exit 1; }
"$bin/fusion-train" --data "$out/ds" --config enormous --steps 1 --out "$out/x.pt" 2> "$out/e2.txt"
[ $? -eq 1 ] && grep -q "not a size name" "$out/e2.txt" || { cat "$out/e2.txt"; exit 1; }
for frames in 1 120; do
  "$bin/fusion-train" --data "$out/ds" --config tiny --steps 1 --out "$out/x.pt" \
    --crop-frames "$frames" 2> "$out/e5.txt"
  [ $? -eq 1 ] && grep -q -- "--crop-frames $frames: not in \[2, 119\]" "$out/e5.txt" \
    || { cat "$out/e5.txt"; exit 1; }
done
"$bin/fusion-sample" --model "$out/m.pt" --count 1 --ddim-steps 1 --out "$out/s5" \
  --curve "$out/ds" --curve-frames 1 > /dev/null 2> "$out/e6.txt"
[ $? -eq 1 ] && grep -q -- "--curve-frames 1: not in \[2, 120\]" "$out/e6.txt" \
  || { cat "$out/e6.txt"; exit 1; }
echo "garbage" > "$out/bad.pt"
"$bin/fusion-sample" --model "$out/bad.pt" --count 1 --ddim-steps 1 --out "$out/s2" 2> "$out/e3.txt"
[ $? -eq 1 ] && grep -q "not a readable fusion checkpoint" "$out/e3.txt" || { cat "$out/e3.txt"; exit 1; }
"$bin/fusion-eval" --model "$out/m.pt" --data "$out/ds" --task knee --method ik \
  --out "$out/e.json" 2> "$out/e4.txt"
[ $? -eq 1 ] && grep -q "unknown task 'knee'" "$out/e4.txt" || { cat "$out/e4.txt"; exit 1; }
"$bin/fusion-eval" --model "$out/m.pt" --data "$out/ds" --split train --task vr --method ik \
  --window 100000 --out "$out/e.json" 2> "$out/e7.txt"
[ $? -eq 1 ] && grep -q -- "--window 100000: not a window of split 'train'" "$out/e7.txt" \
  || { cat "$out/e7.txt"; exit 1; }
echo "fusion-train / fusion-sample / fusion-eval CLI: ok"
