#!/usr/bin/env bash
# Every quality table the README quotes for the default model, rerun in one go: what a new
# default needs before it ships. Most important first, and resumable: a part whose output is
# already in OUT_DIR is skipped, so a stopped run (or a session's end) picks up where it was.
#
#   tools/eval/default_report.sh [OUT_DIR]      (default build/default_report)
#
# Runs on models/fusion-stream.pt (the service's scripts stream the default file). A training
# run on the same two cores slows every part (single-threaded ones by up to 2x) and moves the
# service's latencies and step counts, so the script pauses any `fusion-train --data` process
# (SIGSTOP) while it runs and resumes it (SIGCONT) when it ends, however it ends;
# PAUSE_TRAINING=no leaves it running. The in-process figures are the same either way.
# Writes OUT_DIR/
#   prior/       tools/eval/prior_report.sh: the reconstruction curve, samples, the offline VR
#                task and the service tables (validation, test split, held-out categories);
#   stream.md    tools/replay/streaming_report.sh 10: rates, transports, sessions;
#   predict.md   tools/replay/predict_report.sh: poses for the display time;
#   height.md    tools/replay/height_report.sh: the height estimated from the tracking;
#   actions.md   tools/replay/actions_report.sh: live actions;
#   plans/       fusion-make --plan: every self-contact plan, offline;
#   objects/, objects_plans/   fusion-make --object: the ManipNet grasps, two schedules;
#   eval/        tools/eval/tables.sh up to the paper schedule (every task, ik and fast) and
#                eval/table.md, its README table (tools/eval/readme_table.py).
# Takes about an hour and a half of the two cores.
#
# OFFLINE_FROM=DIR: a change to the stream alone, the model the same file. The parts that never
# stream (the prior's samples, VR task and window-0 runs; plans; objects; eval) are copied from
# DIR, an earlier report of this model (its model.sha256 must match), and only what streams is
# rerun: about 20 minutes. A report made before model.sha256 existed can be stamped by hand when
# its model is known to be this file (`sha256sum MODEL | cut -d' ' -f1 > DIR/model.sha256`).
# DESIGNS="A.json B.json" streams those designs in the prior's service tables instead of
# tools/replay/designs/default.json alone (a change compared in one run).
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-build/default_report}
model=models/fusion-stream.pt
bin=build/bin
mkdir -p "$out"
sha=$(sha256sum "$model" | cut -d' ' -f1)
if [ -e "$out/model.sha256" ] && [ "$(cat "$out/model.sha256")" != "$sha" ]; then
  echo "default_report: $out was made with another model; move it aside" >&2
  exit 2
fi
echo "$sha" > "$out/model.sha256"
if [ -n "${OFFLINE_FROM:-}" ]; then
  if [ "$(cat "$OFFLINE_FROM/model.sha256" 2> /dev/null)" != "$sha" ]; then
    echo "default_report: $OFFLINE_FROM is not a report of $model (model.sha256)" >&2
    exit 2
  fi
  copy() {  # copy FROM TO: once, whole or not at all
    [ -e "$2" ] && return
    rm -rf "$2.partial"
    cp -r "$1" "$2.partial"
    mv "$2.partial" "$2"
  }
  for part in plans objects objects_plans eval; do copy "$OFFLINE_FROM/$part" "$out/$part"; done
  mkdir -p "$out/prior.offline"
  for f in samples samples.json samples.txt vr_seen.json vr_seen.md vr_unseen.json vr_unseen.md \
    window0_seen.json window0_seen.md window0_unseen.json window0_unseen.md; do
    copy "$OFFLINE_FROM/prior/$f" "$out/prior.offline/$f"
  done
fi

if [ "${PAUSE_TRAINING:-yes}" != no ] && pkill -STOP -f 'fusion-train --data'; then
  echo "default_report: the training is paused until this ends" >&2
  trap "pkill -CONT -f 'fusion-train --data' || true" EXIT
  trap 'exit 130' INT TERM
fi

part() {  # part OUTPUT COMMAND...: runs COMMAND unless OUTPUT exists; OUTPUT appears at the end
  local output=$1
  shift
  if [ -e "$out/$output" ]; then
    echo "default_report: $output done already" >&2
    return
  fi
  echo "default_report: $output ($(date +%H:%M:%S))" >&2
  "$@"
}

prior() {
  rm -rf "$out/prior.partial"
  if [ -n "${OFFLINE_FROM:-}" ]; then cp -r "$out/prior.offline" "$out/prior.partial"; fi
  DESIGNS=${DESIGNS:-tools/replay/designs/default.json} BENCH=no OFFLINE=${OFFLINE_FROM:+no} \
    bash tools/eval/prior_report.sh "$model" "$out/prior.partial" 12 > "$out/prior.partial.txt"
  mv "$out/prior.partial.txt" "$out/prior.partial/summary.md"
  mv "$out/prior.partial" "$out/prior"
}
to_file() {  # to_file NAME COMMAND...: COMMAND's stdout into OUT_DIR/NAME once it succeeded
  local name=$1
  shift
  "$@" > "$out/$name.partial"
  mv "$out/$name.partial" "$out/$name"
}
stream() {
  bash tools/replay/streaming_report.sh 10 > /dev/null
  cp build/stream_report/report.md "$out/stream.md"
}
actions() {
  bash tools/replay/actions_report.sh > /dev/null
  cp build/actions_report/report.md "$out/actions.md"
}
make_into() {  # make_into DIR ARGS...: fusion-make into OUT_DIR/DIR
  local dir=$1
  shift
  rm -rf "$out/$dir.partial"
  "$bin/fusion-make" --model "$model" "$@" --out "$out/$dir.partial" > "$out/$dir.partial.txt"
  mv "$out/$dir.partial.txt" "$out/$dir.partial/summary.md"
  mv "$out/$dir.partial" "$out/$dir"
}
tables() {
  OMP_NUM_THREADS=1 UPTO=report bash tools/eval/tables.sh "$model" build/datasets/seen \
    "$out/eval.partial"
  python3 tools/eval/readme_table.py "$out/eval.partial" > "$out/eval.partial/table.md"
  mv "$out/eval.partial" "$out/eval"
}

part prior prior
part stream.md stream
part predict.md to_file predict.md bash tools/replay/predict_report.sh "$model" 6
part height.md to_file height.md bash tools/replay/height_report.sh "$model" 8
part actions.md actions
part plans make_into plans --plan models/contact_plans
part objects make_into objects --object build/data/manipnet --windows 3 --schedule fast
part objects_plans make_into objects_plans --object build/data/manipnet --windows 3 \
  --schedule plans
part eval tables
echo "default_report: all parts in $out ($(date +%H:%M:%S))" >&2
