#!/usr/bin/env bash
# Back-to-back throughput of the trainers on this machine (issue #13, item 3):
#   serial     learner train --serial --envs 2E          (one run, the update's default threads)
#   two-serial two of those at the same time             (what scripts/reproduce.sh does)
#   multi      learner train --skip-eval                 (2 actors x E envs: the same batch)
#   gradients  learner train --skip-eval --actor-gradients (the same, the actors take the
#              gradients, reusing their rollouts' forward passes)
# and the ratios of each multi-process trainer: against serial (issue #24's targets:
# >= 1.9) and against two serial runs' summed frames/s (>= 0.97). Wall time is end to
# end, start-up included.
#
# With --compare OLD, instead: the serial trainer of OLD (another learner binary, for
# example one built from an earlier commit) and of this one, twice each, alternating
# (old, new, old, new), and the ratio new / old of their frames/s.
#
# usage: scripts/bench_trainers.sh [--frames N] [--room R] [--model M] [--envs E] [--compare OLD]
set -euo pipefail
cd "$(dirname "$0")/.."

FRAMES=1000000
ROOM=kitchen
MODEL=gcn
ENVS=16
COMPARE=
while [[ $# -gt 0 ]]; do
    case "$1" in
        --frames) FRAMES="$2"; shift 2 ;;
        --room) ROOM="$2"; shift 2 ;;
        --model) MODEL="$2"; shift 2 ;;
        --envs) ENVS="$2"; shift 2 ;;
        --compare) COMPARE="$2"; shift 2 ;;
        -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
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

if [[ -n "$COMPARE" ]]; then
    [[ -x "$COMPARE" ]] || { echo "--compare: no executable '$COMPARE'" >&2; exit 2; }
    declare -A total=([old]=0 [new]=0)
    for round in 1 2; do
        for which in old new; do
            binary=$LEARNER
            [[ $which == old ]] && binary=$COMPARE
            t0=$(now)
            "$binary" train --serial "${common[@]}" --envs $((2 * ENVS)) \
                --run-dir "$work/$which-$round" >"$work/$which-$round.log" 2>&1
            s=$(elapsed "$t0" "$(now)")
            total[$which]=$(echo "${total[$which]} + $s" | bc)
            printf '%-4s round %d %8.1f s %8.0f frames/s  %s\n' "$which" "$round" "$s" \
                "$(echo "$FRAMES / $s" | bc -l)" "$(grep -m1 '^time:' "$work/$which-$round.log" | cut -c1-160)"
        done
    done
    echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
    echo "$ROOM $MODEL, $FRAMES frames, serial --envs $((2 * ENVS)); old: $COMPARE, new: $LEARNER"
    printf 'serial frames/s new / old: %.2fx (mean of two runs each)\n' \
        "$(echo "${total[old]} / ${total[new]}" | bc -l)"
    exit 0
fi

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

t0=$(now)
"$LEARNER" train --skip-eval --actors 2 --actor-gradients "${common[@]}" --envs "$ENVS" \
    --run-dir "$work/gradients" >"$work/gradients.log" 2>&1
gradients_s=$(elapsed "$t0" "$(now)")

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "$ROOM $MODEL, $FRAMES frames, batch $((2 * ENVS)) environments x T per update"
printf '%-44s %8.1f s %8.0f frames/s\n' "serial (--envs $((2 * ENVS)))" "$serial_s" "$(echo "$FRAMES / $serial_s" | bc -l)"
printf '%-44s %8.1f s %8.0f frames/s summed\n' "two serial runs at once" "$pair_s" "$(echo "2 * $FRAMES / $pair_s" | bc -l)"
printf '%-44s %8.1f s %8.0f frames/s\n' "multi-process (2 actors x $ENVS envs)" "$multi_s" "$(echo "$FRAMES / $multi_s" | bc -l)"
printf '%-44s %8.1f s %8.0f frames/s\n' "actor gradients (2 actors x $ENVS envs)" "$gradients_s" "$(echo "$FRAMES / $gradients_s" | bc -l)"
printf '(a) multi / serial:                        %.2fx\n' "$(echo "$serial_s / $multi_s" | bc -l)"
printf '(b) multi / two serial (summed):           %.2fx\n' "$(echo "$pair_s / (2 * $multi_s)" | bc -l)"
printf '(a) actor gradients / serial:              %.2fx (target >= 1.9)\n' "$(echo "$serial_s / $gradients_s" | bc -l)"
printf '(b) actor gradients / two serial (summed): %.2fx (target >= 0.97)\n' "$(echo "$pair_s / (2 * $gradients_s)" | bc -l)"
grep -h "^time:" "$work/serial.log" | sed 's/^/serial /'
grep -h "supervisor:   " "$work/multi.log" | sed 's/^supervisor:  /multi/'
grep -h "supervisor:   " "$work/gradients.log" | sed 's/^supervisor:  /gradients/'
