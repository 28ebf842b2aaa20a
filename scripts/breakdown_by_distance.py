#!/usr/bin/env python3
"""Success rate and SPL by shortest-path length, from the protocol's eval reports.

Usage: scripts/breakdown_by_distance.py [results_dir] [--stop] [--setting unseen-novel]

Reads results/runs/*/eval.json and results/reports/random-*.json (written by
scripts/reproduce.sh; standard library only) and prints a Markdown table: for each
room and method, SR / SPL (%) over the episodes whose shortest path L falls in each
bucket, pooled over the training seeds. Every method ran the same episode lists, so a
bucket holds the same episodes for each method.
"""

import argparse
import glob
import json
import os
from collections import defaultdict

BUCKETS = [(1, 3), (4, 6), (7, 9), (10, 10**9)]
ROOMS = ["Kitchen", "LivingRoom", "Bedroom", "Bathroom"]
METHODS = ["Random", "A3C", "GCN"]


def setting_slug(setting):
    return f"{setting['scenes']}-{setting['objects'].lower()}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="?", default="results")
    parser.add_argument("--stop", action="store_true", help="the runs trained with Stop")
    parser.add_argument("--setting", default="unseen-novel")
    args = parser.parse_args()

    paths = glob.glob(os.path.join(args.results, "runs", "*", "eval.json"))
    paths += glob.glob(os.path.join(args.results, "reports", "random-*.json"))
    # (room, method) -> bucket -> [successes, spl_sum, episodes]
    tally = defaultdict(lambda: defaultdict(lambda: [0, 0.0, 0]))
    for path in sorted(paths):
        with open(path) as handle:
            report = json.load(handle)
        if report["with_stop"] != args.stop or report["method"] not in METHODS:
            continue
        for result in report["settings"]:
            if setting_slug(result["setting"]) != args.setting:
                continue
            for record in result["records"]:
                length = record["shortest"]
                bucket = next(b for b in BUCKETS if b[0] <= length <= b[1])
                cell = tally[(report["room"], report["method"])][bucket]
                if record["success"]:
                    cell[0] += 1
                    cell[1] += length / max(record["actions"], length)
                cell[2] += 1

    labels = [f"L {lo}-{hi}" if hi < 10**9 else f"L >= {lo}" for lo, hi in BUCKETS]
    print(f"{args.setting}, {'with' if args.stop else 'without'} stop: SR / SPL (%) [episodes]\n")
    print("| Room | Method | " + " | ".join(labels) + " |")
    print("|---|---|" + "---|" * len(labels))
    for room in ROOMS:
        for method in METHODS:
            buckets = tally.get((room, method))
            if not buckets:
                continue
            cells = []
            for bucket in BUCKETS:
                successes, spl, episodes = buckets.get(bucket, [0, 0.0, 0])
                if episodes == 0:
                    cells.append("-")
                else:
                    cells.append(
                        f"{100 * successes / episodes:.0f} / {100 * spl / episodes:.0f} [{episodes}]"
                    )
            print(f"| {room} | {method} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
