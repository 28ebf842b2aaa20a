#!/usr/bin/env bash
# scripts/bench_word_vectors.sh: what a full-size word-vector file costs a run.
#
# Generates a fastText .vec of 500,075 words x 300 dimensions (1.13 GB, under target/,
# never committed; scripts/make_word_vectors.py) and measures, in one run, alternating:
#   read      `cat FILE > /dev/null`: one sequential read of the file (page cache warm)
#   big       `learner train --serial --frames N --word-vectors FILE`: wall time, peak RSS
#   small     the same run with a file of the same dimension holding only the class
#             names' words (the same model, nothing else to read)
#   none      the same run without --word-vectors (the shipped 50-d vectors: a
#             smaller model), for its peak memory
# and prints the medians, the big file's cost (big - small) against one read, and
# the peak resident memory of each. Then the actors' start-up: a multi-process
# `learner train` with each of the three, each actor's "starting" time from its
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
dim=$(head -n 1 "$FILE" | awk 'NF == 2 {print $2}')
[[ -n "$dim" ]] || dim=$(head -n 1 "$FILE" | awk '{print NF - 1}')
SMALL="$work/small.vec"
python3 scripts/make_word_vectors.py "$SMALL" --words 0 --dim "$dim" >/dev/null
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
    measure "$work/big" "$LEARNER" train --serial --frames "$FRAMES" --word-vectors "$FILE" --run-dir "$work/big-$i"
    measure "$work/small" "$LEARNER" train --serial --frames "$FRAMES" --word-vectors "$SMALL" --run-dir "$work/small-$i"
    measure "$work/none" "$LEARNER" train --serial --frames "$FRAMES" --run-dir "$work/none-$i"
done
median() { sort -g | awk '{v[NR]=$1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
col() { awk -v c="$2" '{print $c}' "$work/$1" | median; }
read_s=$(col read 1); big_s=$(col big 1); small_s=$(col small 1)
mb() { col "$1" 2 | awk '{print $1 / 1024}'; }
printf 'one sequential read         %7.2f s\n' "$read_s"
printf 'train, the big file         %7.2f s  peak RSS %6.0f MB\n' "$big_s" "$(mb big)"
printf 'train, its category words   %7.2f s  peak RSS %6.0f MB\n' "$small_s" "$(mb small)"
printf 'train, no --word-vectors    %7.2f s  peak RSS %6.0f MB\n' "$(col none 1)" "$(mb none)"
awk -v b="$big_s" -v s="$small_s" -v r="$read_s" \
    'BEGIN {printf "the big file costs          %7.2f s = %.2fx one read (medians of %s)\n", b - s, (b - s) / r, '"$REPEATS"'}'

# Actors' start-up, multi-process: the "starting" part of each actor's breakdown.
starting() {
    python3 - "$1" <<'PY'
import json, pathlib, sys
parts = [json.loads(p.read_text())["parts"].get("starting", 0.0)
         for p in sorted(pathlib.Path(sys.argv[1], "timing").glob("actor-*.json"))]
print(" ".join(f"{s:.3f}" for s in parts))
PY
}
"$LEARNER" train --frames 20000 --skip-eval --word-vectors "$FILE" --run-dir "$work/multi-big" >/dev/null 2>&1
"$LEARNER" train --frames 20000 --skip-eval --word-vectors "$SMALL" --run-dir "$work/multi-small" >/dev/null 2>&1
"$LEARNER" train --frames 20000 --skip-eval --run-dir "$work/multi-none" >/dev/null 2>&1
echo "actors' start-up, the big file:          $(starting "$work/multi-big") s"
echo "actors' start-up, its category words:    $(starting "$work/multi-small") s"
echo "actors' start-up, no --word-vectors:     $(starting "$work/multi-none") s"
