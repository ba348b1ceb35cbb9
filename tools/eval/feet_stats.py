#!/usr/bin/env python3
"""How the feet of fusion's BVH results move: is a low skating figure feet that stay put, or
feet that float above the skating metric's 5 cm?

    python3 tools/eval/feet_stats.py DIR...

For every folder (the .bvh files fusion-make, fusion-sample or fusion-eval write: the SMPL-X
skeleton, metres, y up, floor at 0), over all frame steps of all its files:
  skating     the share of steps on which a foot (joints left_foot, right_foot) is below 5 cm at
              both ends and moves faster than 0.5 m/s along the floor (the step alone; the
              runtime's skating_ratio also asks the 5-frame average to exceed it);
  low         the share of foot steps with the foot below 5 cm at both ends (where the metric looks);
  pelvis      the pelvis's mean speed along the floor, cm/s;
  feet        the feet's mean speed along the floor, cm/s, and relative to the pelvis.
Only the chains from the pelvis to the feet are evaluated; standard library only.
"""
import glob
import math
import sys

LOW_M = 0.05
SLIDE_MPS = 0.5


def rotation(axis, degrees):
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    if axis == "X":
        return [[1, 0, 0], [0, c, -s], [0, s, c]]
    if axis == "Y":
        return [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    return [[c, -s, 0], [s, c, 0], [0, 0, 1]]


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def apply(a, v):
    return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]


def parse(path):
    """Joints (name, parent, offset, channels, first channel), frame rate and frames."""
    lines = open(path).read().split("\n")
    joints, stack, channel, current, i = [], [], 0, -1, 0
    while not lines[i].startswith("MOTION"):
        t = lines[i].split()
        if t and t[0] in ("ROOT", "JOINT", "End"):
            name = t[1] if t[0] != "End" else "end"
            joints.append({"name": name, "parent": stack[-1] if stack else -1, "channels": []})
            current = len(joints) - 1
        elif t and t[0] == "{":
            stack.append(current)
        elif t and t[0] == "}":
            stack.pop()
        elif t and t[0] == "OFFSET":
            joints[current]["offset"] = [float(x) for x in t[1:4]]
        elif t and t[0] == "CHANNELS":
            joints[current]["channels"] = t[2:]
            joints[current]["first"] = channel
            channel += int(t[1])
        i += 1
    frame_time = float(lines[i + 2].split()[-1])
    frames = [[float(x) for x in line.split()] for line in lines[i + 3:] if line.strip()]
    return joints, 1 / frame_time, frames


def positions(joints, frame, wanted):
    chain = set()
    for j in wanted:
        while j >= 0:
            chain.add(j)
            j = joints[j]["parent"]
    world_r, world_p = {}, {}
    for j in sorted(chain):  # parents come before children in a BVH
        joint = joints[j]
        r, t = [[1, 0, 0], [0, 1, 0], [0, 0, 1]], list(joint["offset"])
        for k, name in enumerate(joint["channels"]):
            value = frame[joint["first"] + k]
            if name.endswith("position"):
                t["XYZ".index(name[0])] = value
            else:
                r = matmul(r, rotation(name[0], value))
        parent = joint["parent"]
        if parent < 0:
            world_r[j], world_p[j] = r, t
        else:
            world_r[j] = matmul(world_r[parent], r)
            world_p[j] = [a + b for a, b in zip(world_p[parent], apply(world_r[parent], t))]
    return world_p


def folder_stats(folder):
    steps = skating = low = 0
    pelvis_m = feet_m = relative_m = seconds = 0.0
    files = sorted(glob.glob(folder + "/*.bvh"))
    for path in files:
        joints, fps, frames = parse(path)
        index = {j["name"]: i for i, j in enumerate(joints)}
        pelvis, feet = index["pelvis"], [index["left_foot"], index["right_foot"]]
        p = [positions(joints, f, [pelvis] + feet) for f in frames]
        for t in range(1, len(p)):
            steps += 1
            seconds += 1 / fps
            dp = [p[t][pelvis][k] - p[t - 1][pelvis][k] for k in (0, 2)]
            pelvis_m += math.hypot(*dp)
            slid = False
            for foot in feet:
                a, b = p[t - 1][foot], p[t][foot]
                d = [b[0] - a[0], b[2] - a[2]]
                feet_m += math.hypot(*d) / 2
                relative_m += math.hypot(d[0] - dp[0], d[1] - dp[1]) / 2
                if a[1] < LOW_M and b[1] < LOW_M:
                    low += 1
                    slid = slid or math.hypot(*d) * fps > SLIDE_MPS
            skating += slid
    if steps == 0:
        return f"{folder}: no .bvh files"
    return (f"{folder}: {len(files)} files, {steps} steps; skating {100 * skating / steps:.1f}%, "
            f"low {100 * low / (2 * steps):.0f}% of foot steps; pelvis {100 * pelvis_m / seconds:.1f} "
            f"cm/s, feet {100 * feet_m / seconds:.1f} cm/s ({100 * relative_m / seconds:.1f} "
            f"relative to the pelvis)")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    for d in sys.argv[1:]:
        print(folder_stats(d))
