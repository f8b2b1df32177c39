#!/usr/bin/env bash
# Where on rough ground an expert loses its tracking (BENCHMARKS.md, "Session 31"): each expert
# on the randomized target's terrain made of one family only (`--set
# randomization.terrain.mix.*`), every other randomization family off, so only the ground
# differs from the flat target. The randomized target itself is bumps and waves
# (configs/env/eval-randomized.toml); the other families are there for comparison. One
# Markdown table: per family, each expert's success / tracking m/s / mean vx m/s.
#   scripts/terrain-family-eval.sh DRDP_BINARY ENVS EXPERT_DIR...
set -euo pipefail
[ $# -ge 3 ] || { echo "usage: $0 DRDP_BINARY ENVS EXPERT_DIR..." >&2; exit 2; }
BIN=$1; ENVS=$2; shift 2
# shellcheck source=scripts/terrain-mix.sh
source "$(dirname "$0")/terrain-mix.sh"
OFF=(--set randomization.dynamics.enabled=false --set randomization.perturbations.enabled=false
  --set randomization.scale.enabled=false --set randomization.init_state.enabled=false)
header="| family |"; rule="|---|"
for e in "$@"; do header="$header $e |"; rule="$rule---|"; done
echo "$header"; echo "$rule"
for fam in "${FAMILIES[@]}"; do
  read -r -a mix <<<"$(only "$fam=1.0")"
  row="| $fam |"
  for e in "$@"; do
    cell=$("$BIN" expert eval --checkpoint "$e" --target randomized --envs "$ENVS" --seed 0 \
      "${OFF[@]}" "${mix[@]}" --json | python3 -c "import json,sys; d=json.load(sys.stdin)
print(f\"{d['success_rate']:.2f} / {d['tracking']:.3f} / {d['mean_velocity_xy'][0]:+.2f}\")")
    row="$row $cell |"
  done
  echo "$row"
done
