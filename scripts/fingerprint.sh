#!/usr/bin/env bash
# Behaviour fingerprint (issue 18): runs a short job of each kind — collect, expert train,
# dp train (with a resume), study quick stage — with BINARY into OUT and prints the sha256 of
# every file they wrote. Wall-clock fields (steps_per_s, *_s timings, dates) are stripped from
# JSON lines first, since they differ run to run; everything else must be byte-identical
# between two builds that claim "behaviour unchanged":
#   scripts/fingerprint.sh runs/bin/drdp-OLD /tmp/fp-old > old.txt
#   scripts/fingerprint.sh target/release/drdp /tmp/fp-new > new.txt && diff old.txt new.txt
set -euo pipefail
BIN=$(realpath "$1"); OUT=$2
ROOT=$(cd "$(dirname "$0")/.." && pwd)
rm -rf "$OUT"; mkdir -p "$OUT"; cd "$OUT"
q() { "$@" > /dev/null 2>> log.txt; }
# collect: 2 files of 600 transitions, all randomization families
q "$BIN" collect --expert "$ROOT/models/expert-h1" --setup all --size 1200 --seed 3 \
  --envs 8 --threads 2 --transitions-per-file 600 --out ds
# expert train: 3 iterations of a tiny config, then resumed to 5
cat > expert.toml <<'T'
seed = 5
[ppo]
num_envs = 8
steps_per_env = 8
epochs = 1
minibatches = 2
[amp]
disc_batch = 16
[runner]
iterations = 3
checkpoint_every = 1
T
q "$BIN" expert train --config expert.toml --out expert
q "$BIN" expert train --config expert.toml --out expert --resume --iterations 5
# dp train: 6 steps with a checkpoint every 3
cat > dp.toml <<'T'
batch = 16
steps = 6
warmup_steps = 2
learning_rate = 1e-3
diffusion_steps = 10
[model]
d_model = 32
heads = 2
layers = 1
ff_dim = 64
T
q "$BIN" dp train --dataset ds --config dp.toml --seed 1 --out dp --checkpoint-every 3 --threads 2
# study: 2 setups × 1 size × 1 seed, flat target, tiny policy
cat > study.toml <<T
name = "fp"
expert = "$ROOT/models/expert-h1"
setups = ["none", "all"]
sizes = ["600"]
seeds = [1]
targets = ["flat"]
[collect]
envs = 8
threads = 2
transitions_per_file = 300
[dp]
config = "dp.toml"
threads = 2
[eval]
envs = 2
ddim_steps = 2
threads = 2
T
q "$BIN" study --preset study.toml --out study
strip() { python3 -c '
import json, os, re, sys
# FP_IGNORE_KEYS (a regex) drops more keys, to show that a change of format is the only one.
extra = os.environ.get("FP_IGNORE_KEYS")
TIME = re.compile(r"(_s$|per_s$|^seconds$|^drdp$|^jobs$|^time|^date|^started|^finished|^wall|elapsed|^host|^pid|^binary|^command" + ("|" + extra if extra else "") + ")")
def clean(v):
    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items() if not TIME.search(k)}
    if isinstance(v, list):
        return [clean(x) for x in v]
    return v
text = sys.stdin.read()
try:
    print(json.dumps(clean(json.loads(text)), sort_keys=True))
except ValueError:
    for line in text.splitlines():
        try:
            print(json.dumps(clean(json.loads(line)), sort_keys=True))
        except ValueError:
            print(line)
'; }
find . -type f ! -name log.txt ! -name '*.png' ! -name '*.svg' ! -name '*.toml' | LC_ALL=C sort | while read -r f; do
  case "$f" in
    *.jsonl|*.json) printf '%s  %s\n' "$(strip < "$f" | sha256sum | cut -c1-16)" "$f" ;;
    *) printf '%s  %s\n' "$(sha256sum < "$f" | cut -c1-16)" "$f" ;;
  esac
done
