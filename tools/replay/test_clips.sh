# Sourced by the issue-19 reports (height_report.sh, predict_report.sh): sets walk, turn and run
# (the first take of each of those seen categories in the split) and raise (a held-out two-hand
# raise), the unpacked Bandai-Namco BVH files, and clips ("LABEL:FILE" for each); exits when the
# captures are not unpacked. SPLIT=val takes the validation split's walk, turn and run instead,
# and its first one-hand raise for the raise (the held-out categories are test data only): the
# clips to choose a setting on. The reports' tables are the test split's.
take() {  # the first unpacked Bandai-Namco take whose name matches
  (find build/data/bandai2 -name "$1" || true) | sort | sed -n 1p
}
split=${SPLIT:-test}
[[ "$split" == test || "$split" == val ]] || { echo "SPLIT: test or val, not '$split'"; exit 2; }
split_take() { take "$(grep -m1 "_$1_" "build/datasets/seen/splits/$split.txt").bvh"; }
walk=$(split_take walk) turn=$(split_take walk-turn-left) run=$(split_take run)
if [ "$split" = val ]; then
  raise=$(split_take raise-up-left-hand)
  clips=("val walk:$walk" "val turn:$turn" "val run:$run" "val one-hand raise:$raise")
else
  raise=$(take '*raise-up-both-hands_normal_001.bvh')
  clips=("seen walk:$walk" "seen turn:$turn" "seen run:$run" "unseen raise:$raise")
fi
for f in "$walk" "$turn" "$run" "$raise"; do
  [ -n "$f" ] || { echo "unpack the captures first (tools/test.sh does)"; exit 1; }
done
