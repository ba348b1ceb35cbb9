#!/usr/bin/env bash
# fusion-data end to end: convert a real take BVH -> .npz -> SMPL-X BVH, check fidelity, render,
# prepare a small dataset, and bad arguments. Usage: fusion_data_cli.sh FUSION_DATA DATA_DIR
set -euo pipefail
tool=$1
data=$2
source "$(dirname "$0")/captures.sh"
require_captures "$data"
take=$data/bandai2/data/dataset-2_walk_normal_001.bvh
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

"$tool" convert "$take" --out "$out/walk.npz"
"$tool" convert "$out/walk.npz" --out "$out/walk_smplx.bvh"
head -3 "$out/walk_smplx.bvh" | grep -q "ROOT pelvis"
# The SMPL-X BVH retargets back with no error beyond rounding.
"$tool" fidelity "$out/walk_smplx.bvh" | tee "$out/fidelity.txt"
awk '/legs|arms|spine/ { if ($NF + 0 > 0.05) { print "error too large: " $0; exit 1 } }' \
  "$out/fidelity.txt"
# A captured walk: the pelvis at walking pace, the feet planted (low, and not sliding while low).
"$tool" feet "$out/walk_smplx.bvh" | tee "$out/feet.txt"
feet=$(sed -n 's/.*skating \([0-9.]*\)%, feet below 5 cm on \([0-9]*\)% .* the pelvis \([0-9.]*\) cm.*/\1 \2 \3/p' \
  "$out/feet.txt")
[ -n "$feet" ] || { echo "feet: no figures"; exit 1; }
echo "$feet" | awk '{ if (!($1 < 2 && $2 > 20 && $3 > 50 && $3 < 200)) { print "feet: " $0; exit 1 } }'
"$tool" render "$take" --hands "$data/manipnet/cup1/leftHand.bvh" --frames 0,10 --out "$out/f.svg"
grep -q "<svg" "$out/f.svg"
"$tool" prepare --body "$data/bandai2" --hands "$data/manipnet" --out "$out/ds" --limit 5 \
  | tee "$out/prepare.txt"
grep -q '"format": "fusion-dataset"' "$out/ds/dataset.json"
# Composite arms: the report says how many, the header keeps it.
"$tool" prepare --body "$data/bandai2" --hands "$data/manipnet" --out "$out/arms" --limit 5 \
  --arm-swaps 1 | tee "$out/arms.txt"
grep -q "composites [1-9][0-9]* for [1-9][0-9]* standing training windows" "$out/arms.txt"
grep -q '"arm_swaps": 1.0' "$out/arms/dataset.json"

# Bad arguments: exit code 2 and a message; a bad file: exit code 1 naming it.
set +e
"$tool" convert "$take" --bogus x 2> "$out/err.txt"
[ $? -eq 2 ] && grep -q "unknown argument '--bogus'" "$out/err.txt" || { cat "$out/err.txt"; exit 1; }
printf 'HIERARCHY\nROOT Hips\n{\nOFFSET 0 zero 0\n' > "$out/bad.bvh"
"$tool" convert "$out/bad.bvh" --out "$out/bad.npz" 2> "$out/err.txt"
[ $? -eq 1 ] && grep -q "bad.bvh:4: expected a number, found 'zero'" "$out/err.txt" \
  || { cat "$out/err.txt"; exit 1; }
# A bad value: exit code 1 and the flag.
"$tool" prepare --body "$data/bandai2" --hands "$data/manipnet" --out "$out/bad" \
  --arm-swaps -1 2> "$out/err.txt"
[ $? -eq 1 ] && grep -q "arm-swaps: '-1' is not a number >= 0" "$out/err.txt" \
  || { cat "$out/err.txt"; exit 1; }
echo "fusion-data CLI: ok"
