#!/usr/bin/env bash
# MuJoCo solver and contact options on rough ground (BENCHMARKS.md, "Session 14"): alternating
# rounds of `drdp sim bench --randomize all --threads 1`, one line per option and round:
# round, option, env steps/s, raw mj_step/s.
#   scripts/solver-bench.sh [DRDP_BINARY] [ROUNDS]
set -euo pipefail
BIN=${1:-target/release/drdp}; ROUNDS=${2:-3}
TMP=$(mktemp -d); trap 'rm -rf "$TMP"' EXIT
names=(default iters4 tol1e-6 cg elliptic feet)
keys=('' 'solver_iterations = 4' 'solver_tolerance = 1e-6' 'solver = "cg"' 'cone = "elliptic"' 'terrain_contacts = "feet"')
for i in "${!names[@]}"; do printf '[physics]\n%s\n' "${keys[$i]}" > "$TMP/${names[$i]}.toml"; done
for r in $(seq 1 "$ROUNDS"); do
  for n in "${names[@]}"; do
    "$BIN" sim bench --config "$TMP/$n.toml" --randomize all --threads 1 --seconds 10 --json 2>/dev/null |
      python3 -c "import json,sys; d=json.load(sys.stdin); print($r, '$n', round(d['env_steps_per_s']), round(d['raw_mj_steps_per_s']))"
  done
done
