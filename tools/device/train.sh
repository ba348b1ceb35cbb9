#!/usr/bin/env bash
# The prior trained on the device machine's GPU: run there by the `run` tool, from the
# repository root, with build/device/carry (tools/device/pack.sh) carried:
#
#   bash tools/device/train.sh [MINUTES]       (default 8: the time from start to the last step)
#
# Stages, each timed in $OUT/device.log:
#   probe  the GPU, nvcc, cmake, ninja, the compiler and Python's torch (the image's LibTorch);
#   unpack the carried captures, hands and headers (Python's tarfile: no xz needed);
#   build  fusion-data and fusion-train (FUSION_TRAINER_ONLY) against that LibTorch, with the
#          carried Eigen, nlohmann_json and libzip;
#   data   seen_arms prepared from the carried takes as models/README.md prepares it;
#   check  20 steps from INIT on the CPU and on cuda, same seed: their losses, side by side;
#   train  a new run from INIT (default models/fusion-stream.pt) on cuda, batch BATCH (256), peak
#          LR (1e-4) after 500 warm-up steps, cosine over DECAY steps (100000), until MINUTES
#          after the start; then SIGTERM, which saves the checkpoint.
# A rehearsal here, without a GPU (Debian's LibTorch, the CPU for both runs):
#   TORCH_CMAKE=/usr/lib/x86_64-linux-gnu/cmake TORCH_LIB=/usr/lib/x86_64-linux-gnu \
#     DEVICE=cpu BATCH=8 CMAKE_ARGS=-DFUSION_WITH_LIBARCHIVE=OFF OUT=build/device/rehearsal \
#     bash tools/device/train.sh 16
# $OUT gets device.log, the export w-stream.pt, the loss logs, and the checkpoint w.pt in parts
# of 15 MiB (the tool returns files of 16 MiB at most): `cat w.pt.part* > w.pt` joins them.
# Every file is written for the CPU (runtime/diffusion/trainer.h), so the checkpoint resumes here.
set -uo pipefail
cd "$(dirname "$0")/../.."
start=$(date +%s)
minutes=${1:-8}
deadline=$((start + minutes * 60))
out=${OUT:-build/device/out}
carry=build/device/carry
work=${WORK:-/tmp/fusion-device}
init=${INIT:-models/fusion-stream.pt}
build=${BUILD:-build/device/build}
device=${DEVICE:-cuda}  # cpu: the same stages on a machine without a GPU, as a rehearsal
mkdir -p "$out" "$work"
exec > >(tee -a "$out/device.log") 2>&1
stage() { echo "== $(date +%T) +$(($(date +%s) - start)) s: $*"; }
fail() { echo "train.sh: $*"; exit 1; }

stage probe
nvidia-smi -L || true
nvcc --version 2>&1 | tail -1 || true
cmake --version | head -1 || fail "no cmake"
ninja --version || fail "no ninja"
c++ --version | head -1 || fail "no C++ compiler"
grep -m1 PRETTY_NAME /etc/os-release || true
ldd --version | head -1 || true
python3 - << 'PY' || [ -n "${TORCH_CMAKE:-}" ] || fail "Python's torch does not import"
import os, torch
print("torch", torch.__version__, "cuda", torch.version.cuda, "available", torch.cuda.is_available(),
      "cxx11 abi", torch.compiled_with_cxx11_abi())
print("cmake prefix", torch.utils.cmake_prefix_path)
PY
libcache=$(ldconfig -p)  # once: grep -q on a pipe under pipefail reads as a miss
for lib in libzip.so libarchive.so libcrypto.so.3 libbz2.so.1.0 libz.so.1; do
  grep -q "$lib" <<< "$libcache" && echo "the image has $lib" || echo "the image has no $lib"
done
[ -d "$carry" ] || fail "no $carry: run tools/device/pack.sh here and carry build/device/carry"

stage unpack
python3 - "$carry" "$work" << 'PY' || fail "unpacking the carry"
import os, sys, tarfile
carry, work = sys.argv[1:]
for name, into in (("deps", "prefix"), ("captures", "captures"), ("hands", "hands")):
    with tarfile.open(os.path.join(carry, name + ".tar.xz")) as t:
        try:
            t.extractall(os.path.join(work, into), filter="tar")
        except TypeError:  # a Python before extraction filters
            t.extractall(os.path.join(work, into))
    print(name, "->", os.path.join(work, into))
PY
prefix=$work/prefix
torch_cmake=${TORCH_CMAKE:-$(python3 -c 'import torch; print(torch.utils.cmake_prefix_path)')}
torch_lib=${TORCH_LIB:-$(python3 -c 'import os, torch; print(os.path.join(os.path.dirname(torch.__file__), "lib"))')}
libs=$prefix/lib:$torch_lib
for f in "$prefix"/lib/fallback/*; do  # libzip's own needs, where the image lacks them
  grep -q "$(basename "$f")" <<< "$libcache" || libs=$libs:$prefix/lib/fallback
done
# For the programs built here only: cmake, ninja and the compiler keep the image's libraries.
# (env execs the program, so a job's $! is the program's own pid, which SIGTERM reaches.)
run=(env "LD_LIBRARY_PATH=$libs:${LD_LIBRARY_PATH:-}")

stage build
export TORCH_CUDA_ARCH_LIST=${TORCH_CUDA_ARCH_LIST:-9.0}
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DFUSION_TRAINER_ONLY=ON \
  -DCMAKE_PREFIX_PATH="$torch_cmake;$prefix" -DFUSION_LIBZIP="$prefix/lib/libzip.so" \
  -DFUSION_LIBZIP_INCLUDE="$prefix/include" -DCMAKE_CUDA_ARCHITECTURES=90 \
  -DFUSION_GTEST_SOURCE="$prefix/src/googletest" \
  "-DCMAKE_EXE_LINKER_FLAGS=-Wl,-rpath-link,$prefix/lib:$prefix/lib/fallback" ${CMAKE_ARGS:-} \
  > "$work/cmake.log" 2>&1 || { tail -60 "$work/cmake.log"; fail "cmake"; }
grep -i "libarchive\|torch" "$work/cmake.log" | head -5
ninja -C "$build" -j "$(nproc)" fusion-data fusion-train device_test > "$work/ninja.log" 2>&1 ||
  { grep -B2 -A12 "error" "$work/ninja.log" | head -80; fail "the build"; }
bin=$build/bin

stage data
"${run[@]}" "$bin/fusion-data" prepare --body "$work/captures" --hands "$work/hands" \
  --out "$work/seen_arms" --exclude wave-both-hands raise-up-both-hands --arm-swaps 0.5 || fail "prepare"
wc -l "$work/seen_arms/splits/"*.txt

stage check
# The diffusion suite on this LibTorch (the GPU test among it), then 20 steps from INIT on the
# CPU and on the device: their validation losses at steps 10 and 20 should be near each other
# (not equal: the device draws its own noise and dropout).
"${run[@]}" "$bin/device_test" --gtest_brief=1 2>&1 | tail -15
for d in cpu "$device"; do
  "${run[@]}" "$bin/fusion-train" --data "$work/seen_arms" --init "$init" --device "$d" --batch 32 \
    --steps 999999999 --out "$work/check-$d.pt" --val-every 10 --save-every 1000000 \
    > /dev/null 2> "$work/check-$d.txt" &
  pid=$!
  for _ in $(seq 120); do
    [ "$(grep -c '^step ' "$work/check-$d.txt")" -ge 2 ] && break
    kill -0 $pid 2> /dev/null || break
    sleep 1
  done
  kill -TERM $pid 2> /dev/null
  wait $pid
  echo "-- $d"
  grep '^step \|training windows on\|error' "$work/check-$d.txt" | head -4
done

stage train
batch=${BATCH:-256}
"${run[@]}" "$bin/fusion-train" --data "$work/seen_arms" --init "$init" --device "$device" --batch "$batch" \
  --lr "${LR:-1e-4}" --warmup 500 --decay-steps "${DECAY:-100000}" --steps 999999999 \
  --out "$work/w.pt" --export "$out/w-stream.pt" --val-every 1000 --save-every 5000 \
  2> "$work/train.txt" &
pid=$!
# Its first step first (the SIGTERM handler is set by then), and a minute at least.
for _ in $(seq 300); do
  grep -q '^step ' "$work/train.txt" 2> /dev/null && break
  kill -0 $pid 2> /dev/null || break
  sleep 1
done
[ "$deadline" -gt "$(($(date +%s) + 60))" ] || deadline=$(($(date +%s) + 60))
while kill -0 $pid 2> /dev/null && [ "$(date +%s)" -lt "$deadline" ]; do sleep 5; done
kill -TERM $pid 2> /dev/null
wait $pid
grep -v '^step ' "$work/train.txt" | tail -20
grep '^step ' "$work/train.txt" | awk 'NR % 50 == 1' | tail -20
tail -2 "$work/train.txt"

stage files
split -b 15M -d "$work/w.pt" "$out/w.pt.part" || fail "no checkpoint"
cp "$work/w.pt.csv" "$work/w.pt.recon.csv" "$out/"
ls -la "$out"
stage done
