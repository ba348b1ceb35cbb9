#!/usr/bin/env bash
# The streaming designs side by side: for each stream configuration in tools/replay/designs
# (or the ones named), fusion-serve on loopback with MODEL and fusion-replay at 90 Hz with head,
# wrists and fingertips on the same clips: a walking, a running and a turning take of the seen
# categories' test split, the seen test windows, a two-hand wave and a two-hand raise of the
# held-out categories, and their windows. Writes build/design_report/report.md (one JSON per
# run).
#
#   tools/replay/design_report.sh [SECONDS [MODEL [DESIGN.json...]]]   (default 15 s a run)
#
# CLIPS="seen walk,unseen turn" runs only the clips named (a quick sweep; never for the tables).
# SPLIT=val streams the seen categories' validation takes and windows instead, and no held-out
# clip (those are test data only): the run to choose a design or a setting on; the tables are
# the test run's. With SPLIT=val, TAKES=N streams the first N validation takes of each content,
# and a one-hand wave and a one-hand raise besides (people who stand, as in the held-out
# categories), each row one take, and prints the ratio's mean per design and content after the
# table: through a real-time service one take's figures move between runs.
# RUNS=N streams every clip N times over (the service started once per design) and prints each
# clip's median over the runs, with the range, after the table: one run of a 12 s clip moves by
# up to 0.15 in the ratio between runs of the same prior, so a figure near a target needs several.
# Needs build/datasets/seen and build/datasets/unseen (models/README.md says how they are made).
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds=${1:-15}
model=${2:-models/fusion-stream.pt}
shift $(( $# > 2 ? 2 : $# ))
designs=("$@")
[ ${#designs[@]} -gt 0 ] || designs=(tools/replay/designs/*.json)
bin=build/bin
out=build/design_report
mkdir -p "$out"
take() {  # take PATTERN: the first unpacked Bandai-Namco take whose name matches
  (find build/data/bandai2 -name "$1" || true) | sort | sed -n 1p
}
split=${SPLIT:-test}
test_take() {  # test_take CONTENT [K]: the K-th (default first) take of that content in the split
  local name
  name=$(grep "_$1_" "build/datasets/seen/splits/$split.txt" | sed -n "${2:-1}p")
  [ -n "$name" ] || return 0
  take "$name.bvh"
}
takes=${TAKES:-1}
[ "$split" = val ] || takes=1
runs=${RUNS:-1}
walk=$(test_take walk) run=$(test_take run) turn=$(test_take walk-turn-left)
wave=$(take '*wave-both-hands_normal_001.bvh') raise=$(take '*raise-up-both-hands_normal_001.bvh')
for f in "$walk" "$run" "$turn" "$wave" "$raise"; do
  [ -n "$f" ] || { echo "unpack the captures first (tools/test.sh does)"; exit 1; }
done
for d in build/datasets/seen build/datasets/unseen; do
  [ -f "$d/dataset.json" ] || { echo "$d missing: prepare it as models/README.md says"; exit 1; }
done
source tools/replay/serve_lib.sh
{
  echo "model: $model; $seconds s a run at 90 Hz, one session, head + wrists + fingertips;" \
    "seen clips from the $split split"
  echo
  echo "| design | clip | p99 ms | head+wrists cm | tips cm | MPJPE cm | body cm | lower cm | standing legs cm | lower / standing | skating % (capture) | jitter (capture) | feet in contact cm | window age p99 ms |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
} > "$out/report.md"
for design in "${designs[@]}"; do
  name=$(basename "$design" .json)
  start_service "$out/serve-$name.log" --model "$model" --config "$design"
  clips=("seen walk:$walk" "seen run:$run" "seen turn:$turn"
         "seen $split windows:build/datasets/seen")
  if [ "$takes" -gt 1 ]; then
    clips=("seen $split windows:build/datasets/seen")
    for k in $(seq "$takes"); do
      for content in walk:walk run:run turn:walk-turn-left wave:wave-right-hand \
                     raise:raise-up-left-hand; do
        f=$(test_take "${content#*:}" "$k")
        [ -n "$f" ] && clips+=("seen ${content%%:*} $k:$f")
      done
    done
  fi
  [ "$split" = test ] && clips+=("unseen wave:$wave" "unseen raise:$raise"
                                 "unseen windows:build/datasets/unseen")
  for repeat in $(seq "$runs"); do
  for clip in "${clips[@]}"; do
    label=${clip%%:*} source=${clip#*:}
    if [ -n "${CLIPS:-}" ] && [[ ",$CLIPS," != *",$label,"* ]]; then continue; fi
    json="$out/$name-${label// /-}.json"
    [ "$runs" -gt 1 ] && json="$out/$name-${label// /-}-run$repeat.json"
    echo "+ $name: fusion-replay --source $source --rate 90 --hands tips --seconds $seconds" >&2
    "$bin/fusion-replay" --source "$source" --endpoint "$zin" --rate 90 --sessions 1 \
      --hands tips --seconds "$seconds" --split "$split" --out "$json" >&2
    python3 - "$json" "$name" "$label" >> "$out/report.md" << 'PY'
import json, sys
r = json.load(open(sys.argv[1]))
print("| %s | %s | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.1f (%.1f) | %.0f (%.0f) | %.2f | %.0f |" % (
    sys.argv[2], sys.argv[3], r["latency_ms_p99"], r["head_wrists_error_cm"],
    r["fingertip_error_cm"], r["mpjpe_cm"], r["mpjpe_body_cm"], r["mpjpe_lower_cm"],
    r["mpjpe_lower_standing_cm"], r["mpjpe_lower_cm"] / r["mpjpe_lower_standing_cm"],
    100 * r["skating_ratio"], 100 * r["capture_skating_ratio"], r["jitter"], r["capture_jitter"],
    r["foot_contact_height_error_cm"], r["window_age_ms_p99"]))
PY
  done
  done
  kill "$pid" 2> /dev/null || true
  wait "$pid" 2> /dev/null || true
done
if [ "$takes" -gt 1 ]; then
  python3 - "$out/report.md" >> "$out/report.md" << 'PY'
import collections, re, statistics, sys
ratios = collections.defaultdict(list)
for line in open(sys.argv[1]):
    cells = [c.strip() for c in line.strip().strip("|").split("|")]
    if len(cells) < 10 or not re.match(r"seen \w+ \d+$", cells[1]):
        continue
    ratios[(cells[0], cells[1].rsplit(" ", 1)[0])].append(float(cells[9]))
print()
print("| design | clips | lower / standing, mean (range) |")
print("|---|---|---|")
for (design, clip), r in ratios.items():
    print("| %s | %s x%d | %.2f (%.2f-%.2f) |" % (design, clip, len(r), statistics.mean(r),
                                                  min(r), max(r)))
PY
fi
if [ "$runs" -gt 1 ]; then
  python3 - "$out/report.md" "$runs" >> "$out/report.md" << 'PY'
import collections, statistics, sys
rows = collections.defaultdict(list)
for line in open(sys.argv[1]):
    cells = [c.strip() for c in line.strip().strip("|").split("|")]
    if len(cells) != 14 or cells[0] in ("design", "---"):
        continue
    rows[(cells[0], cells[1])].append((float(cells[9]), float(cells[12]), float(cells[2])))
print()
print("| design | clip | runs | lower / standing, median (range) | feet in contact cm, median (range) | p99 ms, median |")
print("|---|---|---|---|---|---|")
for (design, clip), r in rows.items():
    ratio, feet, p99 = zip(*r)
    print("| %s | %s | %d | %.2f (%.2f-%.2f) | %.2f (%.2f-%.2f) | %.2f |" % (
        design, clip, len(r), statistics.median(ratio), min(ratio), max(ratio),
        statistics.median(feet), min(feet), max(feet), statistics.median(p99)))
PY
fi
cat "$out/report.md"
