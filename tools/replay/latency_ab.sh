#!/usr/bin/env bash
# Per-frame latency of two builds of fusion-serve, measured alternately on the same machine in
# one run (A, B, A, B, ...), so that a change's effect is a ratio, not two runs on two days.
# Each round starts the build's service on free loopback ports with the default model and
# replays the prepared test windows (fusion-replay of build/bin) for SECONDS.
#
#   tools/replay/latency_ab.sh BIN_A BIN_B [ROUNDS] [SECONDS] [SESSIONS] [HZ]
#
# BIN_A/BIN_B: folders holding a fusion-serve (e.g. a copy of build/bin before the change).
# Prints each round and the median over rounds of p50, p99 and max, per build; the rounds' reports
# stay in build/latency_ab.
set -euo pipefail
cd "$(dirname "$0")/../.."
a=$1 b=$2 rounds=${3:-3} seconds=${4:-20} sessions=${5:-1} hz=${6:-30}
data=build/datasets/seen
[ -d "$data" ] || { echo "prepare the test windows first (tools/test.sh does)"; exit 1; }
out=build/latency_ab  # one JSON per build and round
rm -rf "$out" && mkdir -p "$out"
source tools/replay/serve_lib.sh
run() {  # BIN NAME
  SERVE_BIN=$1 start_service "$out/serve.log"
  build/bin/fusion-replay --source "$data" --endpoint "$zin" --rate "$hz" --sessions "$sessions" \
    --seconds "$seconds" --out "$out/$2.json" > /dev/null
  kill "$pid"; wait "$pid" || true
  pid=  # gone: nothing for serve_lib.sh's exit trap to stop
}
for i in $(seq "$rounds"); do
  run "$a" "a$i"
  run "$b" "b$i"
done
python3 - "$out" "$rounds" "$a" "$b" << 'PY'
import json, statistics, sys
out, rounds, names = sys.argv[1], int(sys.argv[2]), {"a": sys.argv[3], "b": sys.argv[4]}
print("| build | rounds | p50 ms | p99 ms | max ms | dropped |")
print("|---|---|---|---|---|---|")
for k in "ab":
    rs = [json.load(open(f"{out}/{k}{i}.json")) for i in range(1, rounds + 1)]
    med = lambda key: statistics.median(r[key] for r in rs)
    print(f"| {names[k]} | {rounds} | {med('latency_ms_p50'):.2f} | {med('latency_ms_p99'):.2f} | "
          f"{med('latency_ms_max'):.2f} | {sum(r['dropped'] for r in rs)} |")
    print("  rounds' p99: " + ", ".join(f"{r['latency_ms_p99']:.2f}" for r in rs), file=sys.stderr)
PY
