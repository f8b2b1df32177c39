#!/usr/bin/env python3
"""expert-table.py OUT.jsonl [...]: the Markdown rows of an expert's BENCHMARKS table from the
JSON lines `scripts/eval-expert-commands.sh` writes (one file per expert): success, tracking,
mean velocity and yaw rate, turn-rate error, smoothness, and the gait (cadence, stride, double
support, foot clearance) and the Fréchet² distance to the reference clip when the result has them.
  scripts/expert-table.py runs/exp/AL-best.jsonl
Plain Python 3, no packages."""
import json, sys

print("| expert | case | success | tracking m/s | mean vx, vy | yaw rate | turn err | smoothness "
      "| steps/s | stride m | double support | clearance m | Fréchet² |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for path in sys.argv[1:]:
    for line in open(path):
        if not line.strip():
            continue
        row = json.loads(line)
        r = row["r"]
        g = r.get("gait") or {}
        gait = (f"{g['step_frequency_hz']:.2f} | {g['stride_length_m']:.2f} | "
                f"{g['double_support_fraction']:.2f} | {g['foot_clearance_m']:.3f}") if g else "| | |"
        style = r.get("style") or {}
        frechet = f"{style['frechet']:.0f}" if "frechet" in style else ""
        vx, vy = r.get("mean_velocity_xy", [0.0, 0.0])
        print(f"| {path} | {row['what']} | {r['success_rate']:.2f} | {r['tracking']:.3f} | "
              f"{vx:+.2f}, {vy:+.2f} | {r.get('mean_yaw_rate', 0.0):+.2f} | "
              f"{r.get('turn_rate_error', 0.0):.2f} | {r['smoothness']:.0f} | {gait} | {frechet} |")
