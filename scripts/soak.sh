#!/usr/bin/env bash
# Soak test of the multi-process trainer under a kill storm (issue #14, item 2).
#
#   1. storm: `learner train --skip-eval` for --minutes, a SIGKILL every --kill-every
#      seconds (never before the frame counter has recovered from the previous kill)
#      of a random process among --targets: the learner (`learner serve`), an actor,
#      or the supervisor itself (then `learner train --resume` is started again, as a
#      user would); at the end SIGINT, which stops the run with a final checkpoint;
#   2. calm: the same number of frames, undisturbed, in the same script;
#   3. report: kills by kind, frames/s of both, seconds lost in all and per kill, the
#      recovery time of each kind of kill (learner or supervisor: wall time from the
#      kill until a new learner has resumed and the frame counter is back where it
#      was; actor: until its replacement runs), the final rolling SR/SPL of both, and what was
#      left: processes naming the runs, /dev/shm entries iceoryx2 created meanwhile.
#
# usage: scripts/soak.sh [--minutes M] [--kill-every S] [--targets learner,actor,supervisor]
#                        [--room R] [--model M] [--seed N]
set -euo pipefail
cd "$(dirname "$0")/.."

MINUTES=30
KILL_EVERY=15
TARGETS="learner,actor"
ROOM=kitchen
MODEL=gcn
SEED=1
while [[ $# -gt 0 ]]; do
    case "$1" in
        --minutes) MINUTES="$2"; shift 2 ;;
        --kill-every) KILL_EVERY="$2"; shift 2 ;;
        --targets) TARGETS="$2"; shift 2 ;;
        --room) ROOM="$2"; shift 2 ;;
        --model) MODEL="$2"; shift 2 ;;
        --seed) SEED="$2"; shift 2 ;;
        -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
        *) echo "soak.sh: unknown option '$1'" >&2; exit 2 ;;
    esac
done
die() { echo "soak.sh: $*" >&2; exit 2; }
[[ "$MINUTES" =~ ^[0-9]+([.][0-9]+)?$ ]] || die "--minutes must be a number, got '$MINUTES'"
[[ "$KILL_EVERY" =~ ^[0-9]+([.][0-9]+)?$ ]] || die "--kill-every must be a number of seconds, got '$KILL_EVERY'"
read -r -a TARGET_LIST <<<"$(tr ',' ' ' <<<"$TARGETS")"
[[ ${#TARGET_LIST[@]} -gt 0 ]] || die "--targets is empty"
for target in "${TARGET_LIST[@]}"; do
    case "$target" in learner|actor|supervisor) ;; *) die "unknown target '$target' (learner, actor, supervisor)" ;; esac
done

LEARNER=${LEARNER:-target/release/learner}
if [[ "$LEARNER" == target/release/learner ]]; then
    cargo build --release -p learner -p actor >&2
fi
work=$(mktemp -d /tmp/priornav-soak-XXXXXX)
storm="$work/storm"
calm="$work/calm"
supervisor=
cleanup() {
    [[ -n "$supervisor" ]] && kill -KILL "$supervisor" 2>/dev/null || true
    pkill -KILL -f "$work/" 2>/dev/null || true
    rm -rf "$work"
}
trap cleanup EXIT

now() { date +%s.%N; }
# The frame counter: the last row of the run's metrics.csv (0 before the first).
frames_of() { tail -n 1 "$1/metrics.csv" 2>/dev/null | cut -d, -f2 | grep -E '^[0-9]+$' || echo 0; }
# "SR x% SPL y%" from the last metrics row (rolling window of the last episodes).
rolling_of() {
    tail -n 1 "$1/metrics.csv" | awk -F, '{ printf "SR %.1f%% SPL %.1f%%", 100 * $6, 100 * $7 }'
}
# Learner starts that resumed from a checkpoint, over all of the run's learner lives.
resumes_of() { grep -c '^resumed from' "$1/logs/learner.log" 2>/dev/null || true; }
start_storm() {
    "$LEARNER" train "$@" >>"$work/storm-supervisor.log" 2>&1 &
    supervisor=$!
}

# iceoryx2's machine-wide management segment (`iox2_..._node..._global_mgmt`, 16 bytes)
# is created by the first iceoryx2 process on a machine and kept by design: not a run's.
iox2_entries() { ls /dev/shm 2>/dev/null | grep '^iox2' | grep -v 'global_mgmt$' | sort || true; }
shm_before=$(iox2_entries)
common=(--room "$ROOM" --model "$MODEL" --seed "$SEED" --skip-eval --log-every 0.5)

# --- 1. The storm. -----------------------------------------------------------------------
echo "storm: $ROOM $MODEL for $MINUTES min, a SIGKILL every $KILL_EVERY s of {$TARGETS}"
t0=$(now)
start_storm "${common[@]}" --frames 1000000000000 --run-dir "$storm"
end_at=$(echo "$t0 + 60 * $MINUTES" | bc)
declare -A kills=([learner]=0 [actor]=0 [supervisor]=0)
declare -A recovery_sum=([learner]=0 [actor]=0 [supervisor]=0)
declare -A recovery_max=([learner]=0 [actor]=0 [supervisor]=0)
next_kill=$(echo "$t0 + $KILL_EVERY" | bc)
while (( $(echo "$(now) < $end_at" | bc) )); do
    if (( $(echo "$(now) < $next_kill" | bc) )) || [[ $(frames_of "$storm") -eq 0 ]]; then
        sleep 0.2
        continue
    fi
    kind=${TARGET_LIST[RANDOM % ${#TARGET_LIST[@]}]}
    case "$kind" in
        learner) victim=$(pgrep -f "learner serve --run-dir $storm" | head -n 1 || true) ;;
        actor) victim=$(pgrep -f "actor --run-dir $storm" | shuf -n 1 || true) ;;
        supervisor) victim=$supervisor ;;
    esac
    if [[ -z "$victim" ]]; then sleep 0.2; continue; fi
    frames_at_kill=$(frames_of "$storm")
    resumes_at_kill=$(resumes_of "$storm")
    actor_id=
    [[ "$kind" == actor ]] && actor_id=$(tr '\0' ' ' <"/proc/$victim/cmdline" | sed -n 's/.*--id \([0-9]*\).*/\1/p')
    killed_at=$(now)
    kill -KILL "$victim" 2>/dev/null || continue
    kills[$kind]=$((kills[$kind] + 1))
    if [[ "$kind" == supervisor ]]; then
        wait "$supervisor" 2>/dev/null || true
        # Its children notice and stop (final checkpoint); then resume, as a user would.
        for _ in $(seq 1 600); do
            pgrep -f -- "--run-dir $storm" >/dev/null || break
            sleep 0.1
        done
        start_storm --resume "$storm" --skip-eval
    fi
    # Recovery (bounded at 5 min). Learner or supervisor: a new learner has resumed
    # and the frame counter is back where it was at the kill. Actor: its replacement
    # is running (the counter never goes back; the loss is the missing actor's share).
    recovered=
    while (( $(echo "$(now) - $killed_at < 300" | bc) )); do
        if [[ "$kind" == actor ]]; then
            replacement=$(pgrep -f "actor --run-dir $storm --id $actor_id\$" | grep -vx "$victim" | head -n 1 || true)
            back=$([[ -n "$replacement" ]] && echo yes || echo no)
        else
            back=$([[ $(resumes_of "$storm") -gt $resumes_at_kill && $(frames_of "$storm") -ge $frames_at_kill ]] && echo yes || echo no)
        fi
        if [[ "$back" == yes ]]; then
            recovered=$(echo "$(now) - $killed_at" | bc)
            break
        fi
        sleep 0.1
    done
    recovered=${recovered:-300}
    recovery_sum[$kind]=$(echo "${recovery_sum[$kind]} + $recovered" | bc)
    if (( $(echo "$recovered > ${recovery_max[$kind]}" | bc) )); then recovery_max[$kind]=$recovered; fi
    printf '  kill %-10s at %7.1f s: back after %5.1f s\n' "$kind" "$(echo "$killed_at - $t0" | bc)" "$recovered"
    next_kill=$(echo "$killed_at + $KILL_EVERY" | bc)
done
kill -INT "$supervisor" 2>/dev/null || true
wait "$supervisor" 2>/dev/null || true
supervisor=
storm_s=$(echo "$(now) - $t0" | bc)
storm_frames=$( (grep -h '^final: updates' "$storm/logs/learner.log" || true) | tail -n 1 | awk '{ print $5 }')
storm_frames=${storm_frames:-$(frames_of "$storm")}
storm_rolling=$(rolling_of "$storm")
sleep 2
left_storm=$( (pgrep -f "$storm" || true) | wc -l)

# --- 2. The same frames, undisturbed. ------------------------------------------------------
echo "calm: the same $storm_frames frames, undisturbed"
t0=$(now)
"$LEARNER" train "${common[@]}" --frames "$storm_frames" --run-dir "$calm" >"$work/calm.log" 2>&1
calm_s=$(echo "$(now) - $t0" | bc)
calm_rolling=$(rolling_of "$calm")
sleep 2
left_calm=$( (pgrep -f "$calm" || true) | wc -l)
shm_after=$(iox2_entries)
shm_new=$(comm -13 <(echo "$shm_before") <(echo "$shm_after") | grep -c . || true)

# --- 3. Report. -----------------------------------------------------------------------------
total_kills=$((kills[learner] + kills[actor] + kills[supervisor]))
lost_s=$(echo "$storm_s - $calm_s" | bc)
echo
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "kills: $total_kills (learner ${kills[learner]}, actor ${kills[actor]}, supervisor ${kills[supervisor]})"
printf 'storm: %d frames in %.1f s (%.0f frames/s), final %s\n' "$storm_frames" "$storm_s" "$(echo "$storm_frames / $storm_s" | bc -l)" "$storm_rolling"
printf 'calm:  %d frames in %.1f s (%.0f frames/s), final %s\n' "$storm_frames" "$calm_s" "$(echo "$storm_frames / $calm_s" | bc -l)" "$calm_rolling"
if [[ $total_kills -gt 0 ]]; then
    printf 'lost: %.1f s in all, %.2f s per kill\n' "$lost_s" "$(echo "$lost_s / $total_kills" | bc -l)"
fi
for kind in learner actor supervisor; do
    if [[ ${kills[$kind]} -gt 0 ]]; then
        printf 'back after a %s kill: mean %.2f s, max %.2f s (%d kills)\n' "$kind" \
            "$(echo "${recovery_sum[$kind]} / ${kills[$kind]}" | bc -l)" "${recovery_max[$kind]}" "${kills[$kind]}"
    fi
done
echo "left running: $left_storm (storm), $left_calm (calm); new /dev/shm iox2 entries: $shm_new"
