#!/usr/bin/env bash
# A learner under abuse on its listening port while it trains (issue #25, item 6).
#
# `learner train --actors 1 --listen TRANSPORT/127.0.0.1:PORT` with one remote actor
# connected over that endpoint (so both transports feed the learner), then three
# phases of the same run:
#   calm   --window seconds undisturbed;
#   burst  the abuse bench (shared/remote/benches/abuse.rs) for --burst-seconds (default
#          --window; 0: one round), in rounds: --connections connections of
#          random bytes (TCP on tcp/, UDP datagrams on quic/), then --oversized messages of --oversized-mb MB put with the
#          run's own credentials (larger than any trajectory of the run, so the
#          learner's session drops them as they arrive);
#   after  --window seconds undisturbed again.
# Prints each phase's frames/s (from metrics.csv), the burst's frames/s as a ratio of
# the calm one's, the learner process's resident memory (VmRSS: at the start, highest
# in each phase, and its VmHWM peak), what the burst tool did, and the learner's drop
# counters. The machine's cores are shared with the burst tool, whose CPU time is
# printed too.
#
# usage: scripts/bench_abuse.sh [--transport tcp|quic] [--window S] [--burst-seconds S]
#                               [--connections N] [--oversized M] [--oversized-mb MB]
#                               [--room R] [--model M]
set -euo pipefail
cd "$(dirname "$0")/.."

TRANSPORT=tcp
WINDOW=30
BURST_SECONDS=
CONNECTIONS=1000
OVERSIZED=20
OVERSIZED_MB=32
ROOM=kitchen
MODEL=gcn
while [[ $# -gt 0 ]]; do
    case "$1" in
        --transport) TRANSPORT="$2"; shift 2 ;;
        --window) WINDOW="$2"; shift 2 ;;
        --burst-seconds) BURST_SECONDS="$2"; shift 2 ;;
        --connections) CONNECTIONS="$2"; shift 2 ;;
        --oversized) OVERSIZED="$2"; shift 2 ;;
        --oversized-mb) OVERSIZED_MB="$2"; shift 2 ;;
        --room) ROOM="$2"; shift 2 ;;
        --model) MODEL="$2"; shift 2 ;;
        -h|--help) sed -n '2,21p' "$0"; exit 0 ;;
        *) echo "bench_abuse.sh: unknown option '$1'" >&2; exit 2 ;;
    esac
done
die() { echo "bench_abuse.sh: $*" >&2; exit 2; }
[[ "$TRANSPORT" == tcp || "$TRANSPORT" == quic ]] || die "--transport is tcp or quic, got '$TRANSPORT'"
BURST_SECONDS=${BURST_SECONDS:-$WINDOW}
for value in "$WINDOW" "$BURST_SECONDS" "$CONNECTIONS" "$OVERSIZED" "$OVERSIZED_MB"; do
    [[ "$value" =~ ^[0-9]+$ ]] || die "numbers must be whole, got '$value'"
done

LEARNER=${LEARNER:-target/release/learner}
ACTOR=${ACTOR:-target/release/actor}
if [[ "$LEARNER" == target/release/learner ]]; then
    cargo build --release -p learner -p actor >&2
fi
# The burst tool is a bench target: build it and find its executable.
ABUSE=$(cargo bench -p remote --bench abuse --no-run --message-format=json 2>/dev/null |
    python3 -c 'import json,sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "abuse" and m.get("executable"):
        print(m["executable"])')
[[ -x "$ABUSE" ]] || die "could not build the abuse bench (cargo bench -p remote --bench abuse --no-run)"

work=$(mktemp -d /tmp/priornav-bench-abuse-XXXXXX)
supervisor=
remote_actor=
sampler=
cleanup() {
    [[ -n "$sampler" ]] && kill "$sampler" 2>/dev/null || true
    [[ -n "$remote_actor" ]] && kill -KILL "$remote_actor" 2>/dev/null || true
    [[ -n "$supervisor" ]] && kill -KILL "$supervisor" 2>/dev/null || true
    pkill -KILL -f "$work/" 2>/dev/null || true
    rm -rf "$work"
}
trap cleanup EXIT
# A free port of the transport's protocol: TCP for tcp/, UDP for quic/.
free_port() { python3 -c 'import socket,sys; s=socket.socket(type=socket.SOCK_DGRAM if sys.argv[1] == "quic" else socket.SOCK_STREAM); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])' "$1"; }
endpoint="$TRANSPORT/127.0.0.1:$(free_port "$TRANSPORT")"
run="$work/run"

"$LEARNER" train --actors 1 --listen "$endpoint" --room "$ROOM" --model "$MODEL" \
    --frames 1000000000 --skip-eval --run-dir "$run" >"$work/train.log" 2>&1 &
supervisor=$!
for _ in $(seq 1200); do
    [[ -f "$run/remote-credentials" && -f "$run/config.json" ]] && break
    sleep 0.1
done
[[ -f "$run/remote-credentials" ]] || die "the learner never listened: $(tail -5 "$work/train.log")"
run_id=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["runtime"]["run_id"])' "$run/config.json")
"$ACTOR" --connect "$endpoint" --run-id "$run_id" --credentials "$run/remote-credentials" \
    --id 1 --run-dir "$work/remote-actor" >"$work/remote-actor.log" 2>&1 &
remote_actor=$!

# Wait until both actors' messages arrive: the remote summary counts decoded messages.
learner_pid=
for _ in $(seq 1200); do
    learner_pid=$(pgrep -f "learner serve --run-dir $run" | head -n 1 || true)
    if [[ -n "$learner_pid" && -f "$run/metrics.csv" ]] &&
        grep -q "+ 1 remote" "$run/logs/learner.log" 2>/dev/null; then
        break
    fi
    sleep 0.1
done
[[ -n "$learner_pid" ]] || die "no learner process"
grep -q "+ 1 remote" "$run/logs/learner.log" ||
    die "the remote actor never got in: $(tail -5 "$work/remote-actor.log")"

# Resident memory of the learner, sampled every 0.2 s: "epoch_s rss_kB".
(
    while kill -0 "$learner_pid" 2>/dev/null; do
        echo "$(date +%s.%N) $(awk '/^VmRSS/ {print $2}' "/proc/$learner_pid/status" 2>/dev/null)"
        sleep 0.2
    done
) >"$work/rss" &
sampler=$!

sleep 5 # past the start-up
t_calm=$(date +%s.%N)
sleep "$WINDOW"
t_burst=$(date +%s.%N)
TIMEFORMAT='burst tool: %R s wall, %U s user, %S s system'
{ time "$ABUSE" --endpoint "$endpoint" --credentials "$run/remote-credentials" \
    --connections "$CONNECTIONS" --oversized "$OVERSIZED" --oversized-mb "$OVERSIZED_MB" --seconds "$BURST_SECONDS" \
    >"$work/abuse.log" 2>&1; } 2>"$work/abuse.time" || echo "the burst tool failed: $(cat "$work/abuse.log")"
t_after=$(date +%s.%N)
sleep "$WINDOW"
t_end=$(date +%s.%N)
hwm=$(awk '/^VmHWM/ {print $2}' "/proc/$learner_pid/status" 2>/dev/null || echo 0)
learner_now=$(pgrep -f "learner serve --run-dir $run" | head -n 1 || true)

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "$ROOM $MODEL, 1 local actor + 1 remote actor over $endpoint"
python3 - "$run/metrics.csv" "$work/rss" "$t_calm" "$t_burst" "$t_after" "$t_end" "$hwm" <<'EOF'
import csv, sys, os
metrics, rss_file = sys.argv[1], sys.argv[2]
t_calm, t_burst, t_after, t_end = map(float, sys.argv[3:7])
hwm = int(sys.argv[7] or 0)
rows = list(csv.DictReader(open(metrics)))
start_epoch = os.path.getmtime(metrics) - float(rows[-1]["wall_s"])
def frames_at(t):
    # The last row written by time t (rows carry the run's wall time).
    best = rows[0]
    for row in rows:
        if start_epoch + float(row["wall_s"]) <= t:
            best = row
    return float(best["wall_s"]), int(best["frames"])
def rate(a, b):
    (wa, fa), (wb, fb) = frames_at(a), frames_at(b)
    return (fb - fa) / (wb - wa) if wb > wa else float("nan")
calm, burst, after = rate(t_calm, t_burst), rate(t_burst, t_after), rate(t_after, t_end)
print(f"frames/s: calm {calm:,.0f} ({t_burst - t_calm:.0f} s), burst {burst:,.0f} ({t_after - t_burst:.1f} s), after {after:,.0f} ({t_end - t_after:.0f} s)")
print(f"burst / calm frames/s: {burst / calm:.2f}x; after / calm: {after / calm:.2f}x")
samples = []
for line in open(rss_file):
    parts = line.split()
    if len(parts) == 2:
        samples.append((float(parts[0]), int(parts[1])))
def peak(a, b):
    inside = [kb for t, kb in samples if a <= t < b]
    return max(inside) / 1024 if inside else float("nan")
first = samples[0][1] / 1024 if samples else float("nan")
print(f"learner resident memory (MB): start {first:.0f}, highest calm {peak(t_calm, t_burst):.0f}, burst {peak(t_burst, t_after):.0f}, after {peak(t_after, t_end):.0f}; VmHWM {hwm / 1024:.0f}")
EOF
cat "$work/abuse.log" "$work/abuse.time"
if [[ "$learner_now" == "$learner_pid" ]]; then
    echo "learner: the same process trained throughout (pid $learner_pid)"
else
    echo "learner: RESTARTED during the bench (pid $learner_pid, now ${learner_now:-none})"
fi
echo "learner's last progress line: $(grep -h "| dropped " "$run/logs/learner.log" | tail -1)"
kill -INT "$supervisor" 2>/dev/null || true
wait "$supervisor" 2>/dev/null || true
supervisor=
echo "learner's remote summary: $(grep -h "^remote: " "$run/logs/learner.log" | tail -1)"
kill -INT "$remote_actor" 2>/dev/null || true
wait "$remote_actor" 2>/dev/null || true
remote_actor=
