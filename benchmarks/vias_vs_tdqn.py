"""TDQN against TDQN+VIAS with the embedded minilm critic on Setup Table, several seeds.

    python benchmarks/vias_vs_tdqn.py [--seeds 3] [--steps 10000] [--out runs/vias-vs-tdqn]

Prints the success rate at each evaluation (mean over seeds) for both methods, and the
steps each needs to reach 0.5 and 0.9 success. Runs resume and are skipped when finished.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from vias.train.config import RunConfig
from vias.train.folder import RunFolder
from vias.train.loop import train


def first_step_at(steps, curve, level):
    reached = [s for s, v in zip(steps, curve, strict=True) if v >= level]
    return reached[0] if reached else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--task", default="setup-table")
    parser.add_argument("--critic", default="minilm")
    parser.add_argument("--out", default="runs/vias-vs-tdqn")
    args = parser.parse_args()
    curves = {}
    for method in ("tdqn", "tdqn-vias"):
        per_seed = []
        for seed in range(args.seeds):
            out = Path(args.out) / method / f"seed{seed}"
            config = RunConfig(task=args.task, method=method, critic=args.critic, seed=seed,
                               steps=args.steps)
            train(config, out, quiet=True)
            rows = RunFolder(out).read_metrics()
            per_seed.append([float(r["success_rate"]) for r in rows])
            steps = [int(r["step"]) for r in rows]
        curves[method] = np.mean(per_seed, axis=0)
    print(f"{args.task}, critic {args.critic}, {args.seeds} seeds: mean test success rate")
    print(f"{'step':>6s} " + " ".join(f"{m:>10s}" for m in curves))
    for k, step in enumerate(steps):
        print(f"{step:6d} " + " ".join(f"{curves[m][k]:10.2f}" for m in curves))
    for level in (0.5, 0.9):
        reached = {m: first_step_at(steps, c, level) for m, c in curves.items()}
        print(f"steps to {level}: " + ", ".join(f"{m} {v if v is not None else 'not reached'}"
                                                for m, v in reached.items()))


if __name__ == "__main__":
    main()
