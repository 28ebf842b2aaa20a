#!/usr/bin/env python3
"""Write a large fastText `.vec` file for the word-vector benchmark (never committed).

scripts/bench_word_vectors.sh uses it to measure `learner train --word-vectors` on a
file of real size: by default 500,075 words x 300 dimensions, about 1.2 GB, like
fastText's wiki.en.vec cut to a fifth. Every word of priornav's class names is in it
(split at capitals, lower-cased, as the Rust loader does), at spread-out lines with
vectors of their own; the other 500,000 words are `w0000000` ... with values drawn
once and reused, so writing the file is bound by the disk, not by Python.

usage: scripts/make_word_vectors.py OUT [--words N] [--dim D] [--seed S]
"""

from __future__ import annotations

import argparse
import random
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def category_words() -> list[str]:
    """The class names' words: the first column of the shipped vectors, which a test
    keeps equal to the class names split at capitals and lower-cased."""
    shipped = REPO / "sim/data/glove.6B.50d.categories.txt"
    return sorted({line.split(" ", 1)[0] for line in shipped.read_text().splitlines() if line})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--words", type=int, default=500_000, help="filler words (default 500000)")
    parser.add_argument("--dim", type=int, default=300)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()

    rng = random.Random(args.seed)
    pool = [
        " ".join(f"{rng.gauss(0.0, 0.3):.4f}" for _ in range(args.dim)) for _ in range(1024)
    ]
    categories = category_words()
    total = args.words + len(categories)
    # Category words at evenly spread lines, so the reader cannot stop early.
    at = {(i + 1) * total // (len(categories) + 1): word for i, word in enumerate(categories)}
    with open(args.out, "w", buffering=1 << 22) as out:
        out.write(f"{total} {args.dim}\n")
        filler = 0
        for line in range(total):
            word = at.get(line)
            if word is None:
                out.write(f"w{filler:07d} {pool[filler % len(pool)]}\n")
                filler += 1
            else:
                values = " ".join(f"{rng.gauss(0.0, 0.3):.4f}" for _ in range(args.dim))
                out.write(f"{word} {values}\n")
    print(f"{args.out}: {total} words x {args.dim}, {args.out.stat().st_size / 1e9:.2f} GB")


if __name__ == "__main__":
    main()
