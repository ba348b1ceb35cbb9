#!/usr/bin/env bash
# Live actions in README.md: fusion-serve with the default model and the plan library; for each
# plan, fusion-replay streams a walk at 90 Hz and asks for the action 1 s in, then the same
# without asking (the baseline); the distance of the plan's site pairs in the answered poses at
# the planned times. Writes build/actions_report/report.md (and one JSON per run).
#
#   tools/replay/actions_report.sh [PLAN...]      (default: every plan in models/contact_plans)
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=build/bin
out=build/actions_report
mkdir -p "$out"
walk=$( (find build/data -name 'dataset-2_walk_normal_001.bvh' -path '*bandai*' || true) | sed -n 1p)
[ -n "$walk" ] || { echo "unpack the captures first (tools/test.sh does)"; exit 1; }
plans=("$@")
if [ ${#plans[@]} -eq 0 ]; then
  for f in models/contact_plans/*.json; do plans+=("$(basename "$f" .json)"); done
fi
source tools/replay/serve_lib.sh
start_service "$out/serve.log"
{
  echo "| plan | poses at planned times | contact cm (median) | contact cm (max) | without the action cm (median) | p99 latency ms |"
  echo "|---|---|---|---|---|---|"
  for plan in "${plans[@]}"; do
    seconds=$(python3 -c "import json; print(json.load(open('models/contact_plans/$plan.json'))['duration_s'] + 2)")
    for send in yes no; do
      echo "+ fusion-replay --source $walk --endpoint $zin --rate 90 --seconds $seconds" \
           "--action $plan --action-at 1 --action-send $send" >&2
      "$bin/fusion-replay" --source "$walk" --endpoint "$zin" --rate 90 --seconds "$seconds" \
        --action "$plan" --action-at 1 --action-send "$send" --out "$out/$plan-$send.json" >&2
    done
    python3 - "$out/$plan-yes.json" "$out/$plan-no.json" << 'PY'
import json, sys
a, b = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
print("| %s | %d | %.2f | %.2f | %.2f | %.2f |" % (a["action"], a["action_poses"],
      a["action_contact_cm_median"], a["action_contact_cm_max"], b["action_contact_cm_median"],
      a["latency_ms_p99"]))
PY
  done
} > "$out/report.md"
cat "$out/report.md"
