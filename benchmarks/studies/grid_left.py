"""How much of a 10-seed grid is left, read from the grid's own finished runs.

    python benchmarks/studies/grid_left.py runs/paper14 [--cores 2] [--seeds 0-9]
    python benchmarks/studies/grid_left.py runs/heldout --config heldout

Every run of the grid (`vias reproduce`'s, `vias.experiments.reproduce.full_plan`; with
``--config``, the runs of that sweep file or shipped config) that has a
`result.json` under the folder gives its CPU seconds (`cpu_seconds`, per phase); a run that
has not finished is taken to cost the median of its cell's finished runs (task, method,
critic), else of its method's. Prints, per method, the median CPU seconds of a finished run
and of its TD updates, then the CPU hours left and the hours on ``--cores`` workers that
share the work evenly, and what the whole grid costs (finished runs as they ran, plus the
estimate of what is left).

The runs of one cell may have run on different machines (the committed grids ran on
several): compare phases of runs made on one machine only.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path

from vias.experiments.grid import SweepError, expand_parts, load_sweep_parts, parse_seeds
from vias.experiments.reproduce import full_plan


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, help="the grid's folder (vias reproduce --out)")
    parser.add_argument("--cores", type=int, default=2, help="workers sharing the work")
    parser.add_argument("--seeds", default="0-9", help="the seeds counted (default 0-9)")
    parser.add_argument("--config", help="the grid of a sweep file or shipped config "
                        "(default: vias reproduce's)")
    args = parser.parse_args(argv)
    if not args.runs.is_dir():
        parser.error(f"{args.runs} is not a folder: give the grid's runs folder")
    seeds = set(parse_seeds(args.seeds))

    try:
        planned = (expand_parts(load_sweep_parts(args.config)) if args.config
                   else full_plan().runs())
    except SweepError as error:
        parser.error(str(error))
    runs = [run for run in planned if run.config.seed in seeds]
    cost: dict[str, dict[str, float]] = {}
    for run in runs:
        result = args.runs / run.path / "result.json"
        if result.is_file():
            cost[run.path] = json.loads(result.read_text())["cpu_seconds"]

    def cell(run) -> tuple:
        return (run.config.task, run.config.method, run.config.critic)

    by_cell, by_method = defaultdict(list), defaultdict(list)
    for run in runs:
        if run.path in cost:
            total = sum(cost[run.path].values())
            by_cell[cell(run)].append(total)
            by_method[run.config.method].append((total, cost[run.path].get("td_updates", 0.0)))

    print(f"{len(cost)} of {len(runs)} runs of the grid finished (seeds {args.seeds})")
    print(f"{'method':<12} {'finished':>8} {'CPU s a run':>12} {'of it TD updates':>17}")
    for method, figures in sorted(by_method.items()):
        print(f"{method:<12} {len(figures):>8} {statistics.median(f[0] for f in figures):>12.0f} "
              f"{statistics.median(f[1] for f in figures):>17.0f}")

    left, unknown = 0.0, []
    for run in runs:
        if run.path in cost:
            continue
        same = by_cell.get(cell(run)) or [f[0] for f in by_method.get(run.config.method, [])]
        if same:
            left += statistics.median(same)
        else:
            unknown.append(run.path)
    print(f"left: {len(runs) - len(cost)} runs, about {left / 3600:.1f} CPU hours, "
          f"{left / 3600 / args.cores:.1f} hours on {args.cores} cores")
    spent = sum(sum(phases.values()) for phases in cost.values())
    print(f"the whole grid: {spent / 3600:.1f} CPU hours finished + {left / 3600:.1f} left = "
          f"{(spent + left) / 3600:.1f} CPU hours, {(spent + left) / 3600 / args.cores:.1f} "
          f"hours on {args.cores} cores")
    if unknown:
        print(f"no finished run to estimate {len(unknown)} of them from (first: {unknown[0]})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
