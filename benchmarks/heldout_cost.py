"""What generalising to unseen homes costs: the held-out grid beside the paper-protocol grid.

    python benchmarks/heldout_cost.py docs/results/paper/data docs/results/heldout/data \
        [--seeds 0-9] [--steps 20000]

For TDQN and for TDQN+VIAS with each critic of the held-out grid (the
`heldout` sweep config: minilm and oracle:0.05), per task, over the seeds of --seeds that have
finished under both protocols: mean normalised AUC and final success under the paper protocol
(one fixed home) and under the held-out one (a fresh home per instance, test homes never
trained on), and the held-out minus paper difference of the mean AUC with its 95% bootstrap
interval (each protocol's seeds resampled on their own: seed s of one protocol is not a
counterpart of seed s of the other). A second table gives TDQN+VIAS's AUC gain over TDQN under
each protocol (seed s of VIAS against seed s of TDQN, as `grid_acceptance.py` pairs them):
whether the critic's head start survives in unseen homes. The first table also counts the seeds
whose training reached the goal (a training success among the last 100 episodes that each
evaluation reads). A seed whose evaluations saw none counts as not reaching it only where at
most 100 training episodes passed between two evaluations, so that the windows cover every
training episode: then TD never saw a reward. Other such seeds are counted apart ("unread").
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Protocol

import numpy as np

from vias.experiments.analysis import bootstrap_band, load_runs, normalised_auc
from vias.experiments.grid import parse_seeds
from vias.home.tasks import TASKS
from vias.train.loop import RECENT_EPISODES

BOOTSTRAP_SAMPLES = 2000
CONFIDENCE = 0.95


class Curve(Protocol):
    steps: np.ndarray
    success: np.ndarray
    rows: list[dict[str, str]]  # metrics.csv, one dict an evaluation


Cells = Mapping[tuple[str, str, str | None], Mapping[int, Curve]]


def auc(run: Curve) -> float:
    return float(normalised_auc(run.steps, run.success))


def reached_goal_in_training(run: Curve) -> bool | None:
    """Whether a training episode reached the goal; None where the rows cannot tell."""
    if any(float(row.get("train_success_rate") or 0.0) > 0.0 for row in run.rows):
        return True
    episodes = [float(row.get("train_episodes") or 0.0) for row in run.rows]
    gaps = np.diff(episodes) if len(episodes) > 1 else np.zeros(0)
    return None if (gaps > RECENT_EPISODES).any() else False


def reach_counts(protocol: str, runs: Sequence[Curve]) -> dict[str, int]:
    reached = [reached_goal_in_training(run) for run in runs]
    return {f"{protocol}_reached": reached.count(True),
            f"{protocol}_unread": reached.count(None)}


def difference_of_means(a: Sequence[float], b: Sequence[float], seed: int = 0
                        ) -> tuple[float, float, float]:
    """mean(a) - mean(b) and its percentile bootstrap interval, a and b resampled apart."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    rng = np.random.default_rng(seed)
    means_a = a[rng.integers(0, len(a), size=(BOOTSTRAP_SAMPLES, len(a)))].mean(axis=1)
    means_b = b[rng.integers(0, len(b), size=(BOOTSTRAP_SAMPLES, len(b)))].mean(axis=1)
    tail = 100.0 * (1.0 - CONFIDENCE) / 2.0
    low, high = np.percentile(means_a - means_b, [tail, 100.0 - tail])
    mean = float(a.mean() - b.mean())
    return mean, min(float(low), mean), max(float(high), mean)


def arms(heldout: Cells) -> list[tuple[str, str | None]]:
    """TDQN first, then TDQN+VIAS with each critic the held-out grid ran."""
    critics = sorted({critic for (_, method, critic) in heldout if method == "tdqn-vias"})
    return [("tdqn", None)] + [("tdqn-vias", critic) for critic in critics]


def cost_rows(paper: Cells, heldout: Cells, seeds: Sequence[int]) -> list[dict]:
    """One row per task and arm with seeds finished under both protocols."""
    rows = []
    for method, critic in arms(heldout):
        for task in TASKS:
            under_paper = paper.get((task, method, critic), {})
            under_heldout = heldout.get((task, method, critic), {})
            common = [s for s in seeds if s in under_paper and s in under_heldout]
            if not common:
                continue
            paper_aucs = [auc(under_paper[s]) for s in common]
            heldout_aucs = [auc(under_heldout[s]) for s in common]
            rows.append({
                "task": task, "method": method, "critic": critic, "seeds": common,
                "paper_auc": float(np.mean(paper_aucs)),
                "heldout_auc": float(np.mean(heldout_aucs)),
                "paper_final": float(np.mean([under_paper[s].success[-1] for s in common])),
                "heldout_final": float(np.mean([under_heldout[s].success[-1] for s in common])),
                "difference": difference_of_means(heldout_aucs, paper_aucs),
                **reach_counts("paper", [under_paper[s] for s in common]),
                **reach_counts("heldout", [under_heldout[s] for s in common]),
            })
    return rows


def gain_over_tdqn(cells: Cells, task: str, critic: str, seeds: Sequence[int]
                   ) -> tuple[list[int], tuple[float, float, float] | None]:
    """The seeds both have, and VIAS - TDQN AUC paired by seed: mean, 95% interval."""
    vias, tdqn = cells.get((task, "tdqn-vias", critic), {}), cells.get((task, "tdqn", None), {})
    common = [s for s in seeds if s in vias and s in tdqn]
    if not common:
        return common, None
    differences = np.array([auc(vias[s]) - auc(tdqn[s]) for s in common])
    mean, low, high = (float(v[0]) for v in bootstrap_band(differences))
    return common, (mean, low, high)


def interval(values: tuple[float, float, float] | None) -> str:
    if values is None:
        return "—"
    mean, low, high = values
    return f"{mean:+.2f} [{low:+.2f}, {high:+.2f}]"


def reach(row: dict, protocol: str) -> str:
    unread = row[f"{protocol}_unread"]
    return f"{row[f'{protocol}_reached']}" + (f" ({unread} unread)" if unread else "")


def label(method: str, critic: str | None) -> str:
    return "TDQN" if method == "tdqn" else f"TDQN+VIAS, {critic}"


def print_tables(paper: Cells, heldout: Cells, seeds: Sequence[int], steps: int) -> None:
    print(f"The paper protocol against the held-out one, {steps} steps: mean over the seeds "
          "finished under both.\n")
    print("| task | arm | seeds | AUC, paper | AUC, held-out | held-out - paper AUC | "
          "final, paper | final, held-out | seeds whose training reached the goal, paper / "
          "held-out |")
    print("|---|---|---|---|---|---|---|---|---|")
    for row in cost_rows(paper, heldout, seeds):
        print(f"| {row['task']} | {label(row['method'], row['critic'])} | "
              f"{','.join(map(str, row['seeds']))} | {row['paper_auc']:.2f} | "
              f"{row['heldout_auc']:.2f} | {interval(row['difference'])} | "
              f"{row['paper_final']:.2f} | {row['heldout_final']:.2f} | "
              f"{reach(row, 'paper')} / {reach(row, 'heldout')} |")
    print("\nTDQN+VIAS's AUC gain over TDQN under each protocol (paired by seed, 95% bootstrap "
          "interval).\n")
    print("| task | critic | seeds, paper | gain, paper | seeds, held-out | gain, held-out |")
    print("|---|---|---|---|---|---|")
    for _, critic in arms(heldout)[1:]:
        for task in TASKS:
            paper_seeds, paper_gain = gain_over_tdqn(paper, task, critic, seeds)
            heldout_seeds, heldout_gain = gain_over_tdqn(heldout, task, critic, seeds)
            if heldout_gain is None:
                continue
            print(f"| {task} | {critic} | {len(paper_seeds)} | {interval(paper_gain)} | "
                  f"{len(heldout_seeds)} | {interval(heldout_gain)} |")


def load_cells(folder: Path, protocol: str, steps: int) -> Cells:
    if not folder.is_dir():
        raise SystemExit(f"error: {folder} is not a folder of runs")
    cells: dict = {}
    for run in load_runs(folder):
        if not run.finished or run.config.steps != steps:
            continue
        if run.config.protocol != protocol:
            raise SystemExit(f"error: {run.relpath} in {folder} ran under the "
                             f"{run.config.protocol} protocol, not {protocol}: give the "
                             f"{protocol} grid's folder in that place")
        key = (run.config.task, run.config.method, run.critic)
        cells.setdefault(key, {})[run.config.seed] = run
    return cells


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paper", type=Path,
                        help="the paper-protocol grid (docs/results/paper/data)")
    parser.add_argument("heldout", type=Path,
                        help="the held-out grid (docs/results/heldout/data)")
    parser.add_argument("--seeds", default="0-9")
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args(argv)
    paper = load_cells(args.paper, "paper", args.steps)
    heldout = load_cells(args.heldout, "heldout", args.steps)
    if not heldout:
        raise SystemExit(f"error: {args.heldout} has no finished {args.steps}-step run yet")
    print_tables(paper, heldout, parse_seeds(args.seeds), args.steps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
