"""Per-seed normalised AUC and final success of finished runs, as a Markdown table.

    python benchmarks/seed_aucs.py LABEL=GLOB [LABEL=GLOB ...]

Each GLOB names run folders (``docs/results/paper/data/prepare-food/tdqn/none/seed*``); each
row gives, seed by seed, the run's normalised area under its success curve (the report's AUC)
and its last evaluation in brackets, then the mean AUC over the row's seeds and, where the
first row shares seeds with it, the mean of the per-seed differences from the first row (the
baseline) with its 95% bootstrap interval. Unfinished runs are left out and counted.
"""

from __future__ import annotations

import argparse
import glob
from pathlib import Path

import numpy as np

from vias.experiments.analysis import bootstrap_band, load_runs, normalised_auc


def finished_runs(pattern: str) -> tuple[dict[int, tuple[float, float]], int]:
    """{seed: (AUC, final)} of the finished runs under ``pattern``, and how many were not."""
    by_seed, unfinished = {}, 0
    for folder in sorted(glob.glob(pattern)):
        runs = load_runs(Path(folder))
        for run in runs:
            if not run.finished:
                unfinished += 1
                continue
            by_seed[run.config.seed] = (normalised_auc(run.steps, run.success),
                                        float(run.success[-1]))
    return by_seed, unfinished


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arms", nargs="+", metavar="LABEL=GLOB")
    args = parser.parse_args()
    arms = []
    for arm in args.arms:
        label, sep, pattern = arm.partition("=")
        if not sep or not pattern:
            parser.error(f"{arm!r}: write each arm as LABEL=GLOB")
        by_seed, unfinished = finished_runs(pattern)
        if not by_seed:
            parser.error(f"{arm!r}: no finished run matches {pattern!r}")
        arms.append((label, by_seed, unfinished))
    seeds = sorted({seed for _, by_seed, _ in arms for seed in by_seed})
    baseline_label, baseline, _ = arms[0]
    print("| arm | " + " | ".join(f"seed {s}" for s in seeds)
          + f" | mean AUC | minus {baseline_label}, paired [95%] |")
    print("|---" * (len(seeds) + 3) + "|")
    for label, by_seed, unfinished in arms:
        cells = [f"{by_seed[s][0]:.2f} ({by_seed[s][1]:.2f})" if s in by_seed else ""
                 for s in seeds]
        mean = np.mean([auc for auc, _ in by_seed.values()])
        shared = [s for s in by_seed if s in baseline]
        paired = ""
        if label != baseline_label and shared:
            differences = np.array([by_seed[s][0] - baseline[s][0] for s in shared])
            centre, low, high = (float(v[0]) for v in bootstrap_band(differences))
            paired = f"{centre:+.2f} [{low:+.2f}, {high:+.2f}] over {len(shared)}"
        note = f" ({unfinished} unfinished left out)" if unfinished else ""
        print(f"| {label}{note} | " + " | ".join(cells) + f" | {mean:.2f} | {paired} |")


if __name__ == "__main__":
    main()
