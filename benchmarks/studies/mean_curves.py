"""Success curves of finished runs, and their mean over seeds, as a Markdown table.

    python benchmarks/studies/mean_curves.py LABEL=GLOB [LABEL=GLOB ...] [--points 11]

Each GLOB names run folders (``runs/arm/prepare-food/tdqn-vias/oracle-0.1/seed*``); each row
is the mean success curve of its folders (their ``metrics.csv``, the first ``--points``
evaluations, every run cut to the shortest), the mean of its points and its last point.
Runs that have not reached ``--points`` evaluations are left out and counted.
"""

from __future__ import annotations

import argparse
import csv
import glob

import numpy as np


def curve(folder: str) -> list[float]:
    with open(f"{folder}/metrics.csv") as handle:
        return [float(row["success_rate"]) for row in csv.DictReader(handle)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arms", nargs="+", metavar="LABEL=GLOB")
    parser.add_argument("--points", type=int, default=11)
    args = parser.parse_args()
    print("| arm | seeds | mean curve | mean of points | last |")
    print("|---|---|---|---|---|")
    for arm in args.arms:
        label, _, pattern = arm.partition("=")
        curves = [curve(f) for f in sorted(glob.glob(pattern)) if glob.glob(f"{f}/metrics.csv")]
        done = [c[: args.points] for c in curves if len(c) >= args.points]
        if not done:
            print(f"| {label} | 0 ({len(curves)} unfinished) | - | - | - |")
            continue
        mean = np.mean(done, axis=0)
        unfinished = f" ({len(curves) - len(done)} unfinished)" if len(curves) > len(done) else ""
        print(f"| {label} | {len(done)}{unfinished} | {' '.join(f'{v:.2f}' for v in mean)} | "
              f"{mean.mean():.2f} | {mean[-1]:.2f} |")


if __name__ == "__main__":
    main()
