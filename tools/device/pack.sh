#!/usr/bin/env bash
# Makes build/device/carry: what tools/device/train.sh needs on the device machine that its image
# lacks, inside the 64 MiB that a device call carries together with the working tree:
#   captures.tar.xz  the Bandai-Namco takes of the seen categories, rounded (pack_captures.py)
#   hands.tar.xz     ManipNet's hand captures, as ../shared/data has them
#   deps.tar.xz      Eigen's and nlohmann_json's headers and CMake files, libzip's header and
#                    library with the libraries it needs (Debian's; they need glibc 2.34 or later),
#                    and GoogleTest's source (for the GPU test), under one prefix
#
#   tools/device/pack.sh [SHARED_DATA_DIR]    (default ../shared/data; about 5 minutes)
#
# Also prints the size of what would travel (the tracked tree, without the resumable checkpoint,
# which has to be out of the tree for the call: tools/device/README.md).
set -euo pipefail
cd "$(dirname "$0")/../.."
data=${1:-../shared/data}
carry=build/device/carry
mkdir -p "$carry"
# The captures take minutes to round: made again only when the archive or the script is newer.
if [ ! -f "$carry/captures.tar.xz" ] || [ "$data/bandai2-bvh.tar.xz" -nt "$carry/captures.tar.xz" ] ||
   [ tools/device/pack_captures.py -nt "$carry/captures.tar.xz" ]; then
  python3 tools/device/pack_captures.py "$data/bandai2-bvh.tar.xz" "$carry/captures.tar.xz" \
    --exclude wave-both-hands raise-up-both-hands
fi
cp "$data/manipnet-hands.tar.xz" "$carry/hands.tar.xz"

prefix=$(mktemp -d)
trap 'rm -rf "$prefix"' EXIT
mkdir -p "$prefix/include" "$prefix/share/cmake" "$prefix/share/eigen3" "$prefix/lib/fallback"
cp -r /usr/include/eigen3 "$prefix/include/"
cp -r /usr/share/eigen3/cmake "$prefix/share/eigen3/"
cp -r /usr/include/nlohmann "$prefix/include/"
cp -r /usr/share/cmake/nlohmann_json "$prefix/share/cmake/"
cp /usr/include/zip.h /usr/include/zipconf.h "$prefix/include/"
mkdir -p "$prefix/src" && cp -r /usr/src/googletest "$prefix/src/"  # for device_test
zip=$(readlink -f /usr/lib/x86_64-linux-gnu/libzip.so)
cp "$zip" "$prefix/lib/libzip.so.4"
ln -s libzip.so.4 "$prefix/lib/libzip.so"
# What libzip needs, used only where the machine has none of its own (train.sh).
for needed in $(ldd "$zip" | awk '$3 ~ /^\// && $1 !~ /^lib(c|m|dl|pthread)\.so/ {print $3}'); do
  cp "$(readlink -f "$needed")" "$prefix/lib/fallback/$(basename "$needed")"
done
tar -C "$prefix" -cJf "$carry/deps.tar.xz" .
du -b "$carry"/* | awk '{printf "%-40s %6.1f MB\n", $2, $1 / 1e6}'
tree=$(git ls-files -z | grep -zv '^models/fusion-stream.train.pt' | xargs -0 du -cb | tail -1 | cut -f1)
total=$(( tree + $(du -cb "$carry"/* | tail -1 | cut -f1) ))
awk -v t="$tree" -v a="$total" 'BEGIN {
  printf "the tree without the resumable checkpoint %.1f MB; with the carry %.1f MB (the limit: %.1f)\n",
         t / 1e6, a / 1e6, 64 * 1048576 / 1e6 }'
