#!/usr/bin/env bash
# What the height field costs a walking policy per terrain family (BENCHMARKS.md, "Session
# 18"): the shipped expert on the randomized target, one thread, with the terrain made of one
# family only. Tiles of only `flat` keep the height field (all heights 0) under every foot —
# what the field would still cost if stair tiles became boxes laid on it. Alternating rounds,
# one line per variant and round: round, variant, env steps/s, success.
#   scripts/terrain-family-bench.sh [DRDP_BINARY] [ROUNDS] [ENVS]
set -euo pipefail
BIN=${1:-target/release/drdp}; ROUNDS=${2:-3}; ENVS=${3:-50}
# shellcheck source=scripts/terrain-mix.sh
source "$(dirname "$0")/terrain-mix.sh"
names=(default flat-field stairs plane)
args=("--target randomized" "--target randomized $(only flat=1.0)"
  "--target randomized $(only stairs_up=0.5 stairs_down=0.5)"
  "--target randomized --set randomization.terrain.enabled=false")
for r in $(seq 1 "$ROUNDS"); do
  for i in "${!names[@]}"; do
    t0=$(date +%s.%N)
    # shellcheck disable=SC2086
    s=$("$BIN" expert eval --checkpoint models/expert-h1 --envs "$ENVS" --threads 1 ${args[$i]} --json 2>/dev/null |
      python3 -c "import json,sys; d=json.load(sys.stdin); print(d['success_rate'], d['episodes']*d['mean_episode_length_s']*50)")
    t1=$(date +%s.%N)
    read -r succ steps <<<"$s"
    python3 -c "print($r, '${names[$i]}', round($steps / ($t1 - $t0)), $succ)"
  done
done
