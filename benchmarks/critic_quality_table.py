"""TDQN+VIAS over critic quality: the planner oracle at noise SIGMA, TDQN and LLM-greedy beside.

    python benchmarks/critic_quality_table.py RUNS_DIR [RUNS_DIR ...] [--sigmas 0.05,0.1,0.2,0.3]
        [--seeds 0-2] [--steps 20000] [--plot OUT_DIR]

Reads finished runs of ``vias sweep`` folders (the grid's, and a sweep of the other SIGMAs
with the grid's settings), keeps those of the paper protocol with ``--steps`` steps and the
given seeds, and prints, per task and critic, the mean over seeds of the final success and
the normalised AUC of TDQN, of LLM-greedy with that critic (what the critic alone achieves)
and of TDQN+VIAS, with the critic-quality checks: VIAS ends >= LLM-greedy + 0.05 (or
>= 0.95), its AUC is not below TDQN's, and with oracle:0.1 it ends >= 0.9. ``--plot`` writes
the critic-quality curve of every task (final success against SIGMA) as PNG and SVG.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vias.experiments.analysis import Run, load_runs, normalised_auc
from vias.experiments.grid import parse_seeds
from vias.home.tasks import TASKS


@dataclass(frozen=True)
class Cell:
    finals: tuple[float, ...]
    aucs: tuple[float, ...]

    @property
    def final(self) -> float:
        return float(np.mean(self.finals))

    @property
    def auc(self) -> float:
        return float(np.mean(self.aucs))

    def text(self) -> str:
        return f"{self.final:.2f} / {self.auc:.2f} ({len(self.finals)})"


def cells(roots: list[Path], seeds: set[int], steps: int) -> dict[tuple, Cell]:
    """(task, method, critic) -> the finished runs' final successes and AUCs, one per seed."""
    per_seed: dict[tuple, dict[int, tuple[float, float]]] = {}
    for root in roots:
        for run in load_runs(root):
            if not _counts(run, seeds, steps):
                continue
            key = (run.config.task, run.config.method, run.critic)
            per_seed.setdefault(key, {})[run.config.seed] = (
                float(run.success[-1]), normalised_auc(run.steps, run.success))
    return {key: Cell(tuple(v[0] for _, v in sorted(runs.items())),
                      tuple(v[1] for _, v in sorted(runs.items())))
            for key, runs in per_seed.items()}


def _counts(run: Run, seeds: set[int], steps: int) -> bool:
    config = run.config
    return (run.finished and len(run.success) > 0 and config.seed in seeds
            and config.steps == steps and config.protocol == "paper")


def checks(sigma: str, tdqn: Cell | None, greedy: Cell | None, vias: Cell) -> list[str]:
    """The critic-quality checks of one task and critic: what holds (ok) and what does not
    (FAIL)."""
    out = []
    if greedy is not None:
        bar = min(greedy.final + 0.05, 0.95)
        out.append(f"end >= {bar:.2f}: {'ok' if vias.final >= bar - 1e-9 else 'FAIL'}")
    if tdqn is not None:
        out.append(f"AUC >= TDQN: {'ok' if vias.auc >= tdqn.auc - 1e-9 else 'FAIL'}")
    if float(sigma) == 0.1:
        out.append(f"end >= 0.90: {'ok' if vias.final >= 0.9 - 1e-9 else 'FAIL'}")
    return out


def table(found: dict[tuple, Cell], sigmas: list[str]) -> list[str]:
    lines = ["final success / normalised AUC (seeds), mean over seeds",
             "| task | critic | TDQN | LLM-greedy | TDQN+VIAS | checks |",
             "|---|---|---|---|---|---|"]
    for task in TASKS:
        tdqn = found.get((task, "tdqn", None))
        for sigma in sigmas:
            critic = f"oracle:{sigma}"
            greedy = found.get((task, "llm-greedy", critic))
            vias = found.get((task, "tdqn-vias", critic))
            verdict = "; ".join(checks(sigma, tdqn, greedy, vias)) if vias else "-"
            lines.append(f"| {task} | {critic} | {tdqn.text() if tdqn else '-'} | "
                         f"{greedy.text() if greedy else '-'} | {vias.text() if vias else '-'} | "
                         f"{verdict} |")
    return lines


def plot(found: dict[tuple, Cell], sigmas: list[str], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    x = np.array([float(s) for s in sigmas])
    figure, axes = plt.subplots(1, len(TASKS), figsize=(4.2 * len(TASKS), 3.4), sharex=True,
                               sharey=True)
    for ax, task in zip(np.atleast_1d(axes), TASKS, strict=True):
        for method, label, style in (("tdqn-vias", "TDQN+VIAS", "o-"),
                                     ("llm-greedy", "LLM-greedy", "s--")):
            got = [found.get((task, method, f"oracle:{s}")) for s in sigmas]
            have = [i for i, c in enumerate(got) if c is not None]
            if have:
                ax.errorbar(x[have], [got[i].final for i in have],
                            yerr=[np.std(got[i].finals) for i in have], fmt=style,
                            capsize=3, label=label)
        tdqn = found.get((task, "tdqn", None))
        if tdqn is not None:
            ax.axhline(tdqn.final, color="grey", linestyle=":", label="TDQN")
        ax.set_title(task)
        ax.set_xlabel("critic noise sigma (oracle:SIGMA)")
        ax.set_ylim(-0.02, 1.02)
        ax.set_xticks(x)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("final success (mean over seeds, +- sd)")
    np.atleast_1d(axes)[0].legend(loc="lower left", fontsize=8)
    figure.tight_layout()
    paths = [out / "critic-quality-by-task.png", out / "critic-quality-by-task.svg"]
    for path in paths:
        figure.savefig(path, dpi=120)
    plt.close(figure)
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", nargs="+", type=Path, help="vias sweep folders")
    parser.add_argument("--sigmas", default="0.05,0.1,0.2,0.3")
    parser.add_argument("--seeds", default="0-2")
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--plot", type=Path, default=None, help="folder for the figure")
    args = parser.parse_args(argv)
    missing = [str(root) for root in args.roots if not root.is_dir()]
    if missing:
        parser.error(f"no such folder: {', '.join(missing)} (pass vias sweep output folders)")
    sigmas = [s.strip() for s in args.sigmas.split(",") if s.strip()]
    found = cells(args.roots, set(parse_seeds(args.seeds)), args.steps)
    print("\n".join(table(found, sigmas)))
    if args.plot is not None:
        for path in plot(found, sigmas, args.plot):
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
