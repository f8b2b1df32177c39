#!/usr/bin/env bash
# The CPU-scale study (configs/cpu/study.toml), run in the background from a pinned binary,
# resumable across sessions and machines:
#
#   scripts/study-cpu.sh start     build, pin runs/bin/drdp-<commit>, restore the finished
#                                  evaluations committed in results/cpu/ into runs/study-cpu/,
#                                  then run `drdp study --preset cpu --out runs/study-cpu`
#                                  under nohup nice (log: runs/study-cpu.log)
#   scripts/study-cpu.sh status    how many stages are finished, the last lines of the log
#   scripts/study-cpu.sh publish   merge, `drdp report`, and copy the outcome into results/cpu/
#                                  (results.csv/json, report.md/tex, plots, study.json,
#                                  timings.jsonl, eval/*.json, COMMIT) for git
#
# Restoring works because a finished cell is never redone (`Study::needed`): with its
# evaluation files on disk, its dataset and checkpoints are not needed again.
set -euo pipefail
cd "$(dirname "$0")/.."
STUDY=runs/study-cpu
RESULTS=results/cpu
PIN_FILE=runs/bin/study-cpu.pinned

pinned() {
    if [ -f "$PIN_FILE" ]; then cat "$PIN_FILE"; return; fi
    make deps >/dev/null
    cargo build --release -p drdp-cli >&2
    local c; c=$(git rev-parse --short=12 HEAD)
    mkdir -p runs/bin
    cp target/release/drdp "runs/bin/drdp-$c"
    echo "runs/bin/drdp-$c" > "$PIN_FILE"
    echo "runs/bin/drdp-$c"
}

restore() {
    [ -d "$RESULTS/eval" ] || return 0
    # Only results of this very grid and recipe: the committed preset and DP config must be
    # the ones in configs/cpu/ now.
    if ! cmp -s "$RESULTS/preset.toml" configs/cpu/study.toml || ! cmp -s "$RESULTS/dp.toml" configs/cpu/dp.toml; then
        echo "not restoring $RESULTS: its preset.toml or dp.toml differs from configs/cpu/ (a different study)" >&2
        return 0
    fi
    mkdir -p "$STUDY/eval"
    local n=0
    for f in "$RESULTS"/eval/*.json; do
        [ -e "$f" ] || continue
        local dst="$STUDY/eval/$(basename "$f")"
        if [ ! -f "$dst" ]; then cp "$f" "$dst"; n=$((n + 1)); fi
    done
    if [ -f "$RESULTS/timings.jsonl" ] && [ ! -f "$STUDY/timings.jsonl" ]; then
        cp "$RESULTS/timings.jsonl" "$STUDY/timings.jsonl"
    fi
    echo "restored $n finished evaluations from $RESULTS" >&2
}

case "${1:-}" in
start)
    bin=$(pinned)
    restore
    if pgrep -f "$bin study --preset cpu" >/dev/null; then
        echo "already running ($bin)"; exit 0
    fi
    nohup nice "$bin" study --preset cpu --out "$STUDY" >> runs/study-cpu.log 2>&1 &
    echo "started $bin study --preset cpu --out $STUDY (pid $!, log runs/study-cpu.log)"
    ;;
status)
    n=$(ls "$STUDY"/eval/*.json 2>/dev/null | wc -l)
    echo "$n evaluations finished (of 146)"
    tail -n 5 runs/study-cpu.log 2>/dev/null || true
    ;;
publish)
    bin=$(cat "$PIN_FILE" 2>/dev/null || echo target/release/drdp)
    "$bin" study --preset cpu --out "$STUDY" --stage merge >/dev/null
    # The report is regenerated with the current binary (it reads results.json only).
    cargo build --release -p drdp-cli >&2
    ./target/release/drdp report "$STUDY" --out "$RESULTS" >/dev/null
    mkdir -p "$RESULTS/eval"
    cp "$STUDY"/results.csv "$STUDY"/results.json "$STUDY"/study.json "$STUDY"/dp.toml "$RESULTS/"
    cp configs/cpu/study.toml "$RESULTS/preset.toml"
    cp "$STUDY"/timings.jsonl "$RESULTS/" 2>/dev/null || true
    cp "$STUDY"/eval/*.json "$RESULTS/eval/"
    # Which binaries ran the stages (each timing line names its commit).
    grep -o '"drdp":"[^"]*"' "$STUDY/timings.jsonl" 2>/dev/null | sort | uniq -c > "$RESULTS/COMMIT" || true
    rm -f "$RESULTS/index.html"
    echo "published into $RESULTS"
    ;;
*)
    sed -n '2,17p' "$0"; exit 2 ;;
esac
