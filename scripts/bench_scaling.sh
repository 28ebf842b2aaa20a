#!/usr/bin/env bash
# Scaling of the multi-process trainer across cores and actors (issue #13, item 5):
# `learner train --skip-eval` back to back on this machine with
#   - all cores (up to --max-cores) and 1, 2, 3, 4 actors;
#   - one core (taskset -c 0) and 2 actors;
# then `learner scaling` calibrates its throughput model on the all-cores, 2-actor run,
# compares it with every run and predicts more cores, and draws scaling.png.
#
# usage: scripts/bench_scaling.sh [--frames N] [--model M] [--room R] [--actors "1 2 3 4"]
#                                 [--out DIR]
set -euo pipefail
cd "$(dirname "$0")/.."

FRAMES=500000
MODEL=gcn
ROOM=kitchen
ACTOR_COUNTS="1 2 3 4"
OUT=
while [[ $# -gt 0 ]]; do
    case "$1" in
        --frames) FRAMES="$2"; shift 2 ;;
        --model) MODEL="$2"; shift 2 ;;
        --room) ROOM="$2"; shift 2 ;;
        --actors) ACTOR_COUNTS="$2"; shift 2 ;;
        --out) OUT="$2"; shift 2 ;;
        -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
        *) echo "bench_scaling.sh: unknown option '$1'" >&2; exit 2 ;;
    esac
done
[[ "$FRAMES" =~ ^[1-9][0-9]*$ ]] || { echo "--frames must be a positive integer" >&2; exit 2; }
command -v taskset >/dev/null || { echo "bench_scaling.sh: needs taskset (util-linux)" >&2; exit 2; }

LEARNER=${LEARNER:-target/release/learner}
if [[ "$LEARNER" == target/release/learner ]]; then
    cargo build --release -p learner -p actor >&2
fi
OUT=${OUT:-$(mktemp -d /tmp/priornav-scaling-XXXXXX)}
mkdir -p "$OUT"
cores=$(nproc)
common=(--room "$ROOM" --model "$MODEL" --frames "$FRAMES" --skip-eval)

run() { # name, then the command's prefix (taskset ...) and actors
    local name="$1" actors="$2"; shift 2
    rm -rf "${OUT:?}/$name"
    local t0 t1
    t0=$(date +%s.%N)
    "$@" "$LEARNER" train "${common[@]}" --actors "$actors" --run-dir "$OUT/$name" >"$OUT/$name.log" 2>&1
    t1=$(date +%s.%N)
    printf '%-14s %6.1f s end to end\n' "$name" "$(echo "$t1 - $t0" | bc)"
}

echo "machine: $cores cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'); $ROOM $MODEL, $FRAMES frames per run"
runs=()
for actors in $ACTOR_COUNTS; do
    run "c$cores-a$actors" "$actors" env
    runs+=("$OUT/c$cores-a$actors")
done
if [[ $cores -gt 1 ]]; then
    run "c1-a2" 2 taskset -c 0
    runs+=("$OUT/c1-a2")
fi
calibration="$OUT/c$cores-a2"
[[ -d "$calibration" ]] || calibration="${runs[0]}"
others=()
for dir in "${runs[@]}"; do [[ "$dir" == "$calibration" ]] || others+=("$dir"); done
"$LEARNER" scaling --calibrate "$calibration" "${others[@]}" --out "$OUT/scaling.png"
echo "runs and logs in $OUT"
