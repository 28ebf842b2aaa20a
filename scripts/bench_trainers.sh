#!/usr/bin/env bash
# Back-to-back throughput of the trainers on this machine (issue #13, item 3):
#   serial     learner train --serial --envs 2E          (one run, the update's default threads)
#   two-serial two of those at the same time             (what scripts/reproduce.sh does)
#   multi      learner train --skip-eval                 (2 actors x E envs: the same batch)
# and the ratios: multi / serial (target >= 1.6) and multi / two-serial summed
# frames/s (target >= 0.85). Wall time is end to end, start-up included.
#
# usage: scripts/bench_trainers.sh [--frames N] [--room R] [--model M] [--envs E]
set -euo pipefail
cd "$(dirname "$0")/.."

FRAMES=1000000
ROOM=kitchen
MODEL=gcn
ENVS=16
while [[ $# -gt 0 ]]; do
    case "$1" in
        --frames) FRAMES="$2"; shift 2 ;;
        --room) ROOM="$2"; shift 2 ;;
        --model) MODEL="$2"; shift 2 ;;
        --envs) ENVS="$2"; shift 2 ;;
        -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
        *) echo "bench_trainers.sh: unknown option '$1'" >&2; exit 2 ;;
    esac
done
[[ "$FRAMES" =~ ^[1-9][0-9]*$ ]] || { echo "--frames must be a positive integer" >&2; exit 2; }
[[ "$ENVS" =~ ^[1-9][0-9]*$ ]] || { echo "--envs must be a positive integer" >&2; exit 2; }

LEARNER=${LEARNER:-target/release/learner}
if [[ "$LEARNER" == target/release/learner ]]; then
    cargo build --release -p learner -p actor >&2
fi
work=$(mktemp -d /tmp/priornav-bench-XXXXXX)
trap 'rm -rf "$work"' EXIT
common=(--room "$ROOM" --model "$MODEL" --frames "$FRAMES")

now() { date +%s.%N; }
elapsed() { echo "$2 - $1" | bc; }

t0=$(now)
"$LEARNER" train --serial "${common[@]}" --envs $((2 * ENVS)) --run-dir "$work/serial" >"$work/serial.log" 2>&1
serial_s=$(elapsed "$t0" "$(now)")

t0=$(now)
"$LEARNER" train --serial "${common[@]}" --envs $((2 * ENVS)) --run-dir "$work/pair-a" >"$work/pair-a.log" 2>&1 &
pair=$!
"$LEARNER" train --serial "${common[@]}" --envs $((2 * ENVS)) --run-dir "$work/pair-b" >"$work/pair-b.log" 2>&1
wait "$pair"
pair_s=$(elapsed "$t0" "$(now)")

t0=$(now)
"$LEARNER" train --skip-eval --actors 2 "${common[@]}" --envs "$ENVS" --run-dir "$work/multi" >"$work/multi.log" 2>&1
multi_s=$(elapsed "$t0" "$(now)")

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "$ROOM $MODEL, $FRAMES frames, batch $((2 * ENVS)) environments x T per update"
printf '%-44s %8.1f s %8.0f frames/s\n' "serial (--envs $((2 * ENVS)))" "$serial_s" "$(echo "$FRAMES / $serial_s" | bc -l)"
printf '%-44s %8.1f s %8.0f frames/s summed\n' "two serial runs at once" "$pair_s" "$(echo "2 * $FRAMES / $pair_s" | bc -l)"
printf '%-44s %8.1f s %8.0f frames/s\n' "multi-process (2 actors x $ENVS envs)" "$multi_s" "$(echo "$FRAMES / $multi_s" | bc -l)"
printf '(a) multi / serial:              %.2fx (target >= 1.6)\n' "$(echo "$serial_s / $multi_s" | bc -l)"
printf '(b) multi / two serial (summed): %.2fx (target >= 0.85)\n' "$(echo "$pair_s / (2 * $multi_s)" | bc -l)"
grep -h "^time:" "$work/serial.log" | sed 's/^/serial /'
grep -h "supervisor:   " "$work/multi.log" | sed 's/^supervisor:  /multi/'
