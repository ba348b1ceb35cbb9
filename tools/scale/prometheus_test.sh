#!/usr/bin/env bash
# The real Prometheus (deploy/prometheus: its scrape configuration and rules, as shipped) against
# two fusion-serve instances and HAProxy on loopback, while 2 sessions stream to each instance;
# reads back through Prometheus's HTTP API each instance's sessions, its mean tick time and its
# p99 frame latency (the recording rules), and that every target is up. Fails when any is
# missing or wrong. Writes build/scale/prometheus.md.
#
#   tools/scale/prometheus_test.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=build/bin
out=build/scale
mkdir -p "$out"
for tool in prometheus promtool haproxy; do
  command -v $tool > /dev/null || { echo "prometheus_test: $tool is not installed (tools/setup.sh)"; exit 1; }
done
data=$( (find build/data/bandai2 -name '*walk*.bvh' 2> /dev/null || true) | sort | sed -n 1p)
[ -n "$data" ] || { echo "prometheus_test: no capture under build/data (tools/test.sh unpacks them)"; exit 1; }
source tools/scale/cluster_lib.sh
work=$(mktemp -d)
prom_pid=""
replays=()
cleanup() {
  for p in $prom_pid "${replays[@]}"; do kill "$p" 2> /dev/null || true; done
  stop_all
  rm -rf "$work"
}
trap cleanup EXIT

start_instance 1
start_instance 2
start_balancer

# The shipped configuration, with this run's targets beside it.
cp deploy/prometheus/prometheus.yml deploy/prometheus/rules.yml "$work/"
mkdir -p "$work/targets"
echo "[{\"targets\": [\"127.0.0.1:${http[1]}\", \"127.0.0.1:${http[2]}\"]}]" > "$work/targets/fusion.json"
echo "[{\"targets\": [\"$lb_stats\"]}]" > "$work/targets/haproxy.json"
promtool check config "$work/prometheus.yml" > "$out/promtool.txt"
prom=127.0.0.1:$(port)
prometheus --config.file="$work/prometheus.yml" --storage.tsdb.path="$work/data" \
  --web.listen-address="$prom" > "$out/prometheus.log" 2>&1 &
prom_pid=$!
for _ in $(seq 100); do curl -sf "http://$prom/-/ready" > /dev/null && break; sleep 0.2; done
curl -sf "http://$prom/-/ready" > /dev/null || { echo "prometheus did not start (see $out/prometheus.log)"; exit 1; }

for n in 1 2; do
  "$bin/fusion-replay" --source "$data" --endpoint "ws://127.0.0.1:${http[$n]}" --rate 30 \
    --sessions 2 --seconds 40 --session-prefix "prom-$n-" --out "$out/prom-$n.json" \
    > "$out/prom-$n.txt" 2>&1 &
  replays+=($!)
done

# Until every figure is there (rates need a few scrapes), at most 35 s.
python3 - "$prom" "${http[1]}" "${http[2]}" "$lb_stats" > "$out/prometheus.md" << 'PY'
import json, sys, time, urllib.parse, urllib.request
prom, http1, http2, stats = sys.argv[1:]
instances = {f"127.0.0.1:{http1}": "instance 1", f"127.0.0.1:{http2}": "instance 2"}

def query(q):
    url = f"http://{prom}/api/v1/query?" + urllib.parse.urlencode({"query": q})
    with urllib.request.urlopen(url, timeout=5) as r:
        body = json.load(r)
    assert body["status"] == "success", body
    return {s["metric"].get("instance", ""): float(s["value"][1]) for s in body["data"]["result"]}

wanted = {
    "up": 'up{job="fusion"}',
    "sessions": "fusion_sessions",
    "tick": "fusion:tick_seconds:mean",
    "p99": "fusion:frame_latency_seconds:p99",
    "ready": "fusion_ready",
}
deadline = time.time() + 35
while True:
    got = {k: query(q) for k, q in wanted.items()}
    lb = query('up{job="haproxy"}')
    complete = all(len(got[k]) == 2 for k in wanted) and lb.get(stats) == 1 and \
        all(v == 2 for v in got["sessions"].values()) and \
        all(v == v and v > 0 for v in got["tick"].values()) and \
        all(v == v and v > 0 for v in got["p99"].values())
    if complete or time.time() > deadline:
        break
    time.sleep(1)

print("Read back through Prometheus's HTTP API (2 sessions at 30 Hz on each instance):\n")
print("| target | up | fusion_sessions | fusion_ready | mean tick (fusion:tick_seconds:mean) | "
      "p99 frame latency (fusion:frame_latency_seconds:p99) |")
print("|---|---|---|---|---|---|")
for inst, name in instances.items():
    g = lambda k: got[k].get(inst, float("nan"))
    print(f"| {name} | {g('up'):.0f} | {g('sessions'):.0f} | {g('ready'):.0f} | "
          f"{1e3 * g('tick'):.1f} ms | {1e3 * g('p99'):.2f} ms |")
print(f"| HAProxy (its Prometheus exporter) | {lb.get(stats, float('nan')):.0f} | | | | |")
if not complete:
    print("\nprometheus_test: figures missing or wrong after 35 s:", json.dumps(got), file=sys.stderr)
    sys.exit(1)
PY
cat "$out/prometheus.md"
echo "prometheus_test: passed"
