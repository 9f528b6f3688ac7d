"""Why does TDQN+VIAS trail its own half TDQN+VAS with a language-model critic? An ablation.

    python benchmarks/vias_ablation.py --out runs/vias-ablation [--seeds 0-2] [--tasks all]
        [--arms all] [--steps 20000] [--quick] [--workers 1] [--report-only DIR ...]

Every arm is one change from the defaults the ablation was designed on (``BASE``: the
consistency trust and VIS's fit shrunk towards the fresh network, the defaults until the
evidence trust) of TDQN+VIAS with minilm (or a reference method beside it); the arm
``evidence`` is today's default, which the ablation led to. Each runs on every task and seed
under the paper protocol with the grid's evaluation (every 1,000 steps, 30 test episodes),
each arm a ``vias sweep`` of its own under ``OUT/ARM/``, at the paper grid's TD batch (64).
An arm whose runs a committed grid already holds at exactly those settings (``COMMITTED``:
TDQN, VIS, VAS and VIAS with minilm on the base in the paper grid, ``evidence`` in the
``vias-halves`` grid, ``init-only-critic-prior`` in the critic-level arm) is read from that
light copy rather than run again, each of its configs checked against the arm's own.
Seeds run in order (every arm's
seed 0 before any seed 1), so a stopped ablation has whole seeds; a rerun skips the finished
runs and resumes the others. The table gives per arm and task the mean normalised AUC over
the finished seeds (the final success in brackets) and how many seeds it holds. ``--quick``
runs the arms on the main job's settings instead (``vias reproduce --quick``: Setup Table,
6,000 steps, 10 test episodes every 500 steps, its smaller VIS collection), a few CPU
minutes per run. ``--report-only`` prints the table of run folders already made (a light
copy, ``vias report --keep-data``) and trains nothing.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

from vias.experiments.analysis import Run, load_runs, normalised_auc, read_run
from vias.experiments.grid import RunSpec, build_config, coerce_field, parse_seeds, parse_tasks
from vias.experiments.reproduce import QUICK_OVERRIDES, QUICK_STEPS
from vias.home.tasks import TASKS

# The level control: minilm's mean answer over the tasks' test states is 0.24-0.27
# (`python benchmarks/critic_levels.py`), so constant:0.25 answers at minilm's level and
# ranks nothing.
LEVEL = "constant:0.25"

# The defaults the arms are one change from: those of when the ablation was designed (the
# committed light copies ran on them), spelled out so that an arm stays what it ran as.
BASE = ("critic_trust=consistency", "vis_prior=network")

# arm -> (method, critic, overrides over BASE): each VIAS arm differs from `vias` in one
# setting, but
# for three pairs: the trust measured by the critic's agreement with the returns, the trust
# switched off whole (the paper's VIAS) and the two settings that each lifted VIAS with
# minilm alone, together.
ARMS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "tdqn": ("tdqn", "minilm", ()),  # the critic is not read
    "vias": ("tdqn-vias", "minilm", ()),
    "agreement": ("tdqn-vias", "minilm", ("critic_trust=agreement",
                                          "vis_trust_measure=agreement")),
    "vas": ("tdqn-vas", "minilm", ()),
    "trust-off": ("tdqn-vias", "minilm", ("critic_trust=constant", "vis_trust=false")),
    "init-only-critic-prior": ("tdqn-vias", "minilm", ("critic_trust=consistency-init",
                                                        "vis_prior=critic")),
    "vis": ("tdqn-vis", "minilm", ()),
    "trust-whole": ("tdqn-vias", "minilm", ("critic_trust=constant",)),
    "trust-init-only": ("tdqn-vias", "minilm", ("critic_trust=consistency-init",)),
    "trust-per-state": ("tdqn-vias", "minilm", ("critic_trust=constant", "critic_decay=visits")),
    "vis-shrink-none": ("tdqn-vias", "minilm", ("vis_trust=false",)),
    "vis-shrink-critic": ("tdqn-vias", "minilm", ("vis_prior=critic",)),
    "vas-taken": ("tdqn-vias", "minilm", ("vas_actions=taken",)),
    "vias-level": ("tdqn-vias", LEVEL, ()),
    "vas-level": ("tdqn-vas", LEVEL, ()),
    # today's default: the critic's level kept, VAS weighed by the agreement, D_init by the
    # residual
    "evidence": ("tdqn-vias", "minilm", ("critic_trust=evidence", "vis_prior=critic")),
}
# the paper grid's evaluation and TD batch, so that the grids' cells are arms of their own
EVALUATION = ("eval_every=1000", "eval_episodes=30", "protocol=paper", "batch_size=64")
RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
# arm -> the light copy that holds its 20,000-step runs (a config that is not the arm's own
# is an error, not a silent stand-in)
COMMITTED: dict[str, Path] = {
    **{arm: RESULTS / "paper" / "data" for arm in ("tdqn", "vias", "vis", "vas")},
    "evidence": RESULTS / "vias-halves" / "data",
    "init-only-critic-prior": RESULTS / "vias-ablation" / "critic-level-20k" / "data",
}
QUICK_SETTINGS = (*(f"{key}={value}" for key, value in QUICK_OVERRIDES.items()), "protocol=paper")


def arm_settings(arm: str, settings: tuple[str, ...] = EVALUATION) -> tuple[str, ...]:
    """The arm's ``--set`` values in order: the evaluation, the base's settings the arm does
    not change, then its changes."""
    overrides = ARMS[arm][2]
    changed = {setting.split("=")[0] for setting in overrides}
    base = tuple(setting for setting in BASE if setting.split("=")[0] not in changed)
    return (*settings, *base, *overrides)


def sweep_command(arm: str, seed: int, tasks: str, steps: int, out: Path,
                  workers: int, settings: tuple[str, ...] = EVALUATION) -> list[str]:
    method, critic, _ = ARMS[arm]
    command = [sys.executable, "-m", "vias", "sweep", "--tasks", tasks, "--methods", method,
               "--critics", critic, "--seeds", str(seed), "--steps", str(steps),
               "--out", str(out), "--name", arm, "--workers", str(workers), "--quiet"]
    for setting in arm_settings(arm, settings):
        command += ["--set", setting]
    return command


def arm_run(arm: str, task: str, seed: int, steps: int) -> RunSpec:
    """The run the arm's sweep makes of ``task`` and ``seed`` (its folder and config)."""
    method, critic, _ = ARMS[arm]
    pairs = (setting.split("=", 1) for setting in arm_settings(arm))
    config = build_config(task, method, critic, seed, steps,
                          {name: coerce_field(name, value) for name, value in pairs})
    return RunSpec(task, method, critic if config.uses_critic else None, seed, (), False,
                   config)


def committed_runs(arm: str, tasks: list[str], seeds: list[int], steps: int) -> list[Run]:
    """The arm's finished runs in its committed light copy (``COMMITTED``), each checked to
    be the run the arm's sweep would make; a task or seed the copy lacks is left out."""
    root = COMMITTED[arm]
    runs = []
    for task in tasks:
        for seed in seeds:
            spec = arm_run(arm, task, seed, steps)
            folder = root / spec.path
            if not (folder / "config.json").exists():
                continue
            run = read_run(folder, root)
            if run.config.identity() != spec.config.identity():
                raise SystemExit(f"{folder}: its config is not arm {arm!r}'s; run the arm "
                                 "instead (drop it from COMMITTED)")
            if run.finished:
                runs.append(run)
    return runs


def table(roots: list[Path], arms: list[str], committed: dict[str, list[Run]] | None = None,
          ) -> list[str]:
    """Markdown rows: per arm and task, mean AUC (mean final) over finished seeds [n]; an arm
    in ``committed`` reads those runs (marked ``*``) where the roots hold none of its own."""
    committed = committed or {}
    lines = ["| arm | change | " + " | ".join(TASKS) + " |",
             "|---|---|" + "---|" * len(TASKS)]
    for arm in arms:
        runs = [run for root in roots if (root / arm).is_dir()
                for run in load_runs(root / arm) if run.finished]
        mark = ""
        if not runs and committed.get(arm):
            runs, mark = committed[arm], "*"
        cells = []
        for task in TASKS:
            mine = [run for run in runs if run.config.task == task]
            if not mine:
                cells.append("")
                continue
            aucs = [normalised_auc(run.steps, run.success) for run in mine]
            finals = [float(run.success[-1]) for run in mine]
            cells.append(f"{np.mean(aucs):.2f} ({np.mean(finals):.2f}) [{len(mine)}]")
        method, critic, overrides = ARMS[arm]
        change = ", ".join(overrides) or "(the base)"
        lines.append(f"| {arm}{mark} | {method} {critic}, {change} | " + " | ".join(cells) + " |")
    if any(committed.get(arm) for arm in arms):
        lines.append("")
        lines.append("\\* read from the committed grids: " + "; ".join(
            f"{arm} {COMMITTED[arm].relative_to(RESULTS.parents[1]).as_posix()}"
            for arm in arms if committed.get(arm)))
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/vias-ablation")
    parser.add_argument("--seeds", default="0-2")
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--arms", default="all", help="'all' or a comma list of " +
                        ", ".join(ARMS))
    parser.add_argument("--steps", type=int, help="default: 20000, 6000 with --quick")
    parser.add_argument("--quick", action="store_true",
                        help="the main job's settings (Setup Table, 6,000 steps) instead of "
                        "the paper's")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--report-only", nargs="*", metavar="DIR",
                        help="print the table of these folders (default: --out), train nothing")
    args = parser.parse_args()
    arms = list(ARMS) if args.arms == "all" else [a.strip() for a in args.arms.split(",")]
    unknown = [arm for arm in arms if arm not in ARMS]
    if unknown:
        parser.error(f"unknown arm(s) {unknown}; known: {', '.join(ARMS)}")
    out = Path(args.out)
    steps = args.steps or (QUICK_STEPS if args.quick else 20000)
    tasks = "setup-table" if args.quick and args.tasks == "all" else args.tasks
    settings = QUICK_SETTINGS if args.quick else EVALUATION
    seeds = parse_seeds(args.seeds)
    # the committed grids' cells are the paper's settings' arms, not the main job's
    committed = {} if args.quick else {
        arm: committed_runs(arm, parse_tasks(tasks), seeds, steps)
        for arm in arms if arm in COMMITTED}
    if args.report_only is not None:
        print("\n".join(table([Path(d) for d in args.report_only] or [out], arms, committed)))
        return
    for seed in seeds:
        for arm in arms:
            if arm in committed:
                continue
            print(f"[seed {seed}] {arm}", flush=True)
            subprocess.run(sweep_command(arm, seed, tasks, steps, out, args.workers, settings),
                           check=False)
            print("\n".join(table([out], arms, committed)), flush=True)


if __name__ == "__main__":
    main()
