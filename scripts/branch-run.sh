#!/usr/bin/env bash
# Branch an expert run at one of its snapshots with a changed config (how runs AI, AJ and ANc
# of BENCHMARKS.md were made): the snapshot's checkpoint becomes the new run's checkpoint, with
# CONFIG as its config, and the parent's metrics are copied (resuming drops the lines past the
# snapshot), so
#   drdp expert train --out NEW_RUN --resume
# continues from there under CONFIG. CONFIG must agree with the parent's up to the snapshot's
# iteration for the branch to equal a from-scratch run of CONFIG (add curriculum stages from
# that iteration on; keys that cannot change during a run are refused by drdp on resume).
# Snapshots carry no replay buffer: the discriminator's replay restarts empty at the branch,
# which then differs from the from-scratch run. A run folder's own checkpoint carries it, so a
# branch of a folder holding a copy of RUN/checkpoint taken at iteration N (and RUN's
# metrics.jsonl) is that run exactly (runs AQ-AV, BENCHMARKS session 28; scripts/keep-checkpoint.sh
# makes such copies while the parent runs):
#   scripts/branch-run.sh runs/exp/AN/snapshots/it-01800 docs/runs/expert-anc/config.toml runs/exp/ANc
#   scripts/branch-run.sh runs/exp/AO@1400 docs/runs/expert-au/config.toml runs/exp/AU
set -euo pipefail
[ $# -eq 3 ] || { echo "usage: $0 PARENT_RUN/snapshots/it-N|PARENT_RUN CONFIG.toml NEW_RUN" >&2; exit 2; }
SNAP=${1%/}; CONFIG=$2; NEW=$3
[ -f "$SNAP/checkpoint/state.json" ] || { echo "$SNAP/checkpoint/state.json: no checkpoint there (pick a run folder or one under RUN/snapshots/)" >&2; exit 1; }
[ -f "$CONFIG" ] || { echo "$CONFIG: no such config" >&2; exit 1; }
[ -e "$NEW" ] && { echo "$NEW: already exists (pick a new folder, or resume it)" >&2; exit 1; }
# A snapshot lives in PARENT/snapshots/it-N; a run folder's own checkpoint branches too.
if [ -f "$SNAP/metrics.jsonl" ]; then PARENT=$SNAP; else PARENT=$(dirname "$(dirname "$SNAP")"); fi
ITER=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["iteration"])' "$SNAP/checkpoint/state.json")
# Build under a temporary name and rename at the end, so a failure leaves no half-made run.
TMP="$NEW.branching"; rm -rf "$TMP"; mkdir -p "$TMP"
cp -r "$SNAP/checkpoint" "$TMP/checkpoint"
cp "$CONFIG" "$TMP/checkpoint/config.toml"
# The whole log: `--resume` keeps only the lines its checkpoint covers (MetricsLog::resume).
if [ -f "$PARENT/metrics.jsonl" ]; then cp "$PARENT/metrics.jsonl" "$TMP/metrics.jsonl"; fi
mv "$TMP" "$NEW"
echo "$NEW: branched from $SNAP at iteration $ITER; continue with: drdp expert train --out $NEW --resume"
