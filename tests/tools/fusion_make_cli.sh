#!/usr/bin/env bash
# fusion-make end to end on the default model with a short schedule: a self-contact plan, an
# object in a ManipNet session (scored against its captured hands), a user's object trajectory
# with a grasp file; every output written (BVH, .npz, viewer recording, grasp, report); and the
# errors a user meets first.
# Usage: fusion_make_cli.sh BIN_DIR DATA_DIR MODEL PLANS_DIR
set -euo pipefail
bin=$1
data=$2
model=$3
plans=$4
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
cat > "$out/short.json" <<'JSON'
{"name": "short", "stages": [{"steps": 3, "ddim_steps": 1, "learning_rate": 0.04,
 "warmup": 1, "decay": 2, "weights": {"close": 1, "contact": 1, "likelihood": 0.5}}]}
JSON

"$bin/fusion-make" --model "$model" --plan "$plans/clap_twice.json" --schedule "$out/short.json" \
  --out "$out/plan" > "$out/plan.txt"
for f in clap_twice.bvh clap_twice.npz clap_twice.fsnrec report.json report.md; do
  [ -s "$out/plan/$f" ] || { echo "missing $f"; exit 1; }
done
grep -q '| clap_twice |' "$out/plan.txt"
# The viewer recording starts with its identifier.
head -c 8 "$out/plan/clap_twice.fsnrec" | grep -q "FSNREC1"

# A user's trajectory (JSON, 4 s at 30 fps sliding along X) and a grasp in its frame.
python3 - "$out/cup.json" <<'PY'
import json, sys
poses = [{"position": [0.2 - 0.003 * f, 0.95, 0.35], "rotation": [1, 0, 0, 0]} for f in range(130)]
json.dump({"fps": 30, "poses": poses}, open(sys.argv[1], "w"))
PY
echo '{"frame": 40, "points": {"right_wrist": [-0.05, 0, -0.04], "right_index3": [0.02, 0.02, 0]}}' \
  > "$out/grasp.json"
"$bin/fusion-make" --model "$model" --object "$out/cup.json" --grasp "$out/grasp.json" \
  --schedule "$out/short.json" --out "$out/own" > /dev/null 2>&1
for f in cup.bvh cup.npz cup.fsnrec cup.grasp.json objects.json objects.md; do
  [ -s "$out/own/$f" ] || { echo "missing own/$f"; exit 1; }
done
grep -q '"target_error_cm"' "$out/own/objects.json"

if [ -d "$data/manipnet/teapot2" ]; then
  "$bin/fusion-make" --model "$model" --object "$data/manipnet/teapot2" --windows 1 \
    --schedule "$out/short.json" --out "$out/obj" > "$out/obj.txt" 2>&1
  grep -q '| teapot2 | 1 |' "$out/obj.txt" || { cat "$out/obj.txt"; exit 1; }
  grep -q '"hand_error_cm"' "$out/obj/objects.json"
  ls "$out/obj"/teapot2_*.fsnrec > /dev/null
else
  echo "captures not unpacked under $data: the ManipNet session part skipped"
fi

# Errors.
set +e
"$bin/fusion-make" --model "$model" --object "$out/cup.json" --out "$out/e" 2> "$out/e1.txt"
[ $? -eq 1 ] && grep -q "needs --grasp" "$out/e1.txt" || { cat "$out/e1.txt"; exit 1; }
echo '{"frame": 40, "points": {"right_wirst": [0, 0, 0]}}' > "$out/bad.json"
"$bin/fusion-make" --model "$model" --object "$out/cup.json" --grasp "$out/bad.json" \
  --schedule "$out/short.json" --out "$out/e" 2> "$out/e2.txt"
[ $? -eq 1 ] && grep -q "bad.json: points.right_wirst: unknown keypoint (did you mean right_wrist" \
  "$out/e2.txt" || { cat "$out/e2.txt"; exit 1; }
"$bin/fusion-make" --model "$model" --object "$out" --out "$out/e" 2> "$out/e3.txt"
[ $? -eq 1 ] && grep -q "no ManipNet session" "$out/e3.txt" || { cat "$out/e3.txt"; exit 1; }
"$bin/fusion-make" --model "$model" --plan "$plans/clap_twice.json" --object "$out/cup.json" \
  --out "$out/e" 2> "$out/e4.txt"
[ $? -eq 1 ] && grep -q "give one of --plan, --instruction or --object" "$out/e4.txt" \
  || { cat "$out/e4.txt"; exit 1; }
echo "fusion-make CLI: ok"
