"""Does TDQN+VIAS keep the best of its halves? The acceptance checks of the critic weight.

    python benchmarks/halves_acceptance.py runs/vias-halves [--grid docs/results/paper/data]
        [--seeds 0-9] [--steps 20000]

Reads the runs of the ``vias-halves`` sweep config (TDQN+VIAS beside TDQN+VIS and TDQN+VAS
on today's defaults) and takes TDQN, and TDQN+VAS with minilm, from the committed paper grid
(``--grid``; neither reads a setting that changed since). Per task, over the seeds on which
every arm a check compares has finished, mean normalised AUC, and the checks:

- with ``minilm`` and with ``random``: TDQN+VIAS's AUC >= max(TDQN+VIS, TDQN+VAS) - 0.02 with
  the same critic, and >= TDQN's - 0.02;
- with ``oracle:0.05`` and ``oracle:0.1``: TDQN+VIAS's final success no lower than the grid's
  TDQN+VIAS with that critic, within one test episode per seed (1 / eval_episodes of the
  mean final).

Each comparison says how sure it is: the mean per-seed difference (seed s against seed s),
its 95% bootstrap interval and on how many seeds the first arm is ahead / behind. A second
table puts the level control ``constant:0.25`` (minilm's mean answer, no ranking) beside
minilm for TDQN+VAS and TDQN+VIAS: the share of each gain over TDQN that the level alone
gives. A cell with fewer seeds than asked says so; a check with no complete seed is "-".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from vias.experiments.analysis import Run, load_runs, normalised_auc
from vias.experiments.grid import parse_seeds
from vias.home.tasks import TASKS

sys.path.insert(0, str(Path(__file__).resolve().parent))
from grid_acceptance import CSV_RESOLUTION, by_cell, paired_difference

TOLERANCE = 0.02
LEVEL = "constant:0.25"
FROM_GRID = {("tdqn", None), ("tdqn-vas", "minilm")}  # cells the change does not touch
ORACLES = ("oracle:0.05", "oracle:0.1")

Cells = dict[tuple[str, str, str | None], dict[int, Run]]


def complete_seeds(cells: list[dict[int, Run]], seeds: list[int]) -> list[int]:
    return [s for s in seeds if all(s in cell for cell in cells)]


def aucs(cell: dict[int, Run], seeds: list[int]) -> np.ndarray:
    return np.array([normalised_auc(cell[s].steps, cell[s].success) for s in seeds])


def finals(cell: dict[int, Run], seeds: list[int]) -> np.ndarray:
    return np.array([float(cell[s].success[-1]) for s in seeds])


def halves_rows(halves: Cells, grid: Cells, seeds: list[int]) -> list[str]:
    lines = ["| task | critic | seeds | TDQN | VIS | VAS | VIAS | VIAS - best half "
             "[95%] | VIAS - TDQN [95%] | checks |", "|---|---|---|---|---|---|---|---|---|---|"]
    for task in TASKS:
        tdqn = grid.get((task, "tdqn", None), {})
        for critic in ("minilm", "random"):
            vis = halves.get((task, "tdqn-vis", critic), {})
            vas = (grid if ("tdqn-vas", critic) in FROM_GRID else halves).get(
                (task, "tdqn-vas", critic), {})
            vias = halves.get((task, "tdqn-vias", critic), {})
            common = complete_seeds([tdqn, vis, vas, vias], seeds)
            if not common:
                lines.append(f"| {task} | {critic} | 0 | | | | | - | - | - |")
                continue
            auc = {name: aucs(cell, common) for name, cell in
                   (("tdqn", tdqn), ("vis", vis), ("vas", vas), ("vias", vias))}
            best = "vis" if auc["vis"].mean() >= auc["vas"].mean() else "vas"
            keeps = auc["vias"].mean() >= auc[best].mean() - TOLERANCE
            no_harm = auc["vias"].mean() >= auc["tdqn"].mean() - TOLERANCE
            checks = (f"{'pass' if keeps else 'FAIL'} halves, "
                      f"{'pass' if no_harm else 'FAIL'} TDQN")
            lines.append(
                f"| {task} | {critic} | {len(common)}"
                + "".join(f" | {auc[name].mean():.2f}" for name in ("tdqn", "vis", "vas", "vias"))
                + f" | {paired_difference(auc['vias'], auc[best])} ({best.upper()})"
                + f" | {paired_difference(auc['vias'], auc['tdqn'])} | {checks} |")
    return lines


def oracle_rows(halves: Cells, grid: Cells, seeds: list[int]) -> list[str]:
    lines = ["| task | critic | seeds | grid's VIAS final | VIAS final | difference | "
             "tolerance | check |", "|---|---|---|---|---|---|---|---|"]
    for task in TASKS:
        for critic in ORACLES:
            before = grid.get((task, "tdqn-vias", critic), {})
            now = halves.get((task, "tdqn-vias", critic), {})
            common = complete_seeds([before, now], seeds)
            if not common:
                lines.append(f"| {task} | {critic} | 0 | | | | | - |")
                continue
            episodes = now[common[0]].config.eval_episodes
            old, new = finals(before, common).mean(), finals(now, common).mean()
            tolerance = 1.0 / episodes
            ok = new >= old - tolerance - CSV_RESOLUTION
            lines.append(f"| {task} | {critic} | {len(common)} | {old:.2f} | {new:.2f} | "
                         f"{new - old:+.3f} | {tolerance:.3f} | {'pass' if ok else 'FAIL'} |")
    return lines


def level_rows(halves: Cells, grid: Cells, seeds: list[int]) -> list[str]:
    lines = ["| task | method | seeds | TDQN | minilm | constant:0.25 | level's share of "
             "minilm's gain |", "|---|---|---|---|---|---|---|"]
    for task in TASKS:
        tdqn = grid.get((task, "tdqn", None), {})
        for method in ("tdqn-vas", "tdqn-vias"):
            minilm = (grid if (method, "minilm") in FROM_GRID else halves).get(
                (task, method, "minilm"), {})
            level = halves.get((task, method, LEVEL), {})
            common = complete_seeds([tdqn, minilm, level], seeds)
            if not common:
                lines.append(f"| {task} | {method} | 0 | | | | |")
                continue
            base = aucs(tdqn, common).mean()
            gain, level_gain = aucs(minilm, common).mean() - base, aucs(level, common).mean() - base
            share = f"{level_gain / gain:.0%}" if abs(gain) > 0.01 else "- (no gain)"
            lines.append(f"| {task} | {method} | {len(common)} | {base:.2f} | "
                         f"{base + gain:.2f} | {base + level_gain:.2f} | {share} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("halves", help="the runs of `vias sweep --config vias-halves`")
    parser.add_argument("--grid", default="docs/results/paper/data",
                        help="the committed paper grid (TDQN, VAS with minilm, the oracles)")
    parser.add_argument("--seeds", default="0-9")
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args(argv)
    for folder in (args.halves, args.grid):
        if not Path(folder).is_dir():
            parser.error(f"{folder} is not a folder of runs")
    seeds = parse_seeds(args.seeds)
    halves = by_cell(load_runs(args.halves), args.steps)
    grid = by_cell(load_runs(args.grid), args.steps)
    print("TDQN+VIAS against its halves (mean AUC over the seeds every arm has finished):\n")
    print("\n".join(halves_rows(halves, grid, seeds)))
    print("\nTDQN+VIAS with the oracles against the committed grid's:\n")
    print("\n".join(oracle_rows(halves, grid, seeds)))
    print("\nThe level control (mean AUC):\n")
    print("\n".join(level_rows(halves, grid, seeds)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
