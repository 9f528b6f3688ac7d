"""What makes an exact critic's head start dip when TD begins? One cause switched at a time.

    python benchmarks/studies/onset_dip.py --out runs/onset-dip --workers 2 [--seeds 0-2]
        [--variants default,td-fit-action,...] [--protocol paper] [--report-only]

TDQN+VIS and TDQN+VIAS with the exact planner critic (``oracle``), every task, 2,000 steps,
30 greedy evaluation episodes every 250 steps (the first TD update is at step 500). Each
variant changes one training setting of the learner of commit 4b69bb0; VIS reads none of
them, so the runs of one task and seed share one pre-training (``vis_share``) and start from
the same network. Runs are ordinary sweeps, seed-major (a stopped benchmark has whole seeds and a
rerun resumes it). Printed: per variant and method, the mean curve over seeds on each task,
its largest drop below step 0, and the mean of those drops over the tasks, as a Markdown
table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from vias.experiments.analysis import load_runs
from vias.experiments.grid import SweepSpec, parse_seeds
from vias.experiments.sweep import run_sweep
from vias.home.tasks import TASKS

METHODS = ("tdqn-vis", "tdqn-vias")
CRITIC = "oracle"
STEPS = 2000
OVERRIDES = {"eval_every": 250, "eval_episodes": 30}

# the learner of commit 4b69bb0, before this ablation changed its defaults: every variant is
# this plus its own change, so the table means the same whatever the defaults are now
BEFORE = {"lr_warmup_updates": 0, "td_fit": "heads", "policy_averaging": 0.0}
# name -> the training settings it changes (each is one candidate cause of the dip)
CHANGES: dict[str, dict[str, object]] = {
    "default": {},  # the defaults of 4b69bb0
    "td-fit-action": {"td_fit": "action"},  # TD fits Q(o, a), as VIS and VAS do, not each head
    "kept-optimizer": {"fresh_optimizer": False},  # Adam's moments of VIS carried into TD
    "lr-warmup": {"lr_warmup_updates": 250},  # no full-size first Adam steps
    "target-sync-100": {"target_sync_every": 100},  # a target network that follows sooner
    "uniform-replay": {"replay": "uniform"},  # no first PER priorities
    "longer-rollouts": {"learning_starts": 1000},  # WSRL: more frozen-policy data first
    # the greedy policy on a Polyak average of the weights (the flicker between updates)
    "policy-averaging": {"policy_averaging": 0.01},
    "lr-warmup-and-averaging": {"lr_warmup_updates": 250, "policy_averaging": 0.01},
    # the two that helped alone, together (a candidate default, not a single cause)
    "lr-warmup-and-td-fit-action": {"lr_warmup_updates": 250, "td_fit": "action"},
    # what the defaults became: all three
    "new-defaults": {"lr_warmup_updates": 250, "td_fit": "action", "policy_averaging": 0.01},
}
VARIANTS = {name: {**BEFORE, **change} for name, change in CHANGES.items()}
DEFAULT_VARIANTS = ("default", "td-fit-action", "kept-optimizer", "lr-warmup",
                    "target-sync-100", "uniform-replay", "longer-rollouts",
                    "lr-warmup-and-td-fit-action")


def specs(variants, tasks: str, seeds: str, protocol: str, share: Path) -> list[SweepSpec]:
    """Per seed: VIS alone first (steps=0: the pre-trainings of the tasks in parallel, none
    waiting for another), then every variant."""
    out = []
    for seed in parse_seeds(seeds):
        common = {**OVERRIDES, "protocol": protocol, "vis_share": str(share)}
        out.append(SweepSpec.create(tasks=tasks, methods=["tdqn-vis"], critics=[CRITIC],
                                    seeds=[seed], steps=0, name="vis-only", overrides=common))
        out += [SweepSpec.create(tasks=tasks, methods=list(METHODS), critics=[CRITIC],
                                 seeds=[seed], steps=STEPS, name=variant,
                                 overrides={**common, **VARIANTS[variant]})
                for variant in variants]
    return out


def mean_curves(root: Path) -> dict[tuple[str, str], tuple[np.ndarray, int]]:
    """(method, task) -> (mean success curve over the finished seeds, number of seeds)."""
    curves: dict[tuple[str, str], list[np.ndarray]] = {}
    for run in load_runs(root):
        if run.finished:
            curves.setdefault((run.config.method, run.config.task), []).append(run.success)
    out = {}
    for key, found in curves.items():
        width = min(len(c) for c in found)
        out[key] = (np.mean([c[:width] for c in found], axis=0), len(found))
    return out


def report(root: Path, variants) -> None:
    tasks = [t for t in TASKS]
    print("| variant | method | " + " | ".join(
        f"{t}: step 0 / lowest / drop" for t in tasks) + " | mean drop | seeds |")
    print("|---|---|" + "---|" * len(tasks) + "---|---|")
    for variant in variants:
        curves = mean_curves(root / variant)
        for method in METHODS:
            cells, drops, seeds = [], [], []
            for task in tasks:
                if (method, task) not in curves:
                    cells.append("-")
                    continue
                curve, n = curves[(method, task)]
                lowest = float(curve[1:].min()) if len(curve) > 1 else float(curve[0])
                drop = max(0.0, float(curve[0]) - lowest)
                drops.append(drop)
                seeds.append(n)
                cells.append(f"{curve[0]:.2f} / {lowest:.2f} / **{drop:.2f}**")
            mean_drop = f"{np.mean(drops):.3f}" if drops else "-"
            n = f"{min(seeds)}" if seeds else "0"
            print(f"| {variant} | {method} | " + " | ".join(cells) + f" | {mean_drop} | {n} |")
    print()
    print("Mean curves (success at 0, 250, ..., 2,000 steps):")
    for variant in variants:
        for (method, task), (curve, n) in sorted(mean_curves(root / variant).items()):
            print(f"  {variant:<16} {method:<9} {task:<13} n={n} "
                  + " ".join(f"{v:.2f}" for v in curve))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/onset-dip", help="sweep folder (resumable)")
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--seeds", default="0-2")
    parser.add_argument("--variants", default=",".join(DEFAULT_VARIANTS),
                        help=f"comma list of {', '.join(VARIANTS)}")
    parser.add_argument("--protocol", choices=("paper", "heldout"), default="paper")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--report-only", action="store_true")
    args = parser.parse_args(argv)
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown:
        parser.error(f"unknown variant(s) {unknown}: use {', '.join(VARIANTS)}")
    root = Path(args.out)
    if not args.report_only:
        for spec in specs(variants, args.tasks, args.seeds, args.protocol,
                          (root / "vis-share").resolve()):
            summary = run_sweep(spec, root, workers=args.workers,
                                progress=lambda event: print(event.line(), flush=True))
            print(summary.line(), flush=True)
    report(root, variants)
    return 0


if __name__ == "__main__":
    sys.exit(main())
