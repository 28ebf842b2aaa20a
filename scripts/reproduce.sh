#!/usr/bin/env bash
# scripts/reproduce.sh: the paper's evaluation protocol on this system, resumable.
#
# Trains every run of the protocol with the serial trainer (`learner train --serial`,
# `--jobs` runs at a time), evaluates each with model selection on the validation
# scenes (`learner eval`), evaluates the random baselines, draws the learning curves
# and episode pictures, and regenerates RESULTS.md (`learner results`).
#
# Resumable: a run whose eval.json exists is skipped; a run with a checkpoint resumes
# from it (`--resume`); so the protocol can be done over several sittings, and Ctrl-C
# (or SIGTERM) stops every run at a checkpoint.
#
# Several instances may share one results directory (e.g. one per core, or one per
# sitting on a shared machine): each run is taken by one instance at a time through
# an exclusive lock (flock(1)) on runs/.NAME.lock, held from its training to its
# evaluation; another instance reports it "[busy]" and goes on with the next run. A
# run directory locked by any other priornav process (`learner train` by hand) is
# "[busy]" too (the learner's exit status 75).
#
# The budget: --frames defaults to 1,000,000 frames per run, NOT the protocol's
# 8,000,000 (RESULTS.md's runs); the script says so when it starts.
#
# --from-weights trains nothing: it re-evaluates the shipped weights files
# (DIR/weights/NAME.safetensors, `learner export-weights`; docs/WEIGHTS.md) of the
# results directory (default results/anchor-spread, the positive control), each with
# its run's committed config.json on the same episodes, checks the records against
# the committed eval.json (`learner eval --expect-records`), writes eval.json and
# eval.md again, and regenerates the directory's RESULTS.md with `learner results`.
#
# The runs (defaults: the full protocol of issue #5):
#   without stop: ROOMS x METHODS x SEEDS                      (--no-stop-rooms)
#   with stop:    STOP_ROOMS x METHODS x SEEDS                 (--stop-rooms)
#   ablations:    kitchen, no stop, GCN: drop 20/40/60/80% of the nodes or of the
#                 edges, fully connected graph (seed 1), random graph (seeds 1-3);
#                 --ablation-* choose another model, room, Stop, graphs and seeds
#
# The trainer (`--trainer auto`, the default) is the one that finishes the protocol
# soonest on this machine, from docs/PERFORMANCE.md's measurements on 2 cores: while
# at least as many runs remain as the machine has cores, serial runs, one per core
# (two serial GCN runs side by side train as many frames/s as the fastest
# multi-process trainer, 0.85-1.00x, and do not change how a run learns); with fewer
# runs than cores, one run at a time whose actors take the gradients
# (`learner train --actor-gradients` on all cores: 1.56-1.93x one serial run at 1M
# frames; the trajectory trainer, `--trainer multi`, 1.10-1.26x). The choice is
# printed and kept in machine.txt.
set -euo pipefail

usage() {
    cat <<'EOF'
usage: scripts/reproduce.sh [options]

  --no-stop-rooms LIST   rooms trained without Stop (default kitchen,living_room,bedroom,bathroom; "" for none)
  --stop-rooms LIST      rooms trained with Stop (default kitchen,bathroom; "" for none)
  --methods LIST         models by their slugs, any of `learner train --help`'s --model
                         values (a3c,a3c-blind,a3c-scores,gcn,tc-gcn,tc-gcn-self; default
                         a3c,a3c-scores,gcn), and MODEL-identity (tc-gcn-identity,
                         tc-gcn-self-identity: the model on --graph identity, its no-prior control)
  --world v1|v2|anchor|anchor-spread|anchor-spread-bathroom
                         world definition of every run and baseline (default v2; docs/WORLD.md)
  --world-file FILE      a world definition as JSON instead of --world's preset (docs/WORLD.md)
  --seeds LIST           training seeds (default 1,2,3)
  --frames N             frame budget of every run (default 1000000, a quick run; the
                         protocol's, RESULTS.md's, is 8000000)
  --stop-curriculum N    start-distance curriculum of the with-Stop runs, in frames
                         (`learner train --start-curriculum-frames`; default 3/8 of
                         --frames, as world v2's calibration used: 3M of 8M; 0: off)
  --ablations yes|no     the graph ablations (default yes): the paper's Table 3 unless
                         the --ablation-* options below say otherwise
  --ablation-model SLUG  the model of the ablations (default gcn)
  --ablation-room ROOM   their room (default kitchen)
  --ablation-stop yes|no trained with Stop, like --stop-rooms' runs (default no)
  --ablation-graphs LIST their graphs (default drop-nodes:0.2,0.4,0.6,0.8 as
                         drop-nodes:F entries, the same for drop-edges, full, random;
                         random trains on random:SEED, SEED the run's seed)
  --ablation-seeds LIST  the seeds of every ablation graph (default: 1, and 1,2,3
                         for random, the paper's)
  --jobs N               runs trained at once (default: chosen with the trainer)
  --trainer auto|serial|multi|gradients
                         the serial trainer, the multi-process `learner train` with
                         trajectories, the same with the actors' gradients
                         (`--actor-gradients`), or (default) the one that finishes
                         soonest here (see above)
  --results DIR          where runs, reports and figures go (default results)
  --results-md FILE      the Markdown file regenerated at the end (default RESULTS.md with
                         the default --results, else DIR/RESULTS.md)
  --episodes N           evaluation episodes per scene per setting (default 250, the paper's)
  --picture-tries N      action seeds tried per room for a success and a failure picture (default 40)
  --report-only          skip training and evaluation; redraw figures and RESULTS.md
  --from-weights         train nothing: re-evaluate the shipped weights files of --results
                         (default results/anchor-spread), DIR/weights/NAME.safetensors, each
                         with DIR/runs/NAME's config.json, check that each reproduces its
                         committed eval.json record for record, rewrite it, and regenerate
                         RESULTS.md (--jobs evaluations at a time, default one per core)
  --plan                 print the runs (name, train flags; "done" for an evaluated one)
                         and exit without training
  -h, --help             this text

Environment: LEARNER=path uses that learner binary instead of building one.
EOF
}

NO_STOP_ROOMS="kitchen,living_room,bedroom,bathroom"
# RESULTS.md's runs trained 8M frames; the default is a quicker 1M (said loudly below).
PROTOCOL_FRAMES=8000000
FRAMES_GIVEN=no
STOP_ROOMS="kitchen,bathroom"
METHODS="a3c,a3c-scores,gcn"
WORLD=v2
WORLD_FILE=
SEEDS="1,2,3"
FRAMES=1000000
STOP_CURRICULUM=
ABLATIONS=yes
ABLATION_MODEL=gcn
ABLATION_ROOM=kitchen
ABLATION_STOP=no
ABLATION_GRAPHS="drop-nodes:0.2,drop-nodes:0.4,drop-nodes:0.6,drop-nodes:0.8,drop-edges:0.2,drop-edges:0.4,drop-edges:0.6,drop-edges:0.8,full,random"
ABLATION_SEEDS=
JOBS=
TRAINER=auto
RESULTS=results
RESULTS_MD=
EPISODES=250
PICTURE_TRIES=40
REPORT_ONLY=no
PLAN_ONLY=no
FROM_WEIGHTS=no
RESULTS_GIVEN=no

while [[ $# -gt 0 ]]; do
    case "$1" in
        --no-stop-rooms) NO_STOP_ROOMS="$2"; shift 2 ;;
        --stop-rooms) STOP_ROOMS="$2"; shift 2 ;;
        --methods) METHODS="$2"; shift 2 ;;
        --world) WORLD="$2"; shift 2 ;;
        --world-file) WORLD_FILE="$2"; shift 2 ;;
        --seeds) SEEDS="$2"; shift 2 ;;
        --frames) FRAMES="$2"; FRAMES_GIVEN=yes; shift 2 ;;
        --stop-curriculum) STOP_CURRICULUM="$2"; shift 2 ;;
        --ablations) ABLATIONS="$2"; shift 2 ;;
        --ablation-model) ABLATION_MODEL="$2"; shift 2 ;;
        --ablation-room) ABLATION_ROOM="$2"; shift 2 ;;
        --ablation-stop) ABLATION_STOP="$2"; shift 2 ;;
        --ablation-graphs) ABLATION_GRAPHS="$2"; shift 2 ;;
        --ablation-seeds) ABLATION_SEEDS="$2"; shift 2 ;;
        --jobs) JOBS="$2"; shift 2 ;;
        --trainer) TRAINER="$2"; shift 2 ;;
        --results) RESULTS="$2"; RESULTS_GIVEN=yes; shift 2 ;;
        --results-md) RESULTS_MD="$2"; shift 2 ;;
        --episodes) EPISODES="$2"; shift 2 ;;
        --picture-tries) PICTURE_TRIES="$2"; shift 2 ;;
        --report-only) REPORT_ONLY=yes; shift ;;
        --plan) PLAN_ONLY=yes; shift ;;
        --from-weights) FROM_WEIGHTS=yes; shift ;;
        -h|--help) usage; exit 0 ;;
        *) echo "reproduce.sh: unknown option '$1'" >&2; usage >&2; exit 2 ;;
    esac
done

die() { echo "reproduce.sh: $*" >&2; exit 2; }
# The shipped weights are the positive control's (docs/WEIGHTS.md).
if [[ "$FROM_WEIGHTS" == yes && "$RESULTS_GIVEN" == no ]]; then RESULTS=results/anchor-spread; fi
# `learner`'s exit status when another process holds the run directory (EX_TEMPFAIL).
LEARNER_BUSY=75
# The repository's RESULTS.md belongs to the default results directory; any other
# results directory gets its own, so a side experiment never overwrites it.
if [[ -z "$RESULTS_MD" ]]; then
    if [[ "$RESULTS" == results ]]; then RESULTS_MD=RESULTS.md; else RESULTS_MD="$RESULTS/RESULTS.md"; fi
fi
[[ "$FRAMES" =~ ^[1-9][0-9]*$ ]] || die "--frames must be a positive integer, got '$FRAMES'"
[[ -n "$STOP_CURRICULUM" ]] || STOP_CURRICULUM=$((FRAMES * 3 / 8))
[[ "$STOP_CURRICULUM" =~ ^[0-9]+$ ]] || die "--stop-curriculum must be a number of frames, got '$STOP_CURRICULUM'"
[[ -z "$JOBS" || "$JOBS" =~ ^[1-9][0-9]*$ ]] || die "--jobs must be a positive integer, got '$JOBS'"
[[ "$EPISODES" =~ ^[1-9][0-9]*$ ]] || die "--episodes must be a positive integer, got '$EPISODES'"
[[ "$PICTURE_TRIES" =~ ^[1-9][0-9]*$ ]] || die "--picture-tries must be a positive integer, got '$PICTURE_TRIES'"
[[ "$ABLATIONS" == yes || "$ABLATIONS" == no ]] || die "--ablations must be yes or no"
[[ "$ABLATION_STOP" == yes || "$ABLATION_STOP" == no ]] || die "--ablation-stop must be yes or no"
for graph in ${ABLATION_GRAPHS//,/ }; do
    [[ "$graph" =~ ^(drop-nodes|drop-edges):(0(\.[0-9]+)?|1(\.0+)?)$ || "$graph" == full || "$graph" == random ]] ||
        die "--ablation-graphs: '$graph' is not drop-nodes:F, drop-edges:F (F in [0, 1]), full or random"
done
case "$TRAINER" in
    auto | serial | multi | gradients) ;;
    *) die "--trainer must be auto, serial, multi or gradients" ;;
esac
case "$WORLD" in
    v1|v2|anchor|anchor-spread|anchor-spread-bathroom) ;;
    *) die "--world must be v1, v2, anchor, anchor-spread or anchor-spread-bathroom" ;;
esac
if [[ -n "$WORLD_FILE" ]]; then
    [[ -f "$WORLD_FILE" ]] || die "--world-file: no such file '$WORLD_FILE'"
    WORLD_ARGS=(--world-file "$WORLD_FILE")
else
    WORLD_ARGS=(--world "$WORLD")
fi
split() { tr ',' ' ' <<<"$1"; }
for room in $(split "$NO_STOP_ROOMS") $(split "$STOP_ROOMS") "$ABLATION_ROOM"; do
    case "$room" in kitchen|living_room|bedroom|bathroom) ;; *) die "unknown room '$room'" ;; esac
done
for seed in $(split "$SEEDS") $(split "$ABLATION_SEEDS"); do
    [[ "$seed" =~ ^[0-9]+$ ]] || die "seeds must be integers, got '$seed'"
done

cd "$(dirname "$0")/.."
if [[ -z "${LEARNER:-}" ]]; then
    cargo build --release -p learner
    LEARNER=target/release/learner
fi
# --- --from-weights: the shipped weights instead of training. ------------------------
# One file: evaluate it with its run's config, check the records, rewrite eval.json.
# Exit status 0: the committed records reproduced; 3: they did not; 1: it failed.
eval_weights() {
    local file="$1" dir="$2" log="$3" name status=0 started=$SECONDS
    name=$(basename "$dir")
    "$LEARNER" eval --weights "$file" --run-dir "$dir" --episodes "$EPISODES" \
        --expect-records "$dir/eval.json" >"$log" 2>&1 || status=$?
    if [[ $status -eq 0 ]]; then
        echo "[same]    $name ($((SECONDS - started)) s) $(grep -m1 'unseen-novel' "$log" | tr -s ' ')"
    elif grep -q 'does not reproduce' "$log"; then
        echo "[DIFFERS] $name: $(tail -n 1 "$log" | cut -c1-300)" >&2
        return 3
    else
        echo "[FAILED]  $name: $(tail -n 1 "$log"), see $log" >&2
        return 1
    fi
}

from_weights() {
    local weights_dir="$RESULTS/weights" runs="$RESULTS/runs" logs="target/from-weights"
    local files file name status same=0 differ=0 failed=0 started=$SECONDS
    shopt -s nullglob
    files=("$weights_dir"/*.safetensors)
    shopt -u nullglob
    [[ ${#files[@]} -gt 0 ]] ||
        die "--from-weights: no weights files in $weights_dir (*.safetensors); docs/WEIGHTS.md says which are shipped"
    for file in "${files[@]}"; do
        name=$(basename "$file" .safetensors)
        [[ -f "$runs/$name/config.json" && -f "$runs/$name/eval.json" ]] ||
            die "--from-weights: $file has no run directory $runs/$name with config.json and eval.json"
    done
    if [[ "$PLAN_ONLY" == yes ]]; then
        for file in "${files[@]}"; do
            printf 'weights\t%s\t%s\n' "$file" "$runs/$(basename "$file" .safetensors)"
        done
        return 0
    fi
    [[ -n "$JOBS" ]] || JOBS=$(nproc)
    mkdir -p "$logs"
    echo "[weights] ${#files[@]} file(s) in $weights_dir, $JOBS evaluation(s) at a time, $EPISODES episodes per scene"
    for file in "${files[@]}"; do
        while [[ $(jobs -rp | wc -l) -ge $JOBS ]]; do
            status=0; wait -n || status=$?
            case $status in 0) same=$((same + 1)) ;; 3) differ=$((differ + 1)) ;; *) failed=$((failed + 1)) ;; esac
        done
        name=$(basename "$file" .safetensors)
        eval_weights "$file" "$runs/$name" "$logs/$name.log" &
    done
    while [[ $(jobs -rp | wc -l) -gt 0 ]]; do
        status=0; wait -n || status=$?
        case $status in 0) same=$((same + 1)) ;; 3) differ=$((differ + 1)) ;; *) failed=$((failed + 1)) ;; esac
    done
    local appendix=()
    if [[ "$RESULTS" == results ]]; then
        for dir in results/anchor-spread results/anchor-spread-bathroom results/anchor results/v1; do
            if [[ -d "$dir/runs" ]]; then appendix+=(--appendix "$dir"); fi
        done
    fi
    "$LEARNER" results --results "$RESULTS" "${appendix[@]}" --out "$RESULTS_MD"
    echo "[weights] $same of ${#files[@]} reproduced their committed records exactly, $differ differ, $failed failed ($((SECONDS - started)) s); $RESULTS_MD regenerated"
    [[ $differ -eq 0 && $failed -eq 0 ]]
}

if [[ "$FROM_WEIGHTS" == yes ]]; then
    status=0
    from_weights || status=$?
    exit $status
fi

# Methods are the model registry's slugs; the learner knows them (model-info refuses
# any other name with the list of valid ones).
for method in $(split "$METHODS") $([[ "$ABLATIONS" == yes ]] && echo "$ABLATION_MODEL"); do
    "$LEARNER" model-info --model "${method%-identity}" >/dev/null || die "unknown method '$method'"
done
# The train flags of a method: its model, and for <model>-identity (tc-gcn-identity,
# tc-gcn-self-identity) that model on the identity graph.
method_flags() {
    case "$1" in
        *-identity) echo "--model ${1%-identity} --graph identity" ;;
        *) echo "--model $1" ;;
    esac
}
[[ "$PLAN_ONLY" == yes ]] || mkdir -p "$RESULTS/runs" "$RESULTS/reports" "$RESULTS/figures"
RUNS="$RESULTS/runs"

# --- The plan: one line per run, "name<TAB>train flags". -----------------------------
plan() {
    local room method seed
    for room in $(split "$NO_STOP_ROOMS"); do
        for seed in $(split "$SEEDS"); do
            for method in $(split "$METHODS"); do
                printf '%s\t%s\n' "$room-$method-s$seed" "--room $room $(method_flags "$method") --seed $seed"
            done
        done
    done
    for room in $(split "$STOP_ROOMS"); do
        for seed in $(split "$SEEDS"); do
            for method in $(split "$METHODS"); do
                printf '%s\t%s\n' "$room-$method-stop-s$seed" "--room $room $(method_flags "$method") --seed $seed --stop --start-curriculum-frames $STOP_CURRICULUM"
            done
        done
    done
    if [[ "$ABLATIONS" == yes ]]; then
        # Names as the other runs': ROOM-MODEL-GRAPH[-stop]-sSEED (kitchen-gcn-drop-nodes-0.2-s1).
        local variant seeds graph stop_name="" stop_flags=""
        if [[ "$ABLATION_STOP" == yes ]]; then
            stop_name="-stop"
            stop_flags=" --stop --start-curriculum-frames $STOP_CURRICULUM"
        fi
        for variant in $(split "$ABLATION_GRAPHS"); do
            seeds="$ABLATION_SEEDS"
            [[ -z "$seeds" && "$variant" == random ]] && seeds="1,2,3"
            [[ -z "$seeds" ]] && seeds=1
            for seed in $(split "$seeds"); do
                graph="$variant"
                [[ "$variant" == random ]] && graph="random:$seed"
                printf '%s\t%s\n' "$ABLATION_ROOM-$ABLATION_MODEL-${variant/:/-}$stop_name-s$seed" \
                    "--room $ABLATION_ROOM --model $ABLATION_MODEL --seed $seed --graph $graph$stop_flags"
            done
        done
    fi
}

if [[ "$PLAN_ONLY" == yes ]]; then
    while IFS=$'\t' read -r name flags; do
        state=todo
        [[ -f "$RUNS/$name/eval.json" ]] && state=done
        printf '%s\t%s\t%s\n' "$state" "$name" "$flags"
    done < <(plan)
    exit 0
fi

# --- One run: train (or resume), then evaluate with model selection. ------------------
# Runs in a subshell of its own (`run_one ... &`): the run's lock is held until it ends.
run_one() {
    local name="$1" flags="$2" dir="$RUNS/$1" lock_fd
    exec {lock_fd}>"$RUNS/.$name.lock"
    if ! flock -n "$lock_fd"; then
        echo "[busy]   $name (another reproduce.sh is on it)"
        return 0
    fi
    # Checked under the lock: another instance may have finished it meanwhile.
    if [[ -f "$dir/eval.json" ]]; then
        echo "[skip]   $name (evaluated)"
        return 0
    fi
    local resume=()
    if [[ -f "$dir/config.json" ]]; then
        if compgen -G "$dir/checkpoints/*.ckpt" >/dev/null; then
            resume=(--resume "$dir")
        else
            rm -rf "$dir" # interrupted before its first checkpoint: start again
        fi
    fi
    mkdir -p "$dir"
    local started=$SECONDS
    if [[ ${#resume[@]} -gt 0 ]]; then
        echo "[resume] $name"
    else
        echo "[train]  $name"
    fi
    local train=(train) trainer="$TRAINER"
    # A resumed run keeps the trainer it started with: a serial run has no run id, and
    # `learner train --resume` reads everything else (`actor_gradients` too) from the
    # run's own config.
    if [[ ${#resume[@]} -gt 0 ]]; then
        if grep -q '"run_id": ""' "$dir/config.json"; then trainer=serial; else trainer=multi; fi
    fi
    case "$trainer" in
        serial) train+=(--serial) ;;
        multi) train+=(--skip-eval) ;;
        gradients) train+=(--skip-eval --actor-gradients) ;;
    esac
    if [[ ${#resume[@]} -gt 0 ]]; then
        train+=("${resume[@]}")
    else
        # shellcheck disable=SC2206 # flags are words by construction
        train+=($flags "${WORLD_ARGS[@]}" --frames "$FRAMES" --run-dir "$dir" --log-every 1)
    fi
    local status=0
    "$LEARNER" "${train[@]}" >>"$dir/train.log" 2>&1 || status=$?
    if [[ $status -eq $LEARNER_BUSY ]]; then
        echo "[busy]   $name ($(tail -n 1 "$dir/train.log"))"
        return 0
    elif [[ $status -ne 0 ]]; then
        echo "[FAILED] $name: training, see $dir/train.log" >&2
        return 1
    fi
    "$LEARNER" eval --run-dir "$dir" --episodes "$EPISODES" >"$dir/eval.log" 2>&1 || status=$?
    if [[ $status -eq $LEARNER_BUSY ]]; then
        echo "[busy]   $name ($(tail -n 1 "$dir/eval.log"))"
        return 0
    elif [[ $status -ne 0 ]]; then
        echo "[FAILED] $name: evaluation, see $dir/eval.log" >&2
        return 1
    fi
    echo "[done]   $name ($((SECONDS - started)) s) $(grep -m1 'unseen-novel' "$dir/eval.log" | tr -s ' ')"
}

random_baseline() {
    local room="$1" stop="$2" out
    out="$RESULTS/reports/random-$room${stop:+-stop}.json"
    if [[ -f "$out" ]]; then return 0; fi
    "$LEARNER" eval-random --room "$room" ${stop:+--stop} "${WORLD_ARGS[@]}" --episodes "$EPISODES" --out "$out" >/dev/null
    echo "[random] $room${stop:+ with stop}"
}

# The anchor worlds' calibration oracles (docs/WORLD.md), beside the random baseline.
oracle_baselines() {
    local room="$1" stop="$2" kind out
    [[ "$WORLD" == anchor* && -z "$WORLD_FILE" ]] || return 0
    for kind in anchor random-neighbour random-category; do
        out="$RESULTS/reports/oracle-$kind-$room${stop:+-stop}.json"
        [[ -f "$out" ]] && continue
        "$LEARNER" eval-oracle --oracle "$kind" --room "$room" ${stop:+--stop} "${WORLD_ARGS[@]}" --episodes "$EPISODES" --out "$out" >/dev/null
        echo "[oracle] $kind, $room${stop:+ with stop}"
    done
}

# --- The trainer: the one that finishes the pending runs soonest here. -----------------
choose_trainer() {
    local cores pending=0 name flags reason
    cores=$(nproc)
    while IFS=$'\t' read -r name flags; do
        [[ -f "$RUNS/$name/eval.json" ]] || pending=$((pending + 1))
    done < <(plan)
    if [[ "$TRAINER" == auto ]]; then
        if [[ $pending -eq 0 ]]; then
            TRAINER=serial
            reason="nothing left to train"
        elif [[ $cores -lt 2 || $pending -ge $cores ]]; then
            TRAINER=serial
            reason="$pending run(s) to train on $cores core(s): one serial run per core trains the most frames/s in total"
        else
            TRAINER=gradients
            reason="$pending run(s) to train on $cores cores: fewer runs than cores, so each run gets the multi-process trainer with the actors' gradients on all of them"
        fi
    else
        reason="as asked"
    fi
    if [[ -z "$JOBS" ]]; then
        if [[ "$TRAINER" == serial ]]; then
            JOBS=$cores
            [[ $pending -ge 1 && $pending -lt $JOBS ]] && JOBS=$pending
        else
            JOBS=1
        fi
    fi
    echo "[trainer] $TRAINER, $JOBS run(s) at a time ($reason)"
}

if [[ "$REPORT_ONLY" == no ]]; then
    if [[ "$FRAMES_GIVEN" == no && "$FRAMES" -ne "$PROTOCOL_FRAMES" ]]; then
        {
            echo "reproduce.sh: NOTE: every run trains $FRAMES frames, not the protocol's $PROTOCOL_FRAMES"
            echo "reproduce.sh: NOTE: (RESULTS.md's runs); pass --frames $PROTOCOL_FRAMES to reproduce them"
        } >&2
    fi
    choose_trainer
    # Machine description for RESULTS.md (rewritten each sitting; the last one wins).
    # The builds (commit, dirty flag, rustc) are not here: every run records its own
    # in config.json and eval.json, and `learner results` lists them.
    {
        echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//')"
        echo "cores: $(nproc)"
        echo "memory: $(awk '/MemTotal/ {printf "%.0f GiB", $2 / 1048576}' /proc/meminfo)"
        echo "os: $(uname -srm)"
        echo "trainer: $TRAINER, $JOBS run(s) at a time"
        echo "frames: $FRAMES per run$([[ "$FRAMES" -ne "$PROTOCOL_FRAMES" ]] && echo " (not the protocol's $PROTOCOL_FRAMES)")"
        echo "world: ${WORLD_FILE:-$WORLD}"
    } >"$RESULTS/machine.txt"

    trap 'trap "" INT TERM; echo "reproduce.sh: stopping runs at a checkpoint" >&2; kill -TERM 0; wait; exit 130' INT TERM

    for room in $(split "$NO_STOP_ROOMS"); do random_baseline "$room" ""; done
    for room in $(split "$STOP_ROOMS"); do random_baseline "$room" yes; done
    for room in $(split "$NO_STOP_ROOMS"); do oracle_baselines "$room" ""; done
    for room in $(split "$STOP_ROOMS"); do oracle_baselines "$room" yes; done

    failures=0
    while IFS=$'\t' read -r name flags; do
        while [[ $(jobs -rp | wc -l) -ge $JOBS ]]; do
            wait -n || failures=$((failures + 1))
        done
        run_one "$name" "$flags" &
    done < <(plan)
    while [[ $(jobs -rp | wc -l) -gt 0 ]]; do
        wait -n || failures=$((failures + 1))
    done
    trap - INT TERM
    [[ $failures -eq 0 ]] || echo "reproduce.sh: $failures run(s) failed; rerun to retry them" >&2
fi

# --- Figures: learning curves and episode pictures. ----------------------------------
# Only evaluated runs are drawn: a run without eval.json is still training (perhaps
# in another instance of this script) or failed, and its curve would be partial.
curves() {
    local out="$1"; shift
    local dirs=()
    for dir in "$@"; do
        [[ -f "$dir/metrics.csv" && -f "$dir/eval.json" ]] && dirs+=("$dir")
    done
    if [[ ${#dirs[@]} -gt 0 ]]; then
        "$LEARNER" plot-curves --out "$out" "${dirs[@]}" >/dev/null
    fi
}
shopt -s nullglob
curves "$RESULTS/figures/curves-no-stop.png" "$RUNS"/*-a3c-s[0-9]* "$RUNS"/*-a3c-blind-s[0-9]* \
    "$RUNS"/*-a3c-scores-s[0-9]* "$RUNS"/*-gcn-s[0-9]*
curves "$RESULTS/figures/curves-stop.png" "$RUNS"/*-a3c-stop-s* "$RUNS"/*-a3c-blind-stop-s* \
    "$RUNS"/*-a3c-scores-stop-s* "$RUNS"/*-gcn-stop-s*

# Episode pictures: GCN seed 1, unseen scene 26, a novel target; one success and one
# failure per run where the first PICTURE_TRIES action seeds show both. A run whose
# checkpoints are not on disk (a committed run: results keep no checkpoints) keeps the
# pictures it has.
pictures() {
    local dir="$1" tag="$2" seed found_success="" found_failure="" title
    local checkpoints=("$dir"/checkpoints/checkpoint-*.ckpt)
    [[ -f "$dir/eval.json" && ${#checkpoints[@]} -gt 0 ]] || return 0
    for seed in $(seq 1 "$PICTURE_TRIES"); do
        [[ -n "$found_success" && -n "$found_failure" ]] && break
        local tmp="$RESULTS/figures/.episode.png"
        # The whole output, then its first line (a pipe into head could cut it short).
        title=$("$LEARNER" render-episode --run-dir "$dir" --scene 26 --seed "$seed" --out "$tmp") || return 0
        title=${title%%$'\n'*}
        if [[ "$title" == *"success in"* && -z "$found_success" ]]; then
            mv "$tmp" "$RESULTS/figures/episode-$tag-success.png"
            found_success=$seed
        elif [[ "$title" == *"failure"* && -z "$found_failure" ]]; then
            mv "$tmp" "$RESULTS/figures/episode-$tag-failure.png"
            found_failure=$seed
        fi
    done
    rm -f "$RESULTS/figures/.episode.png"
}
for room in $(split "$NO_STOP_ROOMS"); do pictures "$RUNS/$room-gcn-s1" "$room"; done
for room in $(split "$STOP_ROOMS"); do pictures "$RUNS/$room-gcn-stop-s1" "$room-stop"; done

# The repository's RESULTS.md keeps the positive controls' runs (results/anchor-spread,
# its registered replication results/anchor-spread-bathroom, results/anchor) and world
# v1's (results/v1) as its appendices; its first screen summarises them all.
appendix=()
if [[ "$RESULTS" == results ]]; then
    for dir in results/anchor-spread results/anchor-spread-bathroom results/anchor results/v1; do
        if [[ -d "$dir/runs" ]]; then appendix+=(--appendix "$dir"); fi
    done
fi
"$LEARNER" results --results "$RESULTS" "${appendix[@]}" --out "$RESULTS_MD"
