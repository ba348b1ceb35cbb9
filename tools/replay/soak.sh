#!/usr/bin/env bash
# Load and soak on loopback (README "Reliability"): fusion-serve with the default model;
#   1. a ramp: the session counts in RAMP at RATE Hz for RAMP_S each (test windows), served with
#      --max-sessions at RAMP's last count, then one session more than that to show how the
#      service refuses it;
#   2. a soak: SESSIONS sessions at RATE Hz for SOAK_S, the service's resident memory sampled
#      every 10 s.
# Writes build/soak/{ramp.md,soak.md,rss.csv} (at another rate than 30 Hz build/soak-RATEhz/)
# and one JSON per replay.
#
#   tools/replay/soak.sh [SESSIONS] [SOAK_S] [RAMP_S] [RAMP] [RATE]
#   (defaults 8, 600, 20, "1 2 4 8 12 16", 30)
set -euo pipefail
cd "$(dirname "$0")/../.."
sessions=${1:-8}
soak_s=${2:-600}
ramp_s=${3:-20}
ramp=${4:-1 2 4 8 12 16}
rate=${5:-30}
limit=${ramp##* }
bin=build/bin
out=build/soak
[ "$rate" = 30 ] || out=build/soak-${rate}hz
data=build/datasets/seen
mkdir -p "$out"
[ -d "$data" ] || { echo "prepare the dataset first (fusion-data prepare ... --out $data)"; exit 1; }
source tools/replay/serve_lib.sh
start_service "$out/serve.log" --max-sessions "$limit" --idle-timeout 2
metric() { curl -sf "http://$http/metrics" | awk -v m="$1" '$1 == m {print $2}'; }

summary() {  # json -> "p50 | p99 | max | dropped | errors | window age p50 | p99"
  python3 - "$1" << 'PY'
import json, sys
r = json.load(open(sys.argv[1]))
print("%.2f | %.2f | %.2f | %d | %d | %.0f | %.0f" % (r["latency_ms_p50"], r["latency_ms_p99"],
      r["latency_ms_max"], r["dropped"], r["errors"], r["window_age_ms_p50"],
      r["window_age_ms_p99"]))
PY
}

{
  echo "| sessions at $rate Hz | p50 ms | p99 ms | max ms | dropped | errors | window age p50 ms | window age p99 ms | steps a tick | tick s (mean) |"
  echo "|---|---|---|---|---|---|---|---|---|---|"
  for n in $ramp; do
    t0=$(metric fusion_tick_seconds_sum); c0=$(metric fusion_tick_seconds_count)
    "$bin/fusion-replay" --source "$data" --endpoint "$zin" --rate "$rate" --sessions "$n" \
      --seconds "$ramp_s" --out "$out/ramp-$n.json" >&2
    t1=$(metric fusion_tick_seconds_sum); c1=$(metric fusion_tick_seconds_count)
    tick=$(python3 -c "print('%.3f' % (($t1 - $t0) / max(1, $c1 - $c0)))")
    echo "| $n | $(summary "$out/ramp-$n.json") | $(metric fusion_optimizer_steps_per_tick) | $tick |"
    sleep 3  # the sessions expire (idle timeout 2 s) before the next step
  done
} > "$out/ramp.md"
# One session over the limit at once; the refused client is told.
"$bin/fusion-replay" --source "$data" --endpoint "$zin" --rate "$rate" --sessions $((limit + 1)) \
  --seconds 5 --out "$out/over.json" >&2
python3 - "$out/over.json" "$limit" >> "$out/ramp.md" << 'PY'
import json, sys
r = json.load(open(sys.argv[1]))
limit = int(sys.argv[2])
if r["sessions_refused"] != 1:
    sys.exit(f"expected one of {limit + 1} sessions refused, got {r['sessions_refused']}")
print(f"\n{limit + 1} sessions against `--max-sessions {limit}`: {r['sessions'] - 1} served "
      f"({r['frames_sent']} frames sent, {r['dropped']} dropped, p99 {r['latency_ms_p99']:.2f} ms), "
      f"1 refused: {r['refusal']}")
PY
sleep 3

echo "seconds,rss_kib" > "$out/rss.csv"
"$bin/fusion-replay" --source "$data" --endpoint "$zin" --rate "$rate" --sessions "$sessions" \
  --seconds "$soak_s" --out "$out/soak.json" >&2 &
replay=$!
start=$(date +%s)
while kill -0 $replay 2> /dev/null; do
  echo "$(( $(date +%s) - start )),$(awk '/VmRSS/ {print $2}' /proc/$pid/status)" >> "$out/rss.csv"
  sleep 10
done
wait $replay
python3 - "$out/soak.json" "$out/rss.csv" "$sessions" "$rate" > "$out/soak.md" << 'PY'
import csv, json, sys
r = json.load(open(sys.argv[1]))
rows = [(int(a), int(b)) for a, b in list(csv.reader(open(sys.argv[2])))[1:]]
after = [kib for s, kib in rows if s >= 60]
base = after[0] if after else rows[-1][1]
print("%s sessions at %s Hz for %.0f s: %d frames sent, %d answered (%d dropped), p50 %.2f ms,"
      " p99 %.2f ms, max %.2f ms, window age p99 %.0f ms." % (sys.argv[3], sys.argv[4], r["seconds"],
      r["frames_sent"], r["poses_received"], r["dropped"], r["latency_ms_p50"],
      r["latency_ms_p99"], r["latency_ms_max"], r["window_age_ms_p99"]))
print("Resident memory: %.1f MiB at 60 s (after warm-up), at most %.1f MiB after it, %.1f MiB at"
      " the end: growth %+.1f%% (target at most 5%%)." % (base / 1024, max(after) / 1024,
      rows[-1][1] / 1024, 100 * (max(after) - base) / base))
PY
cat "$out/ramp.md" "$out/soak.md"
