#!/usr/bin/env bash
# Builds the fuzz targets (clang, libFuzzer, ASan + UBSan) and runs each on its committed seed
# corpus (new finds go to build/fuzz/corpus, never into the repository).
#
#   [SEED=N] tests/fuzz/run.sh [RUNS [TARGET...]]
#       RUNS: executions per target (default 200000: the short run .ci/run does); targets codec,
#       bvh, npz (default all); SEED: libFuzzer's seed (default: a new one each run, to explore;
#       .ci/run fixes it, so a tree's CI run finds what a run here with the same seed finds)
#
# Prints each target's executions, speed and coverage; exits non-zero on a crash, a leak or a
# sanitizer report (the reproducer is left in build/fuzz/artifacts).
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-200000}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(codec bvh npz)
cmake -S tests/fuzz -B build/fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
cmake --build build/fuzz -j2 > /dev/null
mkdir -p build/fuzz/artifacts
for target in "${targets[@]}"; do
  work=build/fuzz/corpus/$target
  mkdir -p "$work"
  log=build/fuzz/$target.log
  start=$(date +%s)
  build/fuzz/fuzz_$target -runs="$runs" -seed="${SEED:-0}" -max_len=65536 -timeout=10 \
    -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix=build/fuzz/artifacts/$target- \
    "$work" "tests/fuzz/corpus/$target" > "$log" 2>&1 || {
    tail -40 "$log"
    echo "fuzz: $target FAILED (log $log)"
    exit 1
  }
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$')
  speed=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$')
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1)
  echo "fuzz: $target $execs executions in $(( $(date +%s) - start )) s ($speed/s, $cov), no crash"
done
