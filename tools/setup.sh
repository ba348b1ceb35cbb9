#!/usr/bin/env bash
# Installs everything fusion needs to build and test, from Debian's packages.
# Idempotent: when every package is present it only checks and exits (about a second).
set -euo pipefail

packages=(
  build-essential cmake ninja-build ccache pkg-config git
  libtorch-dev          # LibTorch (CPU): the prior, DNO, differentiable kinematics
  libopenblas0-pthread  # without it Debian's libtorch runs on the reference BLAS (~28x slower)
  libeigen3-dev         # allocation-free per-frame maths
  libzmq3-dev cppzmq-dev                     # ZeroMQ transport
  libflatbuffers-dev flatbuffers-compiler    # wire protocol (flatc runs at build time)
  libwebsockets-dev     # WebSocket transport and the viewer's static files
  libgtest-dev libgmock-dev googletest      # unit tests
  libbenchmark-dev      # fusion-bench
  libzip-dev zlib1g-dev # .npz (zip of .npy) reading and writing
  libarchive-dev        # reading .tar.xz captures without unpacking them (fusion-data)
  nlohmann-json3-dev    # JSON: dataset headers, joint-map files
  libcurl4-openssl-dev  # the contact planner's client for OpenAI-compatible chat endpoints
  xz-utils              # unpacking the shared captures
  python3 curl python3-yaml  # the end-to-end test scripts (free ports, JSON and YAML checks)
  haproxy prometheus    # the scaling-out tests (tools/scale): a real balancer and scraper
  chromium              # the viewer's browser test (headless, through playwright-core)
  clang libclang-rt-14-dev  # fuzz targets (libFuzzer) and the sanitizer builds (tests/fuzz)
  clang-format          # the formatting check of .ci/run
)
# Node.js and npm build the viewer; a machine that already has them (any source) keeps its own.
command -v npm > /dev/null || packages+=(nodejs npm)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi

echo "setup: installing ${missing[*]}"
sudo_cmd=()
[ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "setup: done"
