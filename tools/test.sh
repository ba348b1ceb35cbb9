#!/usr/bin/env bash
# Everything a fresh clone needs to pass the tests: set-up from Debian's packages, the shipped
# captures unpacked into build/data, a warnings-as-errors build, and the whole CTest suite.
set -euo pipefail
cd "$(dirname "$0")/.."

bash tools/setup.sh

# The captures stay read-only in ../shared/data; tests read them unpacked under build/data.
shared_data=${FUSION_SHARED_DATA:-../shared/data}
unpack() {  # unpack TARBALL DIR MARKER
  if [ ! -e "$2/$3" ]; then
    mkdir -p "$2"
    echo "test: unpacking $(basename "$1") into $2"
    tar -xJf "$1" -C "$2"
  fi
}
if [ -d "$shared_data" ]; then
  unpack "$shared_data/bandai2-bvh.tar.xz" build/data/bandai2 data
  unpack "$shared_data/manipnet-hands.tar.xz" build/data/manipnet cup1
else
  echo "test: $shared_data not found; tests that need the captures will be skipped"
fi

cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DFUSION_WERROR=ON
cmake --build build -j2
ctest --test-dir build -j2 --output-on-failure
