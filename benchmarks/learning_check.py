"""Does a speed change keep learning? TDQN+VIAS curves of this code against another commit's.

    python benchmarks/learning_check.py --out runs/learning-check [--baseline 8fec61a]
        [--tasks all] [--seeds 0-2] [--steps 3000] [--variant NAME=FLAGS ...] [--no-default]
        [--method tdqn-vias] [--critic oracle:0.05] [--eval-every 500] [--eval-episodes 30]
        [--flags "FLAGS of every run"]

For every task and seed: ``vias train --method M --critic C --steps N --eval-every E
--eval-episodes K FLAGS`` on the code of ``--baseline`` (exported with ``git archive``) and
on this code, once with its defaults and once per ``--variant`` (flags of
``vias train``, e.g. ``fillers=--drop-fillers``), each in its own process with its own
critic cache (``--no-default``: no run of this code with its defaults, for a baseline
that computes what this code's defaults compute). Printed per run: the success curve and
the CPU seconds of the process; per variant and task: the mean curve over seeds, the mean
of its points and the CPU ratio to the baseline. Runs already in ``--out`` are kept (a
stopped check resumes).

What the issue asks of a change that only reorders floating-point operations: curves within
seed noise of the baseline's (3 tasks x 3 seeds); of a change to the arithmetic: the same
measurement before it becomes a default.
"""

from __future__ import annotations

import argparse
import csv
import shlex
from pathlib import Path

import numpy as np

from grid_speed import ROOT, export_commit, run_in_child
from vias.experiments.grid import parse_seeds

TASKS = ("prepare-food", "setup-table", "turn-on-tv")


def run(src: Path, folder: Path, task: str, seed: int, args, flags: list[str]):
    """(success curve, CPU seconds) of one run, trained now unless it finished before."""
    cpu_file = folder / "cpu-seconds.txt"
    if cpu_file.is_file():
        curve = [float(row["success_rate"]) for row in _metrics(folder)]
        return curve, float(cpu_file.read_text())
    cost = run_in_child(src, folder, [
        "--task", task, "--method", args.method, "--critic", args.critic, "--seed", str(seed),
        "--steps", str(args.steps), "--eval-every", str(args.eval_every), "--eval-episodes",
        str(args.eval_episodes), *shlex.split(args.flags), *flags,
    ])
    cpu_file.write_text(str(cost.cpu))
    return [float(row["success_rate"]) for row in cost.metrics], cost.cpu


def _metrics(folder: Path) -> list[dict]:
    with open(folder / "run" / "metrics.csv") as handle:
        return list(csv.DictReader(handle))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--baseline", default="8fec61a")
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--seeds", default="0-2")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--variant", action="append", default=[], metavar="NAME=FLAGS")
    parser.add_argument("--method", default="tdqn-vias")
    parser.add_argument("--critic", default="oracle:0.05")
    parser.add_argument("--eval-every", type=int, default=500)
    parser.add_argument("--eval-episodes", type=int, default=30)
    parser.add_argument("--flags", default="", help="flags of vias train for every run")
    parser.add_argument("--no-default", action="store_true",
                        help="no run of this code with its defaults")
    args = parser.parse_args()
    out = Path(args.out)
    tasks = TASKS if args.tasks == "all" else tuple(args.tasks.split(","))
    baseline_src = out / "code" / args.baseline / "src"
    if not baseline_src.is_dir():
        export_commit(args.baseline, out / "code" / args.baseline)
    variants = {args.baseline: (baseline_src, [])}
    if not args.no_default:
        variants["this code"] = (ROOT / "src", [])
    for text in args.variant:
        name, _, flags = text.partition("=")
        variants[name] = (ROOT / "src", shlex.split(flags))
    results: dict[tuple[str, str], list[tuple[list[float], float]]] = {}
    for seed in parse_seeds(args.seeds):
        for task in tasks:
            for name, (src, flags) in variants.items():
                folder = out / name.replace(" ", "-") / f"{task}-{seed}"
                curve, cpu = run(src, folder, task, seed, args, flags)
                results.setdefault((name, task), []).append((curve, cpu))
                print(f"{name:<12} {task:<13} seed {seed}: {cpu:6.1f} CPU s  "
                      + " ".join(f"{v:.2f}" for v in curve), flush=True)
    print("\nmean curve over seeds, mean of its points, CPU ratio to the baseline:")
    for task in tasks:
        base_cpu = np.mean([cpu for _, cpu in results[(args.baseline, task)]])
        for name in variants:
            curves = np.array([curve for curve, _ in results[(name, task)]])
            cpu = np.mean([c for _, c in results[(name, task)]])
            print(f"  {task:<13} {name:<12} n={len(curves)}  "
                  + " ".join(f"{v:.2f}" for v in curves.mean(0))
                  + f"   mean {curves.mean():.3f}   x{base_cpu / cpu:.2f}   best per seed "
                  + " ".join(f"{v:.2f}" for v in curves.max(1)))


if __name__ == "__main__":
    main()
