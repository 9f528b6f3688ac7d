"""The critic-quality curve: how good must a critic be for VIAS to pay off?

A sweep trains TDQN+VIAS (and TDQN+VIS) with critics of graded quality (the planner oracle
at rising noise, a uniform-random critic, minilm, a llama.cpp model) beside TDQN. Each
critic's quality is measured as `vias critic-eval` measures it, on the same task and
protocol (top-1 agreement and Spearman correlation with Q*); its benefit is what the
method gains over TDQN on the same task (area under the success curve, final success,
steps to 0.9). ``curve_points`` pairs the two, ``draw_curve`` plots them per task, and
``predict`` reads off the benefit a new critic of measured quality should bring:

    points = curve_points("runs/critic-quality")
    predict(points, "setup-table", "tdqn-vias", spearman=0.4)

Qualities are measured once and kept in ``<root>/critic-quality.json`` (a critic whose
answers are not in the cache, when measured offline, is left out with a note).
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vias.experiments.analysis import Aggregate, group_runs, scan_runs
from vias.home.tasks import TASKS

QUALITY_FILE = "critic-quality.json"
CURVE_FILE = "critic-curve.json"
CURVE_METHODS = ("tdqn-vis", "tdqn-vias")
QUALITY_STATES = 200
QUALITY_SEED = 0
AXES = ("spearman", "top1")
# asked even when measuring offline: no cost
FREE_CRITICS = ("minilm", "oracle", "random", "constant")


class CurveError(ValueError):
    """A folder without the runs a curve needs, or a curve file that cannot be read."""


@dataclass(frozen=True)
class CurvePoint:
    task: str
    method: str
    critic: str
    protocol: str
    seeds: int
    top1: float  # the critic's quality on this task (vias critic-eval)
    spearman: float
    auc: float  # the method's normalised area under the mean success curve
    final: float
    steps_to_09: float | None
    tdqn_auc: float  # TDQN's on the same task, the baseline of the benefit
    tdqn_final: float
    tdqn_steps_to_09: float | None
    last_step: float

    @property
    def is_reference(self) -> bool:
        """A critic of known, graded quality (the oracle at a noise, the random critic): the
        curve that predicts is drawn through these; language models are placed on it."""
        return self.critic.partition(":")[0].strip().lower() in ("oracle", "random")

    @property
    def auc_gain(self) -> float:
        return self.auc - self.tdqn_auc

    @property
    def final_gain(self) -> float:
        return self.final - self.tdqn_final

    @property
    def steps_ratio(self) -> str:
        """Steps to 0.9 over TDQN's ("< r" when TDQN never got there within the runs)."""
        if self.steps_to_09 is None:
            return "n/a"
        if self.tdqn_steps_to_09 is None:
            return f"< {self.steps_to_09 / self.last_step:.2f}" if self.last_step else "n/a"
        if self.tdqn_steps_to_09 == 0:
            return "1.00" if self.steps_to_09 == 0 else "n/a"
        return f"{self.steps_to_09 / self.tdqn_steps_to_09:.2f}"

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "auc_gain": self.auc_gain, "final_gain": self.final_gain,
                "steps_ratio": self.steps_ratio}


# -- critic quality ----------------------------------------------------------------------
def _quality_key(critic: str, task: str, protocol: str, home_seed: int, gamma: float) -> str:
    return f"{critic}|{task}|{protocol}|{home_seed}|{gamma:g}"


def measure_quality(critic_spec: str, task: str, protocol: str, home_seed: int = 0,
                    gamma: float = 0.9, *, offline: bool = False,
                    states: int = QUALITY_STATES) -> dict[str, float]:
    """top-1 and Spearman of a critic on ``states`` test states (as `vias critic-eval`)."""
    from vias.critics.evaluation import evaluate_critic
    from vias.critics.spec import make_critic

    with make_critic(critic_spec, offline=offline, gamma=gamma) as critic:
        report = evaluate_critic(critic, task, states, QUALITY_SEED, gamma, "test",
                                 protocol=protocol, home_seed=home_seed)
    return {"top1": report.top1, "spearman": report.spearman, "states": report.states}


def critic_qualities(root: Path, needed: Sequence[tuple[str, str, str, int, float]],
                     offline: bool = True) -> tuple[dict[str, dict], list[str]]:
    """The qualities of (critic, task, protocol, home_seed, gamma), from ``root``'s file or
    measured (and then saved there); also the notes on critics that could not be measured.
    ``offline``: language models other than minilm answer from the cache only (a report
    never pays for queries)."""
    path = root / QUALITY_FILE
    known: dict[str, dict] = {}
    if path.is_file():
        try:
            known = json.loads(path.read_text())
        except ValueError as error:
            raise CurveError(
                f"{path} is not valid JSON ({error}): delete it to remeasure"
            ) from None
    notes, changed = [], False
    for critic, task, protocol, home_seed, gamma in needed:
        key = _quality_key(critic, task, protocol, home_seed, gamma)
        if key in known:
            continue
        free = critic.partition(":")[0].strip().lower() in FREE_CRITICS
        try:
            known[key] = measure_quality(critic, task, protocol, home_seed, gamma,
                                         offline=offline and not free)
            changed = True
        except Exception as error:  # a critic missing from this machine or its cache
            notes.append(f"{critic} on {task}: quality not measured ({error})")
    if changed:
        path.write_text(json.dumps(known, indent=1, sort_keys=True) + "\n")
    return known, notes


# -- the curve ---------------------------------------------------------------------------
def _metric(value: float | None) -> float:
    return float("nan") if value is None else float(value)


def curve_points(root: str | Path, groups: Sequence[Aggregate] | None = None,
                 offline: bool = True) -> tuple[list[CurvePoint], list[str]]:
    """One point per (task, method of CURVE_METHODS, critic) with a TDQN run on its task;
    the notes name what was left out (run folders that cannot be read among them)."""
    root = Path(root)
    damaged: list[str] = []
    if groups is None:
        scan = scan_runs(root)
        groups = group_runs([r for r in scan.runs if r.finished])
        damaged = [run.line() for run in scan.damaged]
    tdqn = {g.task: g for g in groups if g.method == "tdqn" and len(g.mean)}
    shaped = [g for g in groups if g.method in CURVE_METHODS and g.critic and len(g.mean)
              and g.task in tdqn]

    def setting(group: Aggregate) -> tuple[str, str, str, int, float]:
        config = group.runs[0].config
        return (group.critic, group.task, config.protocol, config.home_seed,
                config.agent.gamma)

    qualities, notes = critic_qualities(root, sorted({setting(g) for g in shaped}), offline)
    notes = damaged + notes
    points = []
    for group in shaped:
        quality = qualities.get(_quality_key(*setting(group)))
        if quality is None:
            continue
        base = tdqn[group.task]
        points.append(CurvePoint(
            task=group.task, method=group.method, critic=group.critic,
            protocol=group.runs[0].config.protocol, seeds=len(group.runs),
            top1=float(quality["top1"]), spearman=float(quality["spearman"]),
            auc=_metric(group.auc), final=_metric(group.final_mean),
            steps_to_09=group.steps_to(0.9), tdqn_auc=_metric(base.auc),
            tdqn_final=_metric(base.final_mean), tdqn_steps_to_09=base.steps_to(0.9),
            last_step=float(base.steps[-1]) if len(base.steps) else 0.0,
        ))
    points.sort(key=lambda p: (list(TASKS).index(p.task) if p.task in TASKS else 99,
                               p.method, p.spearman))
    return points, notes


def _warn(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def save_curve(points: Sequence[CurvePoint], path: Path) -> None:
    path.write_text(json.dumps([p.as_dict() for p in points], indent=1) + "\n")


def load_curve(path: str | Path, warn: Callable[[str], None] | None = None) -> list[CurvePoint]:
    """The points of a curve: a critic-curve.json, a report folder holding one, or a folder
    of runs (qualities measured from the cache where needed; ``warn``, default stderr, gets
    one line per run folder there that cannot be read)."""
    path = Path(path)
    if path.is_dir():
        found = sorted(path.glob(f"*{CURVE_FILE}"))
        if len(found) > 1:
            raise CurveError(f"{path} holds several curves ({', '.join(f.name for f in found)}): "
                             "pass one of them")
        if found:
            path = found[0]
    if path.is_file():
        try:
            data = json.loads(path.read_text())
            fields = CurvePoint.__dataclass_fields__
            return [CurvePoint(**{k: v for k, v in item.items() if k in fields})
                    for item in data]
        except (ValueError, TypeError) as error:
            raise CurveError(f"{path} is not a critic curve ({error})") from None
    if path.is_dir():
        points, notes = curve_points(path)
        unreadable = [note for note in notes if note.endswith("; left out")]
        if points:
            for note in unreadable:
                (warn or _warn)(f"warning: {path / note}")
            return points
        also = (f"; {len(unreadable)} run folder(s) there cannot be read: {unreadable[0]}"
                + (" (and more)" if len(unreadable) > 1 else "") if unreadable else "")
        raise CurveError(f"{path} holds no finished TDQN+VIS/VIAS runs with a TDQN baseline "
                         f"(run `vias sweep --config critic-quality --out {path}` first)"
                         f"{also}")
    raise CurveError(f"{path} is neither a folder of runs nor a {CURVE_FILE}")


@dataclass(frozen=True)
class Prediction:
    task: str
    method: str
    axis: str
    quality: float
    below: CurvePoint | None  # the curve's critics just below and above that quality
    above: CurvePoint | None
    auc_gain: float
    final_gain: float

    def describe(self) -> str:
        def name(point: CurvePoint | None) -> str:
            if point is None:
                return "none"
            return f"{point.critic} ({self.axis} {getattr(point, self.axis):.2f})"

        return (f"{self.axis} {self.quality:.2f}: between {name(self.below)} and "
                f"{name(self.above)}; predicted gain over TDQN: AUC {self.auc_gain:+.2f}, "
                f"final success {self.final_gain:+.2f}")


def predict(points: Sequence[CurvePoint], task: str, method: str = "tdqn-vias",
            axis: str = "spearman", **quality: float) -> Prediction:
    """The benefit the curve predicts at a critic quality: linear between the two nearest
    reference critics of the curve on ``axis`` (the nearest end beyond its range). Language
    models on the curve are not used: their errors are not noise of a known size."""
    if axis not in AXES:
        raise CurveError(f"unknown quality axis {axis!r}: use one of {', '.join(AXES)}")
    value = quality.get(axis)
    if value is None or math.isnan(value):
        raise CurveError(f"predict needs the critic's {axis}")
    mine = sorted((p for p in points if p.task == task and p.method == method
                   and p.is_reference and not math.isnan(getattr(p, axis))),
                  key=lambda p: getattr(p, axis))
    if len(mine) < 2:
        raise CurveError(f"the curve has {len(mine)} {method} point(s) of reference critics "
                         f"(oracle, random) on {task}: a prediction needs at least two; add "
                         "reference critics to the sweep (the critic-quality config)")
    xs = np.array([getattr(p, axis) for p in mine])
    below = [p for p, x in zip(mine, xs, strict=True) if x <= value]
    above = [p for p, x in zip(mine, xs, strict=True) if x >= value]
    return Prediction(
        task, method, axis, float(value), below[-1] if below else None,
        above[0] if above else None,
        auc_gain=float(np.interp(value, xs, [p.auc_gain for p in mine])),
        final_gain=float(np.interp(value, xs, [p.final_gain for p in mine])),
    )


def draw_curve(points: Sequence[CurvePoint], stem: Path, axis: str = "spearman"):
    """Per task: the gain in AUC over TDQN against the critic's quality, a line per method."""
    import matplotlib
    from matplotlib.figure import Figure

    tasks = [t for t in TASKS if any(p.task == t for p in points)]
    figure = Figure(figsize=(max(6.0, 4.6 * len(tasks)), 4.3), layout="constrained")
    axes = figure.subplots(1, max(1, len(tasks)), squeeze=False)[0]
    colors = {"tdqn-vis": "#2ca02c", "tdqn-vias": "#d62728"}
    for ax, task in zip(axes, tasks, strict=False):
        for method in CURVE_METHODS:
            title = {"tdqn-vis": "TDQN+VIS", "tdqn-vias": "TDQN+VIAS"}[method]
            mine = sorted((p for p in points if p.task == task and p.method == method),
                          key=lambda p: getattr(p, axis))
            reference = [p for p in mine if p.is_reference]
            models = [p for p in mine if not p.is_reference]
            if reference:
                ax.plot([getattr(p, axis) for p in reference], [p.auc_gain for p in reference],
                        marker="o", color=colors[method], label=f"{title}, oracle / random")
            if models:
                ax.plot([getattr(p, axis) for p in models], [p.auc_gain for p in models],
                        marker="*", markersize=11, linestyle="none", color=colors[method],
                        label=f"{title}, language models")
            for p in mine:
                ax.annotate(p.critic, (getattr(p, axis), p.auc_gain), fontsize=7,
                            xytext=(3, 3), textcoords="offset points", color="#444444")
        ax.axhline(0.0, color="#7f7f7f", linewidth=1, linestyle="--")
        ax.set_title(TASKS[task].title)
        ax.set_xlabel(f"critic quality ({'Spearman with Q*' if axis == 'spearman' else 'top-1'})")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("AUC gain over TDQN")
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        figure.legend(handles, labels, loc="outside lower center", ncols=4, frameon=False)
    figure.suptitle("Benefit over TDQN against the critic's quality", fontsize=11)
    png, svg = stem.with_suffix(".png"), stem.with_suffix(".svg")
    figure.savefig(png, dpi=110)
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        figure.savefig(svg)
    return png, svg
