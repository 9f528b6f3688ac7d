"""Does TD overrule an imperfect critic where the agent has its own evidence? Options compared.

    python benchmarks/studies/critic_weight.py --out runs/critic-weight --workers 2
        [--sigmas 0.1,0.2] [--seeds 0] [--steps 6000] [--options constant,visits-8,...]
        [--tasks all] [--report-only]

TDQN+VIAS with the planner oracle at noise SIGMA (a critic of known quality, not a language
model), one run per option of how the critic's weight in training (VAS's lambda and Eq. 3 on
D_init) falls: ``constant`` (today's), ``visits-N`` (n0 = N: each pair's weight
n0 / (n0 + n(o, a))), ``schedule-H`` (halving every H steps). Beside them, with the same
budget: TDQN, and LLM-greedy with each critic (what the critic alone achieves). Evaluation
every 1,000 steps, 30 episodes. The runs of one task, critic and seed share one VIS. Sweeps are
seed-major and resumable. Printed per task and critic: final success and normalised AUC (mean
over seeds) of every option and of the references, as a Markdown table.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

from vias.experiments.analysis import load_runs, normalised_auc
from vias.experiments.grid import SweepSpec, parse_seeds
from vias.experiments.sweep import run_sweep
from vias.home.tasks import TASKS

OVERRIDES = {"eval_every": 1000, "eval_episodes": 30}
DEFAULT_OPTIONS = ("constant", "visits-2", "visits-8", "visits-8+notrust", "schedule-2000")


def option_overrides(option: str) -> dict[str, object]:
    """``constant`` / ``visits-N`` / ``schedule-H``, each with an optional ``+notrust`` (the
    critic trust off: ``critic_trust = "constant"``) -> the AgentConfig fields it sets."""
    kind, _, suffix = option.partition("+")
    if suffix not in ("", "notrust"):
        raise ValueError(f"unknown suffix {suffix!r} of {option!r}: only +notrust")
    extra = {"critic_trust": "constant"} if suffix else {}
    if kind == "constant":
        return {"critic_decay": "constant", **extra}
    match = re.fullmatch(r"(visits|schedule)-(\d+(?:\.\d+)?)", kind)
    if not match:
        raise ValueError(f"unknown option {option!r}: use constant, visits-N or schedule-H "
                         "(+notrust)")
    if match[1] == "visits":
        return {"critic_decay": "visits", "prior_visits": float(match[2]), **extra}
    return {"critic_decay": "schedule", "critic_half_life": int(float(match[2])), **extra}


def specs(options, sigmas, tasks: str, seeds: str, steps: int, protocol: str,
          share: Path) -> list[SweepSpec]:
    critics = [f"oracle:{s}" for s in sigmas]
    common = {**OVERRIDES, "protocol": protocol, "vis_share": str(share)}
    out = []
    for seed in parse_seeds(seeds):
        out.append(SweepSpec.create(tasks=tasks, methods=["tdqn", "llm-greedy"], critics=critics,
                                    seeds=[seed], steps=steps, name="references",
                                    overrides=common))
        out += [SweepSpec.create(tasks=tasks, methods=["tdqn-vias"], critics=critics,
                                 seeds=[seed], steps=steps, name=option.replace("+", "_"),
                                 overrides={**common, **option_overrides(option)})
                for option in options]
    return out


def figures(root: Path) -> dict[tuple[str, str, str | None], tuple[float, float, int]]:
    """(task, method, critic) -> (mean final success, mean AUC, seeds)."""
    found: dict[tuple, list[tuple[float, float]]] = {}
    for run in load_runs(root):
        if run.finished and len(run.success):
            key = (run.config.task, run.config.method, run.critic)
            found.setdefault(key, []).append(
                (float(run.success[-1]), normalised_auc(run.steps, run.success)))
    return {key: (float(np.mean([v[0] for v in vals])), float(np.mean([v[1] for v in vals])),
                  len(vals)) for key, vals in found.items()}


def report(root: Path, options, sigmas) -> None:
    references = figures(root / "references")
    per_option = {option: figures(root / option.replace("+", "_")) for option in options}
    print("final success / AUC (mean over seeds; n = seeds)")
    print("| task | critic | TDQN | LLM-greedy | " + " | ".join(options) + " |")
    print("|---|---|---|---|" + "---|" * len(options))
    for task in TASKS:
        for sigma in sigmas:
            critic = f"oracle:{sigma}"
            cells = []
            tdqn = references.get((task, "tdqn", None))
            greedy = references.get((task, "llm-greedy", critic))
            for value in (tdqn, greedy):
                cells.append("-" if value is None else f"{value[0]:.2f} / {value[1]:.2f} "
                             f"(n={value[2]})")
            for option in options:
                value = per_option[option].get((task, "tdqn-vias", critic))
                cells.append("-" if value is None else f"{value[0]:.2f} / {value[1]:.2f} "
                             f"(n={value[2]})")
            print(f"| {task} | {critic} | " + " | ".join(cells) + " |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/critic-weight", help="sweep folder (resumable)")
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--sigmas", default="0.1,0.2")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--steps", type=int, default=6000)
    parser.add_argument("--options", default=",".join(DEFAULT_OPTIONS))
    parser.add_argument("--protocol", choices=("paper", "heldout"), default="paper")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--report-only", action="store_true")
    args = parser.parse_args(argv)
    options = [o.strip() for o in args.options.split(",") if o.strip()]
    sigmas = [s.strip() for s in args.sigmas.split(",") if s.strip()]
    try:
        for option in options:
            option_overrides(option)
    except ValueError as error:
        parser.error(str(error))
    root = Path(args.out)
    if not args.report_only:
        for spec in specs(options, sigmas, args.tasks, args.seeds, args.steps, args.protocol,
                          (root / "vis-share").resolve()):
            summary = run_sweep(spec, root, workers=args.workers,
                                progress=lambda event: print(event.line(), flush=True))
            print(summary.line(), flush=True)
    report(root, options, sigmas)
    return 0


if __name__ == "__main__":
    sys.exit(main())
