#!/usr/bin/env python3
"""The README's evaluation table from tables.sh's reports (and paper1_<task>.json, the paper
schedule on one window of a task): every task, every method that ran, one row each, with where
the row comes from (windows).

    python3 tools/eval/readme_table.py [build/eval]
"""
import json
import os
import sys

d = sys.argv[1] if len(sys.argv) > 1 else "build/eval"
tasks = ["vr", "pelvis", "head", "left_wrist", "right_wrist", "left_foot", "right_foot",
         "all_joints", "fingertips"]
methods = ["ik", "sequential", "fast", "paper"]
reports = {}
names = ["report.json", "vr8.json", "paper2.json"]
names += sorted(n for n in os.listdir(d) if n.startswith("paper1_") and n.endswith(".json"))
for name in names:
    path = os.path.join(d, name)
    if os.path.exists(path):
        reports[name] = json.load(open(path))["results"]


def number(v):
    return "%.3g" % v if abs(v) < 100 else "%.0f" % v


cols = ["avg_error_cm", "traj_err_50", "traj_err_10", "traj_err_5", "loc_err_50", "loc_err_10",
        "loc_err_5", "skating_ratio", "mpjpe_cm", "mpjpe_lower_cm", "mpjpe_hands_cm",
        "mpjve_cm_s", "jitter", "capture_jitter", "seconds_per_window", "windows"]
print("| task | method | avg err | traj 50 | traj 10 | traj 5 | loc 50 | loc 10 | loc 5 | skating % "
      "| MPJPE | lower | hands | MPJVE | jitter | jitter (capture) | s/window | windows | report |")
print("|" + "---|" * 19)
for t in tasks:
    for m in methods:
        for name, r in reports.items():
            row = r.get(t, {}).get(m)
            if row is None:
                continue
            # Reports written before the capture's figures were added have no capture_jitter.
            cells = [str(row[c]) if c == "windows" else number(row[c]) if c in row else "-"
                     for c in cols]
            print("| %s | %s | %s | %s |" % (t, m, " | ".join(cells), name))
