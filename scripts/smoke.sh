#!/usr/bin/env bash
# Smoke test of the multi-process runtime by hand, with the release binaries: builds
# them, writes a tiny run (A3C compact, kitchen, 2 environments, T = 5, a checkpoint
# every second, its own run id) into a temporary directory, starts `learner serve` and
# one `actor`, and checks that
#   - trajectories arrive and updates advance (metrics.csv: updates >= 20, frames > 0),
#   - the actor follows the weights (policy lag <= 8 versions),
#   - a checkpoint is written,
#   - SIGINT stops both with exit code 0 and a `final:` line,
#   - iceoryx2 no longer lists the run's services (their static configs in
#     /tmp/iceoryx2/services name the run id; they are removed last, after the
#     shared memory in /dev/shm).
# Exit code 0 on success, 1 with the processes' logs otherwise.
# Usage: scripts/smoke.sh   (KEEP=1 keeps the run directory)
set -euo pipefail

cd "$(dirname "$0")/.."
cargo build --release -p learner -p actor --bins
bin="${CARGO_TARGET_DIR:-target}/release"

root="$(mktemp -d "${TMPDIR:-/tmp}/priornav-smoke.XXXXXX")"
run="$root/run"
run_id="smoke-$$-$(date +%s)"
learner_pid=""
actor_pid=""

cleanup() {
    for pid in $actor_pid $learner_pid; do
        kill -KILL "$pid" 2>/dev/null || true
    done
    if [[ "${KEEP:-0}" == 1 ]]; then
        echo "run directory kept: $root"
    else
        rm -rf "$root"
    fi
}
trap cleanup EXIT

fail() {
    echo "smoke test FAILED: $*" >&2
    for log in "$root"/learner.log "$root"/actor.log; do
        echo "----- $log" >&2
        tail -n 30 "$log" >&2 || true
    done
    exit 1
}

# The value of column $2 in the last complete row of metrics.csv ("" if none yet).
last_metric() {
    [[ -f "$run/metrics.csv" ]] || return 0
    awk -F, -v col="$1" '
        NR == 1 { for (i = 1; i <= NF; i++) if ($i == col) c = i; n = NF; next }
        NF == n { value = $c }
        END { print value }' "$run/metrics.csv"
}

mkdir -p "$run"
cat > "$run/config.json" <<EOF
{
  "room": "Kitchen",
  "model": "a3c",
  "preset": "compact",
  "sizes": { "embed": 128, "gcn_hidden": 128, "joint_hidden": 128 },
  "frames": 1000000000,
  "envs": 2,
  "rollout": 5,
  "with_stop": false,
  "seed": 7,
  "world_seed": 20190506,
  "learning_rate": 0.0007,
  "return_mode": "v-trace",
  "graph": "mined",
  "run_dir": "$run",
  "log_every_s": 0.5,
  "learner_threads": 1,
  "runtime": {
    "run_id": "$run_id",
    "actors": 1,
    "messages_per_update": 1,
    "checkpoint_every_s": 1.0,
    "keep_checkpoints": 3,
    "max_actors": 4
  }
}
EOF

"$bin/learner" serve --run-dir "$run" > "$root/learner.log" 2>&1 &
learner_pid=$!
"$bin/actor" --run-dir "$run" --id 0 --max-idle-s 30 > "$root/actor.log" 2>&1 &
actor_pid=$!
echo "run $run_id: learner pid $learner_pid, actor pid $actor_pid"

# Streaming: wait up to 60 s for 20 updates and a checkpoint.
for _ in $(seq 600); do
    updates="$(last_metric updates)"
    if [[ -n "$updates" && "$updates" -ge 20 ]] && ls "$run"/checkpoints/checkpoint-*.ckpt > /dev/null 2>&1; then
        break
    fi
    kill -0 "$learner_pid" 2>/dev/null || fail "the learner exited early"
    kill -0 "$actor_pid" 2>/dev/null || fail "the actor exited early"
    sleep 0.1
done
updates="$(last_metric updates)"
frames="$(last_metric frames)"
lag="$(last_metric policy_lag_max)"
[[ -n "$updates" && "$updates" -ge 20 ]] || fail "fewer than 20 updates after 60 s"
[[ "$frames" -gt 0 ]] || fail "no frames"
ls "$run"/checkpoints/checkpoint-*.ckpt > /dev/null 2>&1 || fail "no checkpoint"
awk -v lag="$lag" 'BEGIN { exit !(lag <= 8) }' || fail "policy lag $lag: the actor does not follow the weights"
echo "streaming: updates $updates, frames $frames, policy lag max $lag"

# SIGINT: actor first, then the learner (final checkpoint); both exit 0.
kill -INT "$actor_pid"
actor_status=0
wait "$actor_pid" || actor_status=$?
actor_pid=""
[[ "$actor_status" -eq 0 ]] || fail "the actor exited with $actor_status after SIGINT"
kill -INT "$learner_pid"
learner_status=0
wait "$learner_pid" || learner_status=$?
learner_pid=""
[[ "$learner_status" -eq 0 ]] || fail "the learner exited with $learner_status after SIGINT"
final="$(grep '^final: updates' "$root/learner.log")" || fail "no final line"
echo "$final"

# Nothing of the run left: iceoryx2 removes a service's static config last.
if grep -l "priornav/$run_id/" /tmp/iceoryx2/services/*.service 2> /dev/null; then
    fail "iceoryx2 services of the run are left behind"
fi
echo "smoke test passed"
