#!/usr/bin/env bash
# One remote actor over loopback (Zenoh), plain TCP and QUIC (TLS 1.3), against one local
# iceoryx2 actor, back to back on this machine:
#   local   learner train --actors 1                                   (shared memory)
#   tcp     learner train --actors 0 --listen tcp/127.0.0.1:PORT        (no local actor)
#           + actor --connect tcp/127.0.0.1:PORT --run-id ... --id 0    (the same actor, remote)
#   quic    the same with quic/127.0.0.1:PORT (UDP; certificates on both sides)
# Same room, model, envs and frames; wall time is end to end from the supervisor's
# start to its exit. Prints each leg's frames/s, the ratios (remote / local, QUIC /
# TCP), and each remote learner's summary line (messages decoded, weights broadcasts).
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
# A free port of the transport's protocol: TCP for tcp/, UDP for quic/.
free_port() { python3 -c 'import socket,sys; s=socket.socket(type=socket.SOCK_DGRAM if sys.argv[1] == "quic" else socket.SOCK_STREAM); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])' "$1"; }

now() { date +%s.%N; }
elapsed() { echo "$2 - $1" | bc; }

t0=$(now)
"$LEARNER" train --actors 1 "${common[@]}" --run-dir "$work/local" >"$work/local.log" 2>&1
local_s=$(elapsed "$t0" "$(now)")

# remote_leg TRANSPORT: trains through one remote actor over TRANSPORT (tcp or quic) and
# prints its wall time in seconds.
remote_leg() {
    local transport="$1" endpoint run_id supervisor t0
    endpoint="$transport/127.0.0.1:$(free_port "$transport")"
    t0=$(now)
    "$LEARNER" train --actors 0 --listen "$endpoint" "${common[@]}" --run-dir "$work/$transport" >"$work/$transport.log" 2>&1 &
    supervisor=$!
    for _ in $(seq 600); do
        [[ -f "$work/$transport/remote-credentials" && -f "$work/$transport/config.json" ]] && break
        sleep 0.1
    done
    run_id=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["runtime"]["run_id"])' "$work/$transport/config.json")
    "$ACTOR" --connect "$endpoint" --run-id "$run_id" --credentials "$work/$transport/remote-credentials" \
        --id 0 --run-dir "$work/$transport-actor" >"$work/$transport-actor.log" 2>&1 &
    actor_pid=$!
    wait "$supervisor"
    elapsed "$t0" "$(now)"
    kill -INT "$actor_pid" 2>/dev/null || true
    wait "$actor_pid" 2>/dev/null || true
    actor_pid=
}
tcp_s=$(remote_leg tcp)
quic_s=$(remote_leg quic)

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "$ROOM $MODEL, $FRAMES frames, 1 actor x $ENVS envs, end to end"
printf '%-44s %8.1f s %8.0f frames/s\n' "local actor (iceoryx2)" "$local_s" "$(echo "$FRAMES / $local_s" | bc -l)"
printf '%-44s %8.1f s %8.0f frames/s\n' "remote actor (Zenoh, tcp/, unencrypted)" "$tcp_s" "$(echo "$FRAMES / $tcp_s" | bc -l)"
printf '%-44s %8.1f s %8.0f frames/s\n' "remote actor (Zenoh, quic/, TLS 1.3)" "$quic_s" "$(echo "$FRAMES / $quic_s" | bc -l)"
printf 'remote / local frames/s: tcp %.2fx, quic %.2fx; quic / tcp: %.2fx\n' \
    "$(echo "$local_s / $tcp_s" | bc -l)" "$(echo "$local_s / $quic_s" | bc -l)" "$(echo "$tcp_s / $quic_s" | bc -l)"
for transport in tcp quic; do
    echo "$transport: $(grep -h "^remote: " "$work/$transport/logs/learner.log" | tail -1 || true)"
done
lag_of() { grep -h "| lag " "$1" | tail -1 | sed 's/.*| lag \([0-9./]*\).*/\1/' || true; }
echo "policy lag min/avg/max at the end: local $(lag_of "$work/local/logs/learner.log"), tcp $(lag_of "$work/tcp/logs/learner.log"), quic $(lag_of "$work/quic/logs/learner.log")"
