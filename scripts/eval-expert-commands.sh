#!/usr/bin/env bash
# The expert tables of BENCHMARKS.md (issue 16): an expert on the reported seeds of both
# targets (100 envs) and under held commands on flat ground (20 envs), one JSON line each
# ({"what": …, "r": <drdp expert eval --json>}):
#   scripts/eval-expert-commands.sh target/release/drdp runs/expert/best out.jsonl
set -euo pipefail
[ $# -eq 3 ] || { echo "usage: $0 DRDP_BINARY EXPERT_DIR OUT.jsonl" >&2; exit 2; }
BIN=$1; RUN=$2; OUT=$3
TMP="$OUT.tmp"; : > "$TMP"
for t in flat randomized; do for s in 0 1; do
  # The flat target has no randomization: seed 1 repeats seed 0.
  [ "$t" = flat ] && [ "$s" = 1 ] && continue
  echo "{\"what\":\"$t-seed$s\",\"r\":$("$BIN" expert eval --checkpoint "$RUN" --target $t --envs 100 --seed $s --json)}" >> "$TMP"
done; done
for c in 0,0,0 0.5,0,0 -0.5,0,0 0,0.3,0 0,-0.3,0 0,0,0.5 0,0,-0.5 0.8,0,0.5; do
  echo "{\"what\":\"cmd $c\",\"r\":$("$BIN" expert eval --checkpoint "$RUN" --target flat --envs 20 --command $c --json)}" >> "$TMP"
done
mv "$TMP" "$OUT"
