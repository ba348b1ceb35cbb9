#!/usr/bin/env python3
"""The Bandai-Namco captures small enough to travel to the device machine.

    pack_captures.py BANDAI.tar.xz OUT.tar.xz [--exclude PATTERN ...]

Writes the takes whose file name contains none of the patterns (the held-out categories stay
behind), with the archive's licence, README and labels. Each motion value is rounded: rotations
to 0.1 degree, positions to 0.01 cm (the capture's own unit). The full archive is 79 MB, over the
64 MiB that a device call carries; rounded, the seen categories pack to about a third.
Joint positions move by under 1 mm (0.05 degrees over a metre of limb), so the prepared windows
are the same motion, and `fusion-data prepare` on them splits the same takes the same way, since
the split shuffles the sorted take names.
"""
import argparse
import io
import os
import sys
import tarfile


def rounded(bvh, name):
    """The BVH text with its MOTION values rounded by channel kind."""
    lines = bvh.split("\n")
    channels = []  # True for a position channel, in the order the MOTION rows hold them
    for line in lines:
        words = line.split()
        if words and words[0] == "CHANNELS":
            channels += [w.endswith("position") for w in words[2:]]
        if line.strip() == "MOTION":
            break
    else:
        sys.exit(f"pack_captures: {name}: no MOTION section")
    start = lines.index("MOTION") + 3  # MOTION, Frames:, Frame Time:
    out = lines[:start]
    for number, line in enumerate(lines[start:], start + 1):
        values = line.split()
        if not values:
            continue
        if len(values) != len(channels):
            sys.exit(f"pack_captures: {name}:{number}: {len(values)} values, "
                     f"{len(channels)} channels")
        row = []
        for value, position in zip(values, channels):
            text = "%.*f" % (2 if position else 1, float(value))
            text = text.rstrip("0").rstrip(".") if "." in text else text
            row.append("0" if text in ("-0", "") else text)
        out.append(" ".join(row))
    return "\n".join(out) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("archive")
    parser.add_argument("out")
    parser.add_argument("--exclude", nargs="*", default=[])
    args = parser.parse_args()
    kept = skipped = 0
    with tarfile.open(args.archive, "r:*") as source, \
            tarfile.open(args.out + ".partial", "w:xz", preset=9) as sink:
        for member in source:
            if not member.isfile():
                continue
            base = os.path.basename(member.name)
            if any(p in base for p in args.exclude):
                skipped += 1
                continue
            data = source.extractfile(member).read()
            if base.lower().endswith(".bvh"):
                data = rounded(data.decode("utf-8"), member.name).encode("utf-8")
                kept += 1
            info = tarfile.TarInfo(member.name)
            info.size = len(data)
            info.mtime = member.mtime
            sink.addfile(info, io.BytesIO(data))
    os.replace(args.out + ".partial", args.out)
    print(f"pack_captures: {kept} takes rounded into {args.out} "
          f"({os.path.getsize(args.out) / 1e6:.1f} MB), {skipped} left out")


if __name__ == "__main__":
    main()
