"""Does VIAS keep what a good critic gives it? The acceptance table of the head start.

    python benchmarks/studies/head_start.py --out runs/head-start --workers 2
        [--set FIELD=VALUE ...]

Trains, on every task, 3 seeds x 10,000 steps (evaluation every 1,000 steps, 30 episodes:
``--eval-episodes``; with 10, one seed's point moves by 0.1 and the 0.05 check reads noise):
TDQN; TDQN+VIS and TDQN+VIAS with the exact planner oracle (``oracle``); TDQN+VIAS with the
oracle with noise 0.05 (``oracle:0.05``); TDQN+VIS and TDQN+VIAS with the embedded language
model (``minilm``). The oracle is a stand-in of known quality, not a language model. The
runs are ordinary sweeps into one folder, seed after seed (all runs of seed 0 first, so an
interrupted benchmark has whole seeds; minilm's runs after the oracle's): a rerun skips the
finished runs and resumes the others. ``--set`` gives every run a config field (as ``vias
sweep --set``), to measure a candidate default before it becomes one.

Printed per task: the mean curve's success at step 0, its lowest point after step 0 and
the largest drop below step 0, the final success (mean +- std over seeds), steps to 0.9
(first evaluation of the mean curve at 0.9) and that over TDQN's. Then the checks:

- VIS and VIAS with ``oracle``: step-0 success >= 0.95, and no evaluation of the mean
  curve more than 0.05 below its step-0 value;
- VIAS with ``oracle:0.05``: final success >= 0.9, and steps to 0.9 at most a third of
  TDQN's (or TDQN never reaching 0.9 in the budget);
- minilm: reported as it is, no check.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vias.cli.sweep import parse_assignment, parse_value
from vias.experiments.analysis import Aggregate, group_runs, ratio_to_tdqn, scan_runs
from vias.experiments.grid import SweepSpec, parse_seeds
from vias.experiments.sweep import run_sweep

EXACT, NOISY, EMBEDDED = "oracle", "oracle:0.05", "minilm"
OVERRIDES = {"eval_every": 1000, "eval_episodes": 30}


# (methods, critic) of each part; TDQN's runs come with the first
PARTS = [
    (["tdqn", "tdqn-vis", "tdqn-vias"], EXACT),
    (["tdqn-vias"], NOISY),
]
EMBEDDED_PART = (["tdqn-vis", "tdqn-vias"], EMBEDDED)
EXACT_PART = (["tdqn-vis", "tdqn-vias"], EXACT)


def sweep_specs(tasks: str, seeds: str, steps: int, with_minilm: bool,
                with_oracle: bool = True, protocol: str = "heldout", only_exact: bool = False,
                vis_share: str | None = None, eval_episodes: int = OVERRIDES["eval_episodes"],
                extra: dict | None = None) -> list[SweepSpec]:
    """One sweep per seed and part, seed-major; the oracle's parts (the checks) first.
    ``only_exact``: VIS and VIAS with the exact oracle alone (the head-start checks);
    ``extra``: more config fields for every run (a candidate default, measured first)."""
    overrides = {**OVERRIDES, "protocol": protocol, "eval_episodes": eval_episodes,
                 **(extra or {})}
    if vis_share:
        overrides["vis_share"] = str(Path(vis_share).resolve())

    def specs(parts):
        return [SweepSpec.create(tasks=tasks, methods=methods, critics=[critic], seeds=[seed],
                                 steps=steps, overrides=overrides)
                for seed in parse_seeds(seeds) for methods, critic in parts]
    if only_exact:
        return specs([EXACT_PART])
    return (specs(PARTS) if with_oracle else []) + (specs([EMBEDDED_PART]) if with_minilm else [])


def _fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _steps(value: float | None) -> str:
    return "never" if value is None else f"{value:,.0f}"


def curve_figures(group: Aggregate) -> dict[str, float | None]:
    start = group.success_at_zero
    later = group.mean[1:] if len(group.mean) > 1 else group.mean
    lowest = float(later.min()) if len(later) else None
    return {
        "start": start,
        "lowest": lowest,
        "drop": None if start is None or lowest is None else max(0.0, start - lowest),
        "final": group.final_mean,
        "final_std": group.final_std,
        "to_0.9": group.steps_to(0.9),
    }


def checks(group: Aggregate, figures: dict, ratio: str) -> list[tuple[str, bool]]:
    out = []
    if group.method in ("tdqn-vis", "tdqn-vias") and group.critic == EXACT:
        out.append(("step-0 success >= 0.95", (figures["start"] or 0) >= 0.95))
        out.append(("never more than 0.05 below step 0",
                    (figures["drop"] or 0) <= 0.05 + 1e-9))
    if group.method == "tdqn-vias" and group.critic == NOISY:
        out.append(("final success >= 0.9", (figures["final"] or 0) >= 0.9 - 1e-9))
        fast = ratio.startswith("<") or (ratio not in ("n/a", "") and float(ratio) <= 1 / 3)
        out.append(("steps to 0.9 <= 1/3 of TDQN's", fast and figures["to_0.9"] is not None))
    return out


def report(root: Path) -> bool:
    scan = scan_runs(root)
    for damaged in scan.damaged:
        print(f"warning: {damaged.line()}")
    groups = group_runs(scan.runs)
    ratios = ratio_to_tdqn(groups)
    header = (f"{'task':<13} {'method':<10} {'critic':<12} {'n':>2} {'step 0':>6} "
              f"{'lowest':>6} {'drop':>5} {'final':>11} {'to 0.9':>7} {'/ TDQN':>7}")
    print(header)
    print("-" * len(header))
    failures, passed = [], 0
    for group in groups:
        figures = curve_figures(group)
        ratio = ratios.get(id(group), "n/a")
        final = f"{_fmt(figures['final'])} +- {_fmt(figures['final_std'])}"
        print(f"{group.task:<13} {group.method:<10} {group.critic or 'none':<12} "
              f"{len(group.runs):>2} {_fmt(figures['start']):>6} {_fmt(figures['lowest']):>6} "
              f"{_fmt(figures['drop']):>5} {final:>11} {_steps(figures['to_0.9']):>7} "
              f"{ratio:>7}")
        for name, ok in checks(group, figures, ratio):
            passed += ok
            if not ok:
                failures.append(f"{group.task} {group.method} [{group.critic}]: {name}")
    print()
    print(f"checks passed: {passed} of {passed + len(failures)}")
    for failure in failures:
        print(f"  FAILED {failure}")
    print("(oracle and oracle:0.05 are the planner, not a language model; minilm is reported "
          "without a check)")
    return not failures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/head-start", help="sweep folder (resumable)")
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--seeds", default="0-2")
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--protocol", choices=("heldout", "paper"), default="heldout",
                        help="the tasks' protocol (default heldout: the table in the README)")
    parser.add_argument("--no-minilm", action="store_true", help="leave the minilm runs out")
    parser.add_argument("--only-minilm", action="store_true", help="only the minilm runs")
    parser.add_argument("--only-exact", action="store_true",
                        help="only VIS and VIAS with the exact oracle (the head-start checks)")
    parser.add_argument("--vis-share", default=None,
                        help="a folder of VIS pre-trainings to share (e.g. another benchmark's "
                        "vis-share with the same tasks, critic, seeds and protocol)")
    parser.add_argument("--eval-episodes", type=int, default=OVERRIDES["eval_episodes"],
                        help="episodes per evaluation (default %(default)s)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="a config field for every run (repeatable), as vias sweep --set")
    parser.add_argument("--report-only", action="store_true", help="print the table only")
    args = parser.parse_args(argv)
    root = Path(args.out)
    if not args.report_only:
        if args.no_minilm and args.only_minilm:
            parser.error("--no-minilm and --only-minilm leave nothing to run")
        for spec in sweep_specs(args.tasks, args.seeds, args.steps, not args.no_minilm,
                                with_oracle=not args.only_minilm, protocol=args.protocol,
                                only_exact=args.only_exact, vis_share=args.vis_share,
                                eval_episodes=args.eval_episodes,
                                extra={name: parse_value(value) for name, value in
                                       map(parse_assignment, args.set)}):
            summary = run_sweep(spec, root, workers=args.workers,
                                progress=lambda event: print(event.line(), flush=True))
            print(summary.line(), flush=True)
    return 0 if report(root) else 1


if __name__ == "__main__":
    sys.exit(main())
