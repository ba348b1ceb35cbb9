#!/usr/bin/env bash
# tools/device/pack_captures.py on real takes: the held-out category stays behind, the licence
# travels, every rounded value is within half its step of the capture's, and fusion-data reads
# the rounded take as it reads the original (the same frames; the root within 0.1 mm, every
# joint's rotation within 0.2 degrees, three rounded Euler angles compounding).
# Usage: device_pack_cli.sh BIN_DIR DATA_DIR
set -euo pipefail
bin=$1
data=$2
source "$(dirname "$0")/captures.sh"
require_captures "$data"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
here=$(cd "$(dirname "$0")/../.." && pwd)
walk=$(find "$data/bandai2/data" -name '*_walk_*.bvh' | sort | sed -n 1p)
wave=$(find "$data/bandai2/data" -name '*wave-both-hands*.bvh' | sort | sed -n 1p)
mkdir -p "$out/in/data"
cp "$walk" "$wave" "$out/in/data/"
cp "$data/bandai2/LICENSE" "$out/in/"
tar -C "$out/in" -cJf "$out/in.tar.xz" .
python3 "$here/tools/device/pack_captures.py" "$out/in.tar.xz" "$out/packed.tar.xz" \
  --exclude wave-both-hands > "$out/pack.txt"
grep -q "1 takes rounded" "$out/pack.txt" && grep -q "1 left out" "$out/pack.txt"
mkdir -p "$out/packed"
tar -C "$out/packed" -xJf "$out/packed.tar.xz"
rounded="$out/packed/data/$(basename "$walk")"
[ -f "$rounded" ] && [ -f "$out/packed/LICENSE" ]
[ ! -e "$out/packed/data/$(basename "$wave")" ]
python3 - "$walk" "$rounded" << 'PY'
import sys
def motion(path):
    lines = open(path).read().split("\n")
    kinds = []
    for line in lines:
        w = line.split()
        if w and w[0] == "CHANNELS":
            kinds += [c.endswith("position") for c in w[2:]]
    start = lines.index("MOTION") + 3
    return kinds, [[float(v) for v in l.split()] for l in lines[start:] if l.strip()]
kinds, a = motion(sys.argv[1])
_, b = motion(sys.argv[2])
assert len(a) == len(b) and len(a) > 10, (len(a), len(b))
worst = [0.0, 0.0]
for ra, rb in zip(a, b):
    for x, y, position in zip(ra, rb, kinds):
        worst[position] = max(worst[position], abs(x - y))
assert worst[0] <= 0.05 + 1e-9 and worst[1] <= 0.005 + 1e-9, worst
print("frames", len(a), "largest change: rotations %.3f deg, positions %.4f cm" % tuple(worst))
PY
"$bin/fusion-data" convert "$walk" --out "$out/a.npz" > /dev/null
"$bin/fusion-data" convert "$rounded" --out "$out/b.npz" > /dev/null
python3 - "$out/a.npz" "$out/b.npz" << 'PY'
import sys, zipfile, struct
def arrays(path):
    out = {}
    with zipfile.ZipFile(path) as z:
        for name in z.namelist():
            raw = z.read(name)
            header_len = struct.unpack("<H", raw[8:10])[0]
            header = raw[10:10 + header_len].decode("latin1")
            if "'<f8'" in header or "'<f4'" in header:
                size = 8 if "'<f8'" in header else 4
                body = raw[10 + header_len:]
                out[name] = struct.unpack("<%d%s" % (len(body) // size, "d" if size == 8 else "f"), body)
    return out
a, b = arrays(sys.argv[1]), arrays(sys.argv[2])
for key in ("trans.npy", "poses.npy"):
    assert len(a[key]) == len(b[key]), key
    worst = max(abs(x - y) for x, y in zip(a[key], b[key]))
    limit = 1e-4 if key == "trans.npy" else 3.5e-3  # metres; radians
    assert worst <= limit, (key, worst)
    print(key, "largest change %.2e" % worst)
PY
echo "device_pack_cli: ok"
