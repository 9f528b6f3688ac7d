"""Does a learner that does fewer or larger TD updates keep learning? Variants against the grid.

    python benchmarks/studies/update_budget.py --out runs/update-budget \
        --variant "every8=--update-every 8" [--variant NAME=FLAGS ...] \
        [--grid docs/results/paper/data] [--method tdqn] [--critic none] [--tasks all] \
        [--seeds 0-4] [--steps 20000] [--eval-every 1000] [--eval-episodes 30] [--workers 2]
        [--report-only]

TD updates are three quarters of a 20,000-step TDQN run's CPU and two thirds of the paper
grid's, and their products already run near this CPU's dense rate (docs/design/run-time.md),
so what is left is fewer multiply-adds per environment step: fewer updates
(``--update-every``) or fewer, larger ones (``--batch-size``). Such a change is not exact, so
the question is whether the learning curves stay within seed noise.

Each variant's runs are ``vias train`` of this code, one process each with its own critic
cache, ``--workers`` at a time (a stopped check resumes: finished runs are kept, interrupted
ones resume from their checkpoints). The baseline is the committed grid's runs of the same
method, critic and steps under ``--grid``, on all their seeds, run with the defaults of their
day (the script names any agent or shaping setting of the grid's runs that differs from today's
default: the committed paper grid's TD batch is 64, today's 32). Printed per task: the mean
normalised AUC and final success over seeds of the grid and of each variant, the variant's AUC
minus the grid's with its 95% bootstrap interval (the two sets of seeds resampled apart), and
the CPU seconds a variant's run took in all and in TD updates. The grid's CPU seconds are not
compared: its runs ran on other machines under other loads (a variant of empty flags,
``--variant default=``, runs today's defaults here for that).
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vias.experiments.analysis import Run, load_runs, normalised_auc
from vias.experiments.grid import parse_seeds
from vias.home.tasks import TASKS
from vias.train.config import RunConfig

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the maintained scripts
from grid_speed import ROOT, run_in_child
from heldout_cost import difference_of_means


@dataclass
class Outcome:
    auc: float
    final: float
    cpu: float | None  # CPU seconds of the whole run (result.json), None for the grid's
    td_cpu: float | None


def outcome(run: Run, cpu: bool) -> Outcome:
    seconds = (run.result or {}).get("cpu_seconds") or {}
    total = ((run.result or {}).get("final") or {}).get("cpu_seconds")
    return Outcome(float(normalised_auc(run.steps, run.success)), float(run.success[-1]),
                   float(total) if cpu and total is not None else None,
                   float(seconds["td_updates"]) if cpu and "td_updates" in seconds else None)


def settings_apart_from_defaults(config: RunConfig) -> set[str]:
    """The agent and shaping settings of ``config`` that differ from today's defaults for its
    task, method and critic (only those that can change its results: ``identity``)."""
    today = dataclasses.replace(RunConfig(), task=config.task, method=config.method,
                                critic=config.critic).identity()
    mine = config.identity()
    return {f"{section}.{name}" for section in ("agent", "shaping")
            for name, value in mine[section].items() if today[section].get(name) != value}


def grid_outcomes(grid: Path, method: str, critic: str | None, steps: int
                  ) -> tuple[dict[str, dict[int, Outcome]], set[str]]:
    """The finished grid runs of ``method`` (and ``critic``) by task and seed, and the agent
    and shaping settings that determine results in which any of them differs from today's
    defaults."""
    by_task: dict[str, dict[int, Outcome]] = {}
    differing: set[str] = set()
    for run in load_runs(grid):
        config = run.config
        if (not run.finished or config.method != method or run.critic != critic
                or config.steps != steps):
            continue
        differing |= settings_apart_from_defaults(config)
        by_task.setdefault(config.task, {})[config.seed] = outcome(run, cpu=False)
    return by_task, differing


def variant_outcomes(folder: Path) -> dict[str, dict[int, Outcome]]:
    by_task: dict[str, dict[int, Outcome]] = {}
    for run in load_runs(folder):
        if run.finished:
            by_task.setdefault(run.config.task, {})[run.config.seed] = outcome(run, cpu=True)
    return by_task


def train_args(args, task: str, seed: int, flags: list[str]) -> list[str]:
    critic = [] if args.critic == "none" else ["--critic", args.critic]
    return ["--task", task, "--method", args.method, *critic, "--seed", str(seed),
            "--steps", str(args.steps), "--eval-every", str(args.eval_every),
            "--eval-episodes", str(args.eval_episodes), *flags]


def run_variants(args, variants: dict[str, list[str]], tasks, seeds) -> None:
    """Every (variant, task, seed) not finished yet, ``--workers`` processes at a time."""
    jobs = []
    for seed in seeds:
        for task in tasks:
            for name, flags in variants.items():
                folder = Path(args.out) / name / f"{task}-{seed}"
                if not (folder / "run" / "result.json").is_file():
                    jobs.append((name, task, seed, folder, flags))
    print(f"{len(jobs)} runs to make ({args.workers} at a time)", flush=True)

    def make(job):
        name, task, seed, folder, flags = job
        cost = run_in_child(ROOT / "src", folder, train_args(args, task, seed, flags))
        print(f"  {name:<10} {task:<13} seed {seed}: {cost.cpu:6.1f} CPU s, final "
              f"{float(cost.metrics[-1]['success_rate']):.2f}", flush=True)

    with ThreadPoolExecutor(max_workers=args.workers) as pool:
        for _ in pool.map(make, jobs):
            pass


def _mean(values) -> str:
    values = [v for v in values if v is not None]
    return f"{np.mean(values):7.1f}" if values else "      -"


def report(grid: dict[str, dict[int, Outcome]], variants: dict[str, dict[str, dict[int, Outcome]]],
           tasks) -> None:
    print("\nmean normalised AUC and final success over seeds; the variant's AUC less the grid's "
          "(95% bootstrap interval); CPU s a run (TD updates)")
    for task in tasks:
        base = grid.get(task, {})
        if not base:
            print(f"  {task:<13} the grid holds no finished run of this method")
            continue
        aucs = [o.auc for o in base.values()]
        print(f"  {task:<13} {'grid':<10} n={len(base):<2} AUC {np.mean(aucs):.3f}  final "
              f"{np.mean([o.final for o in base.values()]):.2f}")
        for name, by_task in variants.items():
            runs = by_task.get(task, {})
            if not runs:
                continue
            mine = [o.auc for o in runs.values()]
            gain, low, high = difference_of_means(mine, aucs)
            print(f"  {'':<13} {name:<10} n={len(runs):<2} AUC {np.mean(mine):.3f}  final "
                  f"{np.mean([o.final for o in runs.values()]):.2f}  AUC - grid {gain:+.3f} "
                  f"[{low:+.3f},{high:+.3f}]  CPU {_mean(o.cpu for o in runs.values())} "
                  f"({_mean(o.td_cpu for o in runs.values())})")


def parse_variant(text: str) -> tuple[str, list[str]]:
    name, sep, flags = text.partition("=")
    if not sep or not name or "/" in name or " " in name:
        raise SystemExit(f"--variant {text!r}: expected NAME=FLAGS, a name without spaces or "
                         "slashes (e.g. every8=--update-every 8; default= for today's defaults)")
    return name, shlex.split(flags)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--variant", action="append", default=[], metavar="NAME=FLAGS")
    parser.add_argument("--grid", default=str(ROOT / "docs" / "results" / "paper" / "data"))
    parser.add_argument("--method", default="tdqn")
    parser.add_argument("--critic", default="none", help="none for a method without a critic")
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--seeds", default="0-4")
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--eval-every", type=int, default=1000)
    parser.add_argument("--eval-episodes", type=int, default=30)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--report-only", action="store_true",
                        help="start no run: the table of the runs already in --out (e.g. the "
                        "committed light copy, docs/results/update-budget/data/...)")
    args = parser.parse_args()
    if not args.variant:
        parser.error("name at least one --variant NAME=FLAGS")
    tasks = tuple(TASKS) if args.tasks == "all" else tuple(args.tasks.split(","))
    variants = dict(parse_variant(text) for text in args.variant)
    critic = None if args.critic == "none" else args.critic
    grid, differing = grid_outcomes(Path(args.grid), args.method, critic, args.steps)
    if differing:
        print(f"note: the grid's runs differ from today's defaults in {sorted(differing)}")
    if not args.report_only:
        run_variants(args, variants, tasks, parse_seeds(args.seeds))
    report(grid, {name: variant_outcomes(Path(args.out) / name) for name in variants}, tasks)


if __name__ == "__main__":
    main()
