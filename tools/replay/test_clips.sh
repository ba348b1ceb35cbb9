# Sourced by the issue-19 reports (height_report.sh, predict_report.sh): sets walk, turn and run
# (the first test-split take of each of those seen categories) and raise (a held-out two-hand
# raise), the unpacked Bandai-Namco BVH files; exits when the captures are not unpacked.
take() {  # the first unpacked Bandai-Namco take whose name matches
  (find build/data/bandai2 -name "$1" || true) | sort | sed -n 1p
}
test_take() { take "$(grep -m1 "_$1_" build/datasets/seen/splits/test.txt).bvh"; }
walk=$(test_take walk) turn=$(test_take walk-turn-left) run=$(test_take run)
raise=$(take '*raise-up-both-hands_normal_001.bvh')
for f in "$walk" "$turn" "$run" "$raise"; do
  [ -n "$f" ] || { echo "unpack the captures first (tools/test.sh does)"; exit 1; }
done
