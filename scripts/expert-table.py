#!/usr/bin/env python3
"""expert-table.py OUT.jsonl [...]: the Markdown rows of an expert's BENCHMARKS table from the
JSON lines `scripts/eval-expert-commands.sh` writes (one file per expert): success, tracking,
mean velocity and yaw rate, turn-rate error, and the gait when the result has one.
  scripts/expert-table.py runs/exp/AL-best.jsonl
Plain Python 3, no packages."""
import json, sys

print("| expert | case | success | tracking m/s | mean vx, vy | yaw rate | turn err | steps/s | stride m | double support |")
print("|---|---|---|---|---|---|---|---|---|---|")
for path in sys.argv[1:]:
    for line in open(path):
        if not line.strip():
            continue
        row = json.loads(line)
        r = row["r"]
        g = r.get("gait") or {}
        gait = (f"{g['step_frequency_hz']:.2f} | {g['stride_length_m']:.2f} | "
                f"{g['double_support_fraction']:.2f}") if g else "| |"
        vx, vy = r.get("mean_velocity_xy", [0.0, 0.0])
        print(f"| {path} | {row['what']} | {r['success_rate']:.2f} | {r['tracking']:.3f} | "
              f"{vx:+.2f}, {vy:+.2f} | {r.get('mean_yaw_rate', 0.0):+.2f} | "
              f"{r.get('turn_rate_error', 0.0):.2f} | {gait} |")
