"""The paper grid's acceptance checks, read from a grid of finished runs (`vias reproduce`).

    python benchmarks/grid_acceptance.py docs/results/paper/data [--seeds 0-2] [--steps 20000]

For each task and critic of TDQN+VIAS (minilm, random and the oracles), over the seeds given
that have a finished run of every method the checks need (TDQN and TDQN+VIAS; for an oracle
LLM-greedy with the same critic too): mean normalised AUC and final success of TDQN+VIAS,
TDQN's AUC, LLM-greedy's success, and the checks:

- ``oracle:0.05``: final >= 0.95, or >= LLM-greedy + 0.05;
- ``oracle:0.1``: final >= 0.9 and >= LLM-greedy + 0.05 (or >= 0.95);
- any oracle: AUC >= TDQN's;
- ``random``: AUC >= TDQN's - 0.05;
- ``minilm``: AUC >= TDQN's - 0.05 (no harm from a bad critic) and >= TDQN's (a gain from a
  language model).

The checks compare means; the column "VIAS - TDQN AUC" says how sure each comparison is: the
mean of the per-seed differences (seed s of TDQN+VIAS against seed s of TDQN), the 95%
bootstrap interval of that mean (seeds resampled), and on how many seeds VIAS is ahead /
behind. A cell with fewer seeds than asked says so; nothing is checked where no seed is
complete. A second table gives the paper's five methods with minilm side by side: mean AUC
over the seeds given where all five have finished.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from vias.experiments.analysis import Run, bootstrap_band, load_runs, normalised_auc
from vias.experiments.grid import parse_seeds
from vias.home.tasks import TASKS


def by_cell(runs: list[Run], steps: int) -> dict[tuple, dict[int, Run]]:
    cells: dict[tuple, dict[int, Run]] = {}
    for run in runs:
        if run.finished and (run.config.method == "llm-greedy" or run.config.steps == steps):
            key = (run.config.task, run.config.method, run.critic)
            cells.setdefault(key, {})[run.config.seed] = run
    return cells


def paired_difference(vias_aucs: list[float], tdqn_aucs: list[float]) -> str:
    """'mean [low, high], a+ b-': the mean per-seed AUC difference, its 95% bootstrap
    interval, and the seeds on which VIAS is ahead (a) and behind (b) by more than 0.005."""
    differences = np.asarray(vias_aucs) - np.asarray(tdqn_aucs)
    mean, low, high = (float(v[0]) for v in bootstrap_band(differences))
    ahead, behind = int((differences > 0.005).sum()), int((differences < -0.005).sum())
    return f"{mean:+.3f} [{low:+.3f}, {high:+.3f}], {ahead}+ {behind}-"


# metrics.csv keeps 6 decimals, so a mean of k/30 success rates that is exactly a bar in
# counts (243 of 270 episodes = 0.9) reads a few 1e-7 below it.
CSV_RESOLUTION = 1e-6


def at_least(value: float, bar: float) -> bool:
    return value >= bar - CSV_RESOLUTION


def checks(critic: str, final: float, auc: float, tdqn_auc: float, greedy: float) -> list[str]:
    """(name, passed) of each check that applies to ``critic``, as 'name ok' / 'name FAIL'."""
    beats_greedy = at_least(final, 0.95) or at_least(final, greedy + 0.05)
    named: list[tuple[str, bool]] = []
    if critic == "oracle:0.05":
        named.append(("final >= 0.95 or greedy + 0.05", beats_greedy))
    elif critic == "oracle:0.1":
        named += [("final >= 0.9", at_least(final, 0.9)), ("final >= greedy + 0.05", beats_greedy)]
    elif critic.startswith("oracle"):
        named.append(("final >= greedy + 0.05", beats_greedy))
    if critic.startswith("oracle"):
        named.append(("AUC >= TDQN", at_least(auc, tdqn_auc)))
    elif critic == "random":
        named.append(("AUC >= TDQN - 0.05", at_least(auc, tdqn_auc - 0.05)))
    elif critic == "minilm":
        named += [("AUC >= TDQN - 0.05", at_least(auc, tdqn_auc - 0.05)),
                  ("AUC >= TDQN", at_least(auc, tdqn_auc))]
    return [f"{name} {'ok' if ok else 'FAIL'}" for name, ok in named]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("grid", type=Path, help="a folder of runs (docs/results/paper/data)")
    parser.add_argument("--seeds", default="0-2")
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args(argv)
    if not args.grid.is_dir():
        raise SystemExit(f"error: {args.grid} is not a folder of runs")
    seeds = parse_seeds(args.seeds)
    cells = by_cell(load_runs(args.grid), args.steps)
    critics = sorted({c for (_, method, c) in cells if method == "tdqn-vias"},
                     key=lambda c: (not c.startswith("oracle"), c))
    print(f"TDQN+VIAS against TDQN and LLM-greedy, {args.steps} steps, seeds {args.seeds} where "
          "every method of the row has finished; mean over those seeds.\n")
    print("| task | critic | seeds | VIAS AUC | VIAS final | TDQN AUC | VIAS - TDQN AUC | "
          "LLM-greedy | checks |")
    print("|---|---|---|---|---|---|---|---|---|")
    for critic in critics:
        for task in TASKS:
            vias = cells.get((task, "tdqn-vias", critic), {})
            tdqn = cells.get((task, "tdqn", None), {})
            greedy = cells.get((task, "llm-greedy", critic), {})
            oracle = critic.startswith("oracle")
            common = [s for s in seeds
                      if s in vias and s in tdqn and (s in greedy or not oracle)]
            if not common:
                continue
            vias_aucs = [normalised_auc(vias[s].steps, vias[s].success) for s in common]
            tdqn_aucs = [normalised_auc(tdqn[s].steps, tdqn[s].success) for s in common]
            auc, tdqn_auc = float(np.mean(vias_aucs)), float(np.mean(tdqn_aucs))
            final = np.mean([vias[s].success[-1] for s in common])
            known = [greedy[s].success[-1] for s in common if s in greedy]
            greedy_success = float(np.mean(known)) if known else float("nan")
            shown = ",".join(map(str, common))
            if len(common) < len(seeds):
                shown += f" (of {len(seeds)})"
            greedy_cell = f"{greedy_success:.2f}" if known else "—"
            print(f"| {task} | {critic} | {shown} | {auc:.2f} | {final:.2f} | {tdqn_auc:.2f} | "
                  f"{paired_difference(vias_aucs, tdqn_aucs)} | {greedy_cell} | "
                  f"{'; '.join(checks(critic, final, auc, tdqn_auc, greedy_success))} |")
    print_paper_methods(cells, seeds, args.seeds)
    return 0


PAPER_CELLS = (("tdqn", None), ("tdqn-rs", "minilm"), ("tdqn-vis", "minilm"),
               ("tdqn-vas", "minilm"), ("tdqn-vias", "minilm"))


def print_paper_methods(cells: dict[tuple, dict[int, Run]], seeds: list[int], shown: str
                        ) -> None:
    """Mean AUC of the paper's five methods (minilm) per task, over their common seeds."""
    print(f"\nThe paper's methods with minilm, mean AUC over the seeds of {shown} where all five "
          "have finished.\n")
    print("| task | seeds | " + " | ".join(m for m, _ in PAPER_CELLS) + " |")
    print("|---|---|" + "---|" * len(PAPER_CELLS))
    for task in TASKS:
        runs = [cells.get((task, method, critic), {}) for method, critic in PAPER_CELLS]
        common = [s for s in seeds if all(s in cell for cell in runs)]
        if not common:
            continue
        aucs = [np.mean([normalised_auc(cell[s].steps, cell[s].success) for s in common])
                for cell in runs]
        print(f"| {task} | {','.join(map(str, common))} | "
              + " | ".join(f"{a:.2f}" for a in aucs) + " |")


if __name__ == "__main__":
    sys.exit(main())
