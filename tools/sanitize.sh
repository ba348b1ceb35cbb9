#!/usr/bin/env bash
# The test suite under a sanitizer, in a build folder of its own:
#
#   tools/sanitize.sh address   AddressSanitizer + UndefinedBehaviorSanitizer, every test
#   tools/sanitize.sh thread    ThreadSanitizer, every test
#
# LibTorch, OpenBLAS, libgomp, libzmq and libsodium are not instrumented: tools/sanitize/*.supp
# names the reports that come from inside them (leaks of their static registries, their own
# thread pools, libzmq's lock-free pipes) and nothing of fusion's. Prints CTest's summary;
# exits non-zero on any report.
set -euo pipefail
cd "$(dirname "$0")/.."
kind=${1:?address or thread}
supp=$PWD/tools/sanitize
case $kind in
  address)
    flags=address,undefined dir=build-asan jobs=2
    export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
    export LSAN_OPTIONS=suppressions=$supp/lsan.supp:print_suppressions=0
    export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp
    ;;
  thread)
    flags=thread dir=build-tsan
    export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$supp/tsan.supp"
    export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
    # One test at a time: instrumented, the per-frame path is tens of times slower, and two
    # suites at once on two cores leave the service tests' 90 Hz streams queueing for seconds
    # (their sessions then expire mid-stream).
    jobs=1
    ;;
  *) echo "usage: tools/sanitize.sh address|thread" >&2; exit 2 ;;
esac
cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DFUSION_SANITIZE="$flags" \
  -DFUSION_BUILD_BENCH=OFF > /dev/null
cmake --build "$dir" -j2
ctest --test-dir "$dir" -j"$jobs" --output-on-failure --timeout 1800
