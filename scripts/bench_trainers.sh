#!/usr/bin/env bash
# Throughput of the trainers on this machine (issues #13, #24, #42):
#   serial     learner train --serial --envs 2E          (one run, the update's default threads)
#   pair       two of those at the same time             (what scripts/reproduce.sh does)
#   multi      learner train --skip-eval                 (2 actors x E envs, trajectories: the same batch)
#   gradients  learner train --skip-eval --actor-gradients (the same, the actors take the
#              gradients, reusing their rollouts' forward passes)
# Each trainer runs --rounds times (default 3), the order rotated every round so that no
# trainer always runs first or last; every ratio is taken within a round (the machine's
# speed drifts between rounds by up to a third) and printed as the median of the rounds
# with its spread (min-max): multi and gradients against serial (issue #24's target for
# gradients: >= 1.9) and against the pair's summed frames/s (>= 0.97). Wall time is end
# to end, start-up included.
#
# With --compare OLD: one trainer (--trainer serial|multi|gradients, default serial) of
# OLD (another learner binary with its actor beside it, for example one built from an
# earlier commit) and of this one, alternating old, new, new, old, ... for --rounds
# rounds, and the median and spread of the per-round ratio new / old of their frames/s.
#
# usage: scripts/bench_trainers.sh [--frames N] [--room R] [--model M] [--envs E] [--rounds K]
#                                  [--compare OLD [--trainer T]]
set -euo pipefail
cd "$(dirname "$0")/.."

FRAMES=1000000
ROOM=kitchen
MODEL=gcn
ENVS=16
ROUNDS=3
COMPARE=
TRAINER=serial
while [[ $# -gt 0 ]]; do
    case "$1" in
        --frames) FRAMES="$2"; shift 2 ;;
        --room) ROOM="$2"; shift 2 ;;
        --model) MODEL="$2"; shift 2 ;;
        --envs) ENVS="$2"; shift 2 ;;
        --rounds) ROUNDS="$2"; shift 2 ;;
        --compare) COMPARE="$2"; shift 2 ;;
        --trainer) TRAINER="$2"; shift 2 ;;
        -h|--help) sed -n '2,21p' "$0"; exit 0 ;;
        *) echo "bench_trainers.sh: unknown option '$1'" >&2; exit 2 ;;
    esac
done
[[ "$FRAMES" =~ ^[1-9][0-9]*$ ]] || { echo "--frames must be a positive integer" >&2; exit 2; }
[[ "$ENVS" =~ ^[1-9][0-9]*$ ]] || { echo "--envs must be a positive integer" >&2; exit 2; }
[[ "$ROUNDS" =~ ^[1-9][0-9]*$ ]] || { echo "--rounds must be a positive integer" >&2; exit 2; }
case "$TRAINER" in
    serial|multi|gradients) ;;
    *) echo "--trainer must be serial, multi or gradients, got '$TRAINER'" >&2; exit 2 ;;
esac

LEARNER=${LEARNER:-target/release/learner}
if [[ "$LEARNER" == target/release/learner ]]; then
    cargo build --release -p learner -p actor >&2
fi
work=$(mktemp -d /tmp/priornav-bench-XXXXXX)
trap 'rm -rf "$work"' EXIT
common=(--room "$ROOM" --model "$MODEL" --frames "$FRAMES")

now() { date +%s.%N; }

# run_trainer BINARY TRAINER DIR: trains one run (two for the pair) and prints its wall
# seconds.
run_trainer() {
    local binary=$1 trainer=$2 dir=$3 t0 pair
    t0=$(now)
    case "$trainer" in
        serial)
            "$binary" train --serial "${common[@]}" --envs $((2 * ENVS)) --run-dir "$dir" >"$dir.log" 2>&1 ;;
        pair)
            "$binary" train --serial "${common[@]}" --envs $((2 * ENVS)) --run-dir "$dir-a" >"$dir-a.log" 2>&1 &
            pair=$!
            "$binary" train --serial "${common[@]}" --envs $((2 * ENVS)) --run-dir "$dir-b" >"$dir-b.log" 2>&1
            wait "$pair" ;;
        multi)
            "$binary" train --skip-eval --actors 2 "${common[@]}" --envs "$ENVS" --run-dir "$dir" >"$dir.log" 2>&1 ;;
        gradients)
            "$binary" train --skip-eval --actors 2 --actor-gradients "${common[@]}" --envs "$ENVS" \
                --run-dir "$dir" >"$dir.log" 2>&1 ;;
    esac
    echo "$(now) - $t0" | bc
}

# frames_per_s TRAINER SECONDS: the run's frames/s (the pair's summed).
frames_per_s() {
    local runs=1
    [[ $1 == pair ]] && runs=2
    echo "$runs * $FRAMES / $2" | bc -l
}

# summary FORMAT VALUES...: "median X (min-max A-B, K rounds)" of the values, each
# number printed with the printf FORMAT (%.2f for ratios, %.0f for frames/s).
summary() {
    local format=$1
    shift
    printf '%s\n' "$@" | sort -g | awk -v f="$format" '
        { v[NR] = $1 }
        END {
            median = (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2
            printf "median " f " (min-max " f "-" f ", %d rounds)", median, v[1], v[NR], NR
        }'
}

machine() {
    echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), load before: $load_before"
}
load_before=$(cut -d' ' -f1-3 /proc/loadavg)

if [[ -n "$COMPARE" ]]; then
    [[ -x "$COMPARE" ]] || { echo "--compare: no executable '$COMPARE'" >&2; exit 2; }
    ratios=()
    for round in $(seq 1 "$ROUNDS"); do
        # old, new in odd rounds and new, old in even ones: each binary runs first as
        # often as the other.
        order=(old new)
        (( round % 2 == 0 )) && order=(new old)
        declare -A rate=()
        for which in "${order[@]}"; do
            binary=$LEARNER
            [[ $which == old ]] && binary=$COMPARE
            s=$(run_trainer "$binary" "$TRAINER" "$work/$which-$round")
            rate[$which]=$(frames_per_s "$TRAINER" "$s")
            printf '%-4s round %d %8.1f s %8.0f frames/s\n' "$which" "$round" "$s" "${rate[$which]}"
        done
        ratios+=("$(echo "${rate[new]} / ${rate[old]}" | bc -l)")
    done
    machine
    echo "$ROOM $MODEL, $FRAMES frames, trainer $TRAINER; old: $COMPARE, new: $LEARNER"
    echo "$TRAINER frames/s new / old: $(summary %.2f "${ratios[@]}")"
    exit 0
fi

trainers=(serial pair multi gradients)
declare -A rates=()
ratio_multi_serial=() ratio_multi_pair=() ratio_gradients_serial=() ratio_gradients_pair=()
for round in $(seq 1 "$ROUNDS"); do
    declare -A rate=()
    # Rotate the order by one trainer each round.
    for k in 0 1 2 3; do
        trainer=${trainers[$(( (k + round - 1) % 4 ))]}
        s=$(run_trainer "$LEARNER" "$trainer" "$work/$trainer-$round")
        rate[$trainer]=$(frames_per_s "$trainer" "$s")
        rates[$trainer]="${rates[$trainer]:-} ${rate[$trainer]}"
        printf '%-10s round %d %8.1f s %8.0f frames/s%s\n' "$trainer" "$round" "$s" "${rate[$trainer]}" \
            "$([[ $trainer == pair ]] && echo ' summed')"
    done
    ratio_multi_serial+=("$(echo "${rate[multi]} / ${rate[serial]}" | bc -l)")
    ratio_multi_pair+=("$(echo "${rate[multi]} / ${rate[pair]}" | bc -l)")
    ratio_gradients_serial+=("$(echo "${rate[gradients]} / ${rate[serial]}" | bc -l)")
    ratio_gradients_pair+=("$(echo "${rate[gradients]} / ${rate[pair]}" | bc -l)")
done

machine
echo "$ROOM $MODEL, $FRAMES frames, batch $((2 * ENVS)) environments x T per update"
for trainer in "${trainers[@]}"; do
    # shellcheck disable=SC2086 # the rates are a space-separated list of numbers
    printf '%-10s frames/s%s: %s\n' "$trainer" "$([[ $trainer == pair ]] && echo ' summed')" \
        "$(summary %.0f ${rates[$trainer]})"
done
echo "(a) multi (trajectories) / serial:         $(summary %.2f "${ratio_multi_serial[@]}")"
echo "(b) multi (trajectories) / two serial:     $(summary %.2f "${ratio_multi_pair[@]}")"
echo "(a) actor gradients / serial:              $(summary %.2f "${ratio_gradients_serial[@]}") (target >= 1.9)"
echo "(b) actor gradients / two serial (summed): $(summary %.2f "${ratio_gradients_pair[@]}") (target >= 0.97)"
grep -h "^time:" "$work/serial-1.log" | sed 's/^/serial /' || true
grep -h "supervisor:   " "$work/multi-1.log" | sed 's/^supervisor:  /multi/' || true
grep -h "supervisor:   " "$work/gradients-1.log" | sed 's/^supervisor:  /gradients/' || true
