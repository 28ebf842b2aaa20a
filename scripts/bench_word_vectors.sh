#!/usr/bin/env bash
# scripts/bench_word_vectors.sh: what a full-size word-vector file costs a run.
#
# Generates a fastText .vec of 500,075 words x 300 dimensions (1.13 GB, under target/,
# never committed; scripts/make_word_vectors.py) and measures, in one run, alternating:
#   read      `cat FILE > /dev/null`: one sequential read of the file (page cache warm)
#   with      `learner train --serial --frames N --word-vectors FILE`: wall time, peak RSS
#   without   the same run without --word-vectors
# and prints the medians, the word vectors' cost (with - without) against one read,
# and the peak resident memory of each. Then the actors' start-up: a multi-process
# `learner train` with and without the file, each actor's "starting" time from its
# timing/actor-K.json (actors build their model from config.json's table and never
# open the source file).
#
# usage: scripts/bench_word_vectors.sh [--repeats R] [--frames N] [--file PATH]
set -euo pipefail

REPEATS=3
FRAMES=2000
FILE=
while [[ $# -gt 0 ]]; do
    case "$1" in
        --repeats) REPEATS="$2"; shift 2 ;;
        --frames) FRAMES="$2"; shift 2 ;;
        --file) FILE="$2"; shift 2 ;;
        -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
        *) echo "bench_word_vectors.sh: unknown option '$1'" >&2; exit 2 ;;
    esac
done
cd "$(dirname "$0")/.."
if [[ -z "${LEARNER:-}" ]]; then
    cargo build --release -p learner -p actor
    LEARNER=target/release/learner
fi
work=$(mktemp -d /tmp/priornav-bench-wordvec-XXXXXX)
trap 'rm -rf "$work"' EXIT
if [[ -z "$FILE" ]]; then
    FILE=target/bench-wordvec/big.vec
    if [[ ! -f "$FILE" ]]; then
        mkdir -p "$(dirname "$FILE")"
        python3 scripts/make_word_vectors.py "$FILE"
    fi
fi
echo "file: $FILE ($(stat -c %s "$FILE") bytes); learner: $LEARNER; $(nproc) cores"
cat "$FILE" >/dev/null # warm the page cache: every leg reads it from memory

# Runs a command, appending "wall_s max_rss_kb" to the file $1.
measure() {
    local out="$1"; shift
    /usr/bin/time -f "%e %M" -o "$work/time" "$@" >/dev/null 2>"$work/stderr" || {
        cat "$work/stderr" >&2
        exit 1
    }
    cat "$work/time" >>"$out"
}
for i in $(seq 1 "$REPEATS"); do
    measure "$work/read" cat "$FILE"
    measure "$work/with" "$LEARNER" train --serial --frames "$FRAMES" --word-vectors "$FILE" --run-dir "$work/with-$i"
    measure "$work/without" "$LEARNER" train --serial --frames "$FRAMES" --run-dir "$work/without-$i"
done
median() { sort -g | awk '{v[NR]=$1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
col() { awk -v c="$2" '{print $c}' "$work/$1" | median; }
read_s=$(col read 1); with_s=$(col with 1); without_s=$(col without 1)
printf 'one sequential read   %7.2f s\n' "$read_s"
printf 'train with the file   %7.2f s  peak RSS %6.0f MB\n' "$with_s" "$(col with 2 | awk '{print $1 / 1024}')"
printf 'train without it      %7.2f s  peak RSS %6.0f MB\n' "$without_s" "$(col without 2 | awk '{print $1 / 1024}')"
awk -v w="$with_s" -v wo="$without_s" -v r="$read_s" \
    'BEGIN {printf "word vectors cost     %7.2f s = %.2fx one read (medians of %s)\n", w - wo, (w - wo) / r, '"$REPEATS"'}'

# Actors' start-up, multi-process: the "starting" part of each actor's breakdown.
starting() {
    python3 - "$1" <<'PY'
import json, pathlib, sys
parts = [json.loads(p.read_text())["parts"].get("starting", 0.0)
         for p in sorted(pathlib.Path(sys.argv[1], "timing").glob("actor-*.json"))]
print(" ".join(f"{s:.3f}" for s in parts))
PY
}
"$LEARNER" train --frames 20000 --skip-eval --word-vectors "$FILE" --run-dir "$work/multi-with" >/dev/null 2>&1
"$LEARNER" train --frames 20000 --skip-eval --run-dir "$work/multi-without" >/dev/null 2>&1
echo "actors' start-up with the file:    $(starting "$work/multi-with") s"
echo "actors' start-up without it:       $(starting "$work/multi-without") s"
