#!/usr/bin/env bash
# Runs fusion-serve on the embedded default model (models/fusion-stream.pt) on a fresh machine:
# set-up from Debian's packages, a build of what the service needs, then the service itself on
# loopback. Flags go to fusion-serve (build/bin/fusion-serve --help lists them).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
[ -f build/build.ninja ] || cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build build -j2 --target fusion-serve
exec build/bin/fusion-serve "$@"
