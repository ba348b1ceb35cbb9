#!/usr/bin/env bash
# The streamed legs of two builds of fusion-serve, alternately on the same machine in one run
# (A, B, A, B, ...): one session at 90 Hz with head, wrists and fingertips on the design report's
# test clips (a walking, a running and a turning take, the seen test windows, a two-hand wave and
# a two-hand raise of the held-out categories), SECONDS each; with SESSIONS > 1, that many
# sessions at 30 Hz on the seen test windows instead. A change to what the service runs (not to
# the model) is then a difference within one run, not between two days.
#
#   tools/replay/quality_ab.sh BIN_A BIN_B [ROUNDS] [SECONDS] [SESSIONS]   (defaults 2, 12, 1)
#
# BIN_A/BIN_B: folders holding a fusion-serve (e.g. a copy of build/bin before the change); the
# replay is build/bin's. Prints, per clip and build, each round's lower body over standing legs',
# optimiser steps a tick (steps_p50), p99 and window age p99, then each round's mean tick time
# (fusion_tick_seconds in /metrics) and the mean over the clips of each build's mean ratio.
set -euo pipefail
cd "$(dirname "$0")/../.."
a=$1 b=$2 rounds=${3:-2} seconds=${4:-12} sessions=${5:-1}
out=build/quality_ab  # one JSON per build, clip and round, and each round's /metrics
rm -rf "$out" && mkdir -p "$out"
source tools/replay/serve_lib.sh
take() { (find build/data/bandai2 -name "$1" || true) | sort | sed -n 1p; }
test_take() { take "$(grep "_$1_" build/datasets/seen/splits/test.txt | sed -n 1p).bvh"; }
if [ "$sessions" -gt 1 ]; then
  clips=("windows:build/datasets/seen") rate=30
else
  clips=("walk:$(test_take walk)" "run:$(test_take run)" "turn:$(test_take walk-turn-left)"
         "windows:build/datasets/seen" "heldout-wave:$(take '*wave-both-hands_normal_001.bvh')"
         "heldout-raise:$(take '*raise-up-both-hands_normal_001.bvh')") rate=90
fi
for c in "${clips[@]}"; do
  [ -e "${c#*:}" ] || { echo "unpack the captures and prepare the datasets first (tools/test.sh)"; exit 1; }
done
run() {  # BIN NAME ROUND
  SERVE_BIN=$1 start_service "$out/serve.log"
  for c in "${clips[@]}"; do
    build/bin/fusion-replay --source "${c#*:}" --endpoint "$zin" --rate "$rate" \
      --sessions "$sessions" --hands tips --seconds "$seconds" --split test \
      --out "$out/$2-${c%%:*}-$3.json" > /dev/null
  done
  curl -s "http://$http/metrics" | grep -E "^fusion_tick_seconds_(sum|count)" > "$out/$2-$3.metrics"
  kill "$pid"; wait "$pid" || true
}
for i in $(seq "$rounds"); do
  run "$a" a "$i"
  run "$b" b "$i"
done
python3 - "$out" "$a" "$b" << 'PY'
import collections, glob, json, os, statistics, sys
out, names = sys.argv[1], {"a": sys.argv[2], "b": sys.argv[3]}
rows = collections.defaultdict(list)
for f in sorted(glob.glob(os.path.join(out, "*.json"))):
    base = os.path.basename(f)[:-5]  # WHO-CLIP-ROUND
    who, (clip, _) = base[0], base[2:].rsplit("-", 1)
    r = json.load(open(f))
    rows[(clip, who)].append(r)
for (clip, who), rs in sorted(rows.items()):
    print("%-14s %s  lower/standing %s  steps %s  p99 ms %s  window age p99 ms %s" % (
        clip, who, " ".join("%.3f" % (r["mpjpe_lower_cm"] / r["mpjpe_lower_standing_cm"]) for r in rs),
        " ".join("%g" % r["steps_p50"] for r in rs), " ".join("%.2f" % r["latency_ms_p99"] for r in rs),
        " ".join("%.0f" % r["window_age_ms_p99"] for r in rs)))
for f in sorted(glob.glob(os.path.join(out, "*.metrics"))):
    m = dict(line.split() for line in open(f))
    print("%s: %s ticks, mean %.1f ms" % (os.path.basename(f)[:-8], m["fusion_tick_seconds_count"],
          1000 * float(m["fusion_tick_seconds_sum"]) / float(m["fusion_tick_seconds_count"])))
for who in "ab":
    means = [statistics.mean(r["mpjpe_lower_cm"] / r["mpjpe_lower_standing_cm"] for r in rs)
             for (clip, w), rs in rows.items() if w == who]
    print("%s (%s): mean over the clips %.3f" % (who, names[who], statistics.mean(means)))
PY
