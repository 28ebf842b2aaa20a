#!/usr/bin/env bash
# One remote actor over loopback TCP (Zenoh) against one local iceoryx2 actor, back to
# back on this machine (issue #15, item 5):
#   local   learner train --actors 1                                   (shared memory)
#   remote  learner train --actors 0 --listen tcp/127.0.0.1:PORT        (no local actor)
#           + actor --connect tcp/127.0.0.1:PORT --run-id ... --id 0    (the same actor, remote)
# Same room, model, envs and frames; wall time is end to end from the supervisor's
# start to its exit. Prints both frames/s and the ratio, and the remote learner's
# summary line (messages decoded, weights broadcasts).
#
# usage: scripts/bench_remote.sh [--frames N] [--room R] [--model M] [--envs E]
set -euo pipefail
cd "$(dirname "$0")/.."

FRAMES=300000
ROOM=kitchen
MODEL=gcn
ENVS=16
while [[ $# -gt 0 ]]; do
    case "$1" in
        --frames) FRAMES="$2"; shift 2 ;;
        --room) ROOM="$2"; shift 2 ;;
        --model) MODEL="$2"; shift 2 ;;
        --envs) ENVS="$2"; shift 2 ;;
        -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
        *) echo "bench_remote.sh: unknown option '$1'" >&2; exit 2 ;;
    esac
done
[[ "$FRAMES" =~ ^[1-9][0-9]*$ ]] || { echo "--frames must be a positive integer" >&2; exit 2; }
[[ "$ENVS" =~ ^[1-9][0-9]*$ ]] || { echo "--envs must be a positive integer" >&2; exit 2; }

LEARNER=${LEARNER:-target/release/learner}
ACTOR=${ACTOR:-target/release/actor}
if [[ "$LEARNER" == target/release/learner ]]; then
    cargo build --release -p learner -p actor >&2
fi
work=$(mktemp -d /tmp/priornav-bench-remote-XXXXXX)
actor_pid=
cleanup() {
    [[ -n "$actor_pid" ]] && kill -KILL "$actor_pid" 2>/dev/null || true
    pkill -KILL -f "$work/" 2>/dev/null || true
    rm -rf "$work"
}
trap cleanup EXIT
common=(--room "$ROOM" --model "$MODEL" --frames "$FRAMES" --envs "$ENVS" --skip-eval)
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
endpoint="tcp/127.0.0.1:$port"

now() { date +%s.%N; }
elapsed() { echo "$2 - $1" | bc; }

t0=$(now)
"$LEARNER" train --actors 1 "${common[@]}" --run-dir "$work/local" >"$work/local.log" 2>&1
local_s=$(elapsed "$t0" "$(now)")

t0=$(now)
"$LEARNER" train --actors 0 --listen "$endpoint" "${common[@]}" --run-dir "$work/remote" >"$work/remote.log" 2>&1 &
supervisor=$!
for _ in $(seq 600); do
    [[ -f "$work/remote/remote-credentials" && -f "$work/remote/config.json" ]] && break
    sleep 0.1
done
run_id=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["runtime"]["run_id"])' "$work/remote/config.json")
"$ACTOR" --connect "$endpoint" --run-id "$run_id" --credentials "$work/remote/remote-credentials" \
    --id 0 --run-dir "$work/remote-actor" >"$work/remote-actor.log" 2>&1 &
actor_pid=$!
wait "$supervisor"
remote_s=$(elapsed "$t0" "$(now)")
kill -INT "$actor_pid" 2>/dev/null || true
wait "$actor_pid" 2>/dev/null || true
actor_pid=

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "$ROOM $MODEL, $FRAMES frames, 1 actor x $ENVS envs, end to end"
printf '%-44s %8.1f s %8.0f frames/s\n' "local actor (iceoryx2)" "$local_s" "$(echo "$FRAMES / $local_s" | bc -l)"
printf '%-44s %8.1f s %8.0f frames/s\n' "remote actor (Zenoh, $endpoint)" "$remote_s" "$(echo "$FRAMES / $remote_s" | bc -l)"
printf 'remote / local frames/s: %.2fx\n' "$(echo "$local_s / $remote_s" | bc -l)"
grep -h "^remote: " "$work/remote/logs/learner.log" | tail -1 || true
lag_of() { grep -h "| lag " "$1" | tail -1 | sed 's/.*| lag \([0-9./]*\).*/\1/' || true; }
echo "policy lag min/avg/max at the end: local $(lag_of "$work/local/logs/learner.log"), remote $(lag_of "$work/remote/logs/learner.log")"

