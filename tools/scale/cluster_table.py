#!/usr/bin/env python3
"""The README's "Scaling out" tables from tools/scale/cluster_test.sh's reports.

    cluster_table.py OUT_DIR STEADY_S PHASE_S
"""
import json
import os
import sys

out, steady_s, phase_s = sys.argv[1], sys.argv[2], sys.argv[3]


def report(name):
    return json.load(open(os.path.join(out, name + ".json")))


def signal_of(name):
    return "KILL" if name.startswith("failover") else "TERM"


def words(name):
    return open(os.path.join(out, name)).read().split()


print(f"8 sessions at 30 Hz for {steady_s} s (one walking take each, head, wrists and fingertips):\n")
print("| path | sessions on instance 1 / 2 | frames | unanswered | errors | p50 ms | p99 ms | max ms |")
print("|---|---|---|---|---|---|---|---|")
for name, label, spread in [("direct-ws-1", "WebSocket direct to instance 1", "4 / -"),
                            ("direct-ws-2", "WebSocket direct to instance 2", "- / 4"),
                            ("balanced-ws", "WebSocket through HAProxy", None),
                            ("direct-zmq-1", "ZeroMQ direct to instance 1", "4 / -"),
                            ("direct-zmq-2", "ZeroMQ direct to instance 2", "- / 4"),
                            ("balanced-zmq", "ZeroMQ through HAProxy", None)]:
    r = report(name)
    if spread is None:
        a, b = words(name + ".spread")
        spread = f"{a} / {b}"
    print(f"| {label} | {spread} | {r['frames_tried']} | {r['unanswered']} | {r['errors']} | "
          f"{r['latency_ms_p50']:.2f} | {r['latency_ms_p99']:.2f} | {r['latency_ms_max']:.2f} |")

print(f"\nAn instance lost a third of the way into 8 sessions at 30 Hz for {phase_s} s "
      "(the one holding more sessions):\n")
print("| event | sessions moved | frames unanswered per moved session (max) | answered again after, ms (max) "
      "| window solved again after, ms (max) | errors | instance exit |")
print("|---|---|---|---|---|---|---|")
for name, label in [("failover-ws", "WebSocket: SIGKILL"), ("drain-ws", "WebSocket: SIGTERM (drain)"),
                    ("failover-zmq", "ZeroMQ: SIGKILL"), ("drain-zmq", "ZeroMQ: SIGTERM (drain)")]:
    r = report(name)
    before = words(name + ".before")
    victim, status, exited_s, after = words(name + ".after")
    moved = [s for s in r["per_session"] if s["reopened"] > 0]
    lost = [s["unanswered"] for s in moved]
    gaps = [s["max_gap_ms"] for s in moved]
    warm = [s["rewarm_ms"] for s in moved if s["rewarm_ms"] >= 0]
    mean = lambda v: sum(v) / len(v) if v else 0
    exit_text = "killed" if signal_of(name) == "KILL" else f"status {status} after {exited_s} s"
    print(f"| {label} of instance {victim} ({before[int(victim) - 1]} sessions) | {len(moved)} | "
          f"{mean(lost):.1f} ({max(lost, default=0)}) | {mean(gaps):.0f} ({max(gaps, default=0):.0f}) | "
          f"{mean(warm):.0f} ({max(warm, default=0):.0f}) | {r['errors']} | {exit_text} |")
