"""Does VIS's trust (``vis_trust``) remove the harm of a critic whose values are not returns?

    python benchmarks/studies/vis_trust.py --before runs/reproduce --after runs/reproduce2 \
        [--critics minilm,random,oracle:0.1] [--steps 20000]

Reads two grids of finished runs made with the same settings (the paper protocol, 20,000
steps, 30 test episodes every 1,000 steps): ``--before`` with VIS as it was (``vis_trust``
false: the fit of f left as it is), ``--after`` with the default (the fitted values shrunk
towards the fresh network's mean by their trust). TDQN does not read VIS's settings, so its
runs are the same in both grids and are read from either. Prints, per task and critic, the
seeds each arm has, the mean normalised AUC and final success of TDQN and of TDQN+VIAS in
each arm, VIAS's mean Q at the first and last evaluation (the level TD starts from and
where it ended), and the Bellman residual over VIS's collection of the critic's answers and
of VIS's fit, with the fit's trust, as a Markdown table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from vias.experiments.analysis import Run, load_runs, normalised_auc
from vias.home.tasks import TASKS


def finished(root: Path, steps: int) -> list[Run]:
    if not root.is_dir():
        raise SystemExit(f"error: {root} is not a folder of runs; pass --before/--after")
    return [run for run in load_runs(root) if run.finished and run.config.steps == steps]


def pick(runs: list[Run], task: str, method: str, critic: str | None) -> dict[int, Run]:
    """The runs of one cell by seed."""
    return {run.config.seed: run for run in runs
            if (run.config.task, run.config.method, run.critic) == (task, method, critic)}


def mean_q(run: Run, row: int) -> float:
    value = run.rows[row].get("mean_q") if len(run.rows) > abs(row) else None
    return float(value) if value not in (None, "") else float("nan")


def cell(runs: dict[int, Run]) -> str:
    """'AUC / final (n seeds)' over the runs of a cell; '—' when none has finished."""
    if not runs:
        return "—"
    aucs = [normalised_auc(run.steps, run.success) for run in runs.values()]
    finals = [float(run.success[-1]) for run in runs.values()]
    return f"{np.mean(aucs):.2f} / {np.mean(finals):.2f} ({len(runs)})"


def q_trace(runs: dict[int, Run]) -> str:
    if not runs:
        return "—"
    first = np.nanmean([mean_q(run, 1) for run in runs.values()])
    last = np.nanmean([mean_q(run, -1) for run in runs.values()])
    return f"{first:.2f} -> {last:.2f}"


def residuals(runs: dict[int, Run]) -> str:
    """The Bellman residual of the critic's answers and of VIS's fit over VIS's collection,
    and the trust of the fit (``result.json``'s ``vis``), mean over seeds."""
    vis = [(run.result or {}).get("vis") or {} for run in runs.values()]
    vis = [v for v in vis if "vis_fitted_consistency" in v]
    if not vis:
        return "—"
    answers = np.mean([v["critic_consistency"] for v in vis])
    fit = np.mean([v["vis_fitted_consistency"] for v in vis])
    trust = np.mean([v["vis_value_trust"] for v in vis])
    return f"{answers:.3f} -> {fit:.3f}, x{trust:.2f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", type=Path, required=True,
                        help="the grid made with vis_trust false")
    parser.add_argument("--after", type=Path, required=True,
                        help="the grid made with the default (vis_trust true)")
    parser.add_argument("--critics", default="minilm,random,oracle:0.1")
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args(argv)
    before, after = finished(args.before, args.steps), finished(args.after, args.steps)
    tdqn_runs = before + after
    print("AUC / final success (seeds), mean over the seeds each arm has; VIAS's mean Q at the "
          "first and the last evaluation.\n")
    print("| task | critic | TDQN | VIAS before | VIAS after | mean Q before | mean Q after "
          "| residual: answers -> fit, trust |")
    print("|---|---|---|---|---|---|---|---|")
    for critic in args.critics.split(","):
        for task in TASKS:
            old = pick(before, task, "tdqn-vias", critic)
            new = pick(after, task, "tdqn-vias", critic)
            if not old and not new:
                continue
            tdqn = pick(tdqn_runs, task, "tdqn", None)
            print(f"| {task} | {critic} | {cell(tdqn)} | {cell(old)} | {cell(new)} | "
                  f"{q_trace(old)} | {q_trace(new)} | {residuals(new)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
