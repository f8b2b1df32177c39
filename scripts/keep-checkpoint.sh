#!/usr/bin/env bash
# Keep copies of a running expert run's own checkpoint (replay buffer included, unlike the
# snapshots) at chosen iterations, as exact branch points for scripts/branch-run.sh:
#   scripts/keep-checkpoint.sh runs/exp/AT 1400 1800 &
# polls RUN/checkpoint/state.json every 5 s and, when it says N, copies RUN/checkpoint and
# RUN/metrics.jsonl to RUN@N/. The run checkpoints every runner.checkpoint_every iterations
# (minutes apart, each written whole under a temporary name and renamed), so a copy made
# within seconds of the state file is whole; the state file is read again after the copy, and
# if the run moved on meanwhile that iteration is given up (said on stderr), not retried.
# Exits when every iteration is kept or passed.
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: $0 RUN N [N ...]" >&2; exit 2; }
RUN=${1%/}; shift
iteration() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["iteration"])' "$RUN/checkpoint/state.json" 2>/dev/null || echo -1; }
for N in "$@"; do
  DEST="$RUN@$N"
  [ -f "$DEST/checkpoint/state.json" ] && { echo "$DEST: already kept"; continue; }
  while :; do
    IT=$(iteration)
    if [ "$IT" -gt "$N" ]; then echo "$RUN is past $N (at $IT): $DEST not kept" >&2; break; fi
    if [ "$IT" -eq "$N" ]; then
      TMP="$DEST.copying"; rm -rf "$TMP"; mkdir -p "$TMP"
      cp -r "$RUN/checkpoint" "$TMP/checkpoint"; cp "$RUN/metrics.jsonl" "$TMP/metrics.jsonl"
      if [ "$(iteration)" -eq "$N" ]; then mv "$TMP" "$DEST"; echo "$DEST: kept"; break; fi
      rm -rf "$TMP"; echo "$RUN moved on while copying: $DEST not kept" >&2; break
    fi
    sleep 5
  done
done
