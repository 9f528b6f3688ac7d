"""Learning curves of run folders, aggregated over seeds: the numbers behind the report.

- ``scan_runs(root)``: every run folder under ``root`` (a ``config.json``), with its config,
  its evaluation rows (``metrics.csv``) and its ``result.json`` when finished, and apart
  from them the folders that cannot be read (:class:`DamagedRun`: a config, metrics or
  result file that is not what vias writes), each with what is wrong. A damaged run enters
  no figure and no seed count; whoever reads runs names it. ``load_runs``: the readable
  runs alone.
- ``group_runs``: runs of the same task, method, critic and variant; the variant is what
  differs between runs of one method besides task, critic and seed (an ablation's
  ``vas_lambda``), so runs need no naming convention to be grouped.
- ``aggregate``: the mean success curve over seeds and its 95% bootstrap band (seeds
  resampled with replacement), with sample-efficiency figures: success at step 0, the
  first evaluation step where the mean curve reaches 0.5 and 0.9, the area under the mean
  curve normalised by the step range, and the final success (mean and std over seeds).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vias.experiments.grid import is_language_model, variant_title
from vias.home.tasks import TASKS
from vias.methods import METHODS
from vias.train.config import RunConfig
from vias.train.folder import RunFolder

BOOTSTRAP_SAMPLES = 2000
CONFIDENCE = 0.95
THRESHOLDS = (0.5, 0.9)
IGNORED_FIELDS = ("seed", "task", "method", "critic", "critic_offline", "critic_cache")
CRITIC_COUNTERS = ("queries", "hits", "failures", "tokens", "cost_usd")


@dataclass
class Run:
    path: Path
    relpath: str
    config: RunConfig
    steps: np.ndarray  # evaluation steps
    success: np.ndarray  # success rate at each evaluation
    rows: list[dict[str, str]]
    finished: bool
    result: dict[str, Any] | None
    variant: tuple[tuple[str, Any], ...] = ()

    @property
    def critic(self) -> str | None:
        return self.config.critic if self.config.uses_critic else None

    @property
    def key(self) -> tuple[str, str, str | None, tuple]:
        return (self.config.task, self.config.method, self.critic, self.variant)

    def critic_weights(self) -> dict[str, float]:
        """What VIS measured of the critic and the weights the run gave its terms
        (result.json's ``vis``; empty without VIS): the Bellman residual, the rank agreement
        with the returns, the factors of Eq. 3's term on D_init and of VAS's lambda, the
        fit's shrink. A run made before a measure existed lacks it."""
        summary = (self.result or {}).get("vis") or {}
        names = {"residual": "critic_consistency", "agreement": "critic_agreement",
                 "init": "critic_trust", "vas": "critic_vas_trust", "fit": "vis_value_trust"}
        return {name: float(summary[key]) for name, key in names.items()
                if isinstance(summary.get(key), int | float)}

    def critic_usage(self) -> dict[str, float]:
        """The critic's counters over the whole run (result.json, else the last row)."""
        stats = (self.result or {}).get("critic") if self.result else None
        if isinstance(stats, dict):
            return {
                "queries": float(stats.get("queries") or 0),
                "hits": float(stats.get("hits") or 0),
                "failures": float(stats.get("failures") or 0),
                "tokens": float((stats.get("prompt_tokens") or 0)
                                + (stats.get("completion_tokens") or 0)),
                "cost_usd": float(stats.get("cost_usd") or 0.0),
            }
        last = self.rows[-1] if self.rows else {}
        return {name: _float(last.get(f"critic_{name}")) or 0.0 for name in CRITIC_COUNTERS}


def _float(value: Any) -> float | None:
    if value is None or value == "":
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(number) else number


class RunDamaged(ValueError):
    """A run folder whose files cannot be read (the message says which and why)."""


@dataclass(frozen=True)
class DamagedRun:
    path: Path
    relpath: str
    problem: str

    def line(self) -> str:
        return f"{self.relpath}: cannot be read ({self.problem}); left out"


def _relpath(path: Path, root: Path) -> str:
    return path.relative_to(root).as_posix() if path != root else "."


def read_run(path: Path, root: Path) -> Run:
    """The run in ``path``; :class:`RunDamaged` when a file of it cannot be read."""
    folder = RunFolder(path)
    config = _read_config(folder.config_path)
    rows = _read_metrics(folder.metrics_path)
    points = [(float(r["step"]), float(r["success_rate"])) for r in rows]
    result = None
    if folder.finished:
        result = _read_json_object(folder.result_path)
        if not rows:
            raise RunDamaged(f"{folder.result_path.name} says it finished, but "
                             f"{folder.metrics_path.name} holds no evaluation")
    return Run(
        path=path,
        relpath=_relpath(path, root),
        config=config,
        steps=np.array([p[0] for p in points], dtype=float),
        success=np.array([p[1] for p in points], dtype=float),
        rows=rows,
        finished=folder.finished,
        result=result,
    )


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise RunDamaged(f"{path.name} is not text") from None
    except OSError as error:
        raise RunDamaged(f"{path.name}: {error.strerror or error}") from None


def _read_json_object(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(_read_text(path))
    except json.JSONDecodeError as error:
        raise RunDamaged(f"{path.name} is not valid JSON ({error.msg} at line "
                         f"{error.lineno})") from None
    if not isinstance(data, dict):
        raise RunDamaged(f"{path.name} is not a JSON object")
    return data


def _read_config(path: Path) -> RunConfig:
    data = _read_json_object(path)
    try:
        config = RunConfig.from_dict(data)
    except (ValueError, TypeError, KeyError, AttributeError) as error:
        raise RunDamaged(f"{path.name} is not a vias run config ({error})") from None
    # what a report reads of it (not validate(): that checks files of this machine, and a
    # kept copy of runs is read elsewhere)
    wrong = [name for name, kind in (("task", str), ("method", str), ("protocol", str),
                                     ("seed", int), ("steps", int))
             if not isinstance(getattr(config, name), kind)
             or isinstance(getattr(config, name), bool)]
    if wrong:
        raise RunDamaged(f"{path.name} is not a vias run config ({', '.join(wrong)} of the "
                         "wrong type)")
    return config


def _read_metrics(path: Path) -> list[dict[str, str]]:
    """The rows of a metrics.csv (none when the run has not evaluated yet): every row with
    a step and a success rate, steps rising, rates in 0..1."""
    if not path.exists():
        return []
    text = _read_text(path)
    if not text.strip():
        raise RunDamaged(f"{path.name} is empty")
    try:
        reader = csv.DictReader(io.StringIO(text, newline=""))
        fields = reader.fieldnames or []
        rows = list(reader)
    except csv.Error as error:
        raise RunDamaged(f"{path.name} is not CSV ({error})") from None
    missing = [name for name in ("step", "success_rate") if name not in fields]
    if missing:
        raise RunDamaged(f"{path.name} has no {' and no '.join(missing)} column (its header "
                         "is not the one vias writes)")
    last = -math.inf
    for number, row in enumerate(rows, start=2):
        step, success = _float(row.get("step")), _float(row.get("success_rate"))
        if None in row or step is None or success is None:
            raise RunDamaged(f"{path.name} line {number} is not an evaluation row")
        if not 0.0 <= success <= 1.0 or step <= last:
            raise RunDamaged(f"{path.name} line {number}: step {row['step']}, success rate "
                             f"{row['success_rate']} (steps must rise, rates lie in 0..1)")
        last = step
    return rows


def find_run_folders(root: Path, exclude: Iterable[Path] = ()) -> list[Path]:
    """Folders under ``root`` holding a run (config.json), outside the ``exclude`` folders."""
    excluded = [Path(e).resolve() for e in exclude]
    found = []
    for config in sorted(root.rglob("config.json")):
        folder = config.parent
        resolved = folder.resolve()
        if any(resolved == e or e in resolved.parents for e in excluded):
            continue
        if any(part.startswith(".") for part in folder.relative_to(root).parts):
            continue
        found.append(folder)
    return found


@dataclass
class Scan:
    runs: list[Run]
    damaged: list[DamagedRun]


def scan_runs(root: str | Path, exclude: Iterable[Path] = ()) -> Scan:
    """The runs under ``root`` that can be read, and those that cannot."""
    root = Path(root)
    runs, damaged = [], []
    for path in find_run_folders(root, exclude):
        try:
            runs.append(read_run(path, root))
        except RunDamaged as error:
            damaged.append(DamagedRun(path, _relpath(path, root), str(error)))
    assign_variants(runs)
    return Scan(runs, damaged)


def load_runs(root: str | Path, exclude: Iterable[Path] = ()) -> list[Run]:
    """The runs under ``root`` that can be read (``scan_runs`` names the others)."""
    return scan_runs(root, exclude).runs


def _flat(data: dict[str, Any]) -> dict[str, Any]:
    """Nested config sections flattened (field names are unique across sections)."""
    flat = {}
    for key, value in data.items():
        if isinstance(value, dict):
            flat.update(_flat(value))
        else:
            flat[key] = value
    return flat


def assign_variants(runs: Sequence[Run]) -> None:
    """Set each run's variant: the settings that differ between runs of its method."""
    by_method: dict[str, list[Run]] = {}
    for run in runs:
        by_method.setdefault(run.config.method, []).append(run)
    for method_runs in by_method.values():
        flats = [_flat(run.config.identity()) for run in method_runs]
        names = sorted({k for flat in flats for k in flat} - set(IGNORED_FIELDS))
        varying = [n for n in names if len({json.dumps(f.get(n)) for f in flats}) > 1]
        for run, flat in zip(method_runs, flats, strict=True):
            run.variant = tuple((name, flat.get(name)) for name in varying)


# -- statistics ----------------------------------------------------------------------------
def bootstrap_band(
    values: np.ndarray,
    samples: int = BOOTSTRAP_SAMPLES,
    confidence: float = CONFIDENCE,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over seeds (axis 0) and the percentile bootstrap band of that mean.

    ``values`` is [seeds, points]. The band always contains the mean (with one seed it is
    the mean itself).
    """
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    mean = values.mean(axis=0)
    n = values.shape[0]
    if n <= 1:
        return mean, mean.copy(), mean.copy()
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, n, size=(samples, n))
    means = values[picks].mean(axis=1)  # [samples, points]
    tail = 100.0 * (1.0 - confidence) / 2.0
    low, high = np.percentile(means, [tail, 100.0 - tail], axis=0)
    return mean, np.minimum(low, mean), np.maximum(high, mean)


def steps_to_reach(steps: Sequence[float], curve: Sequence[float], level: float) -> float | None:
    """The first evaluation step at which ``curve`` reaches ``level`` (None: never)."""
    for step, value in zip(steps, curve, strict=True):
        if value >= level - 1e-12:
            return float(step)
    return None


def normalised_auc(steps: Sequence[float], curve: Sequence[float]) -> float | None:
    """Area under the curve (trapezoids) divided by the step range: a mean success in 0..1."""
    steps = np.asarray(steps, dtype=float)
    curve = np.asarray(curve, dtype=float)
    if len(steps) == 0:
        return None
    if len(steps) == 1 or steps[-1] <= steps[0]:
        return float(curve[-1])
    area = float(np.sum((steps[1:] - steps[:-1]) * (curve[1:] + curve[:-1]) / 2.0))
    return area / float(steps[-1] - steps[0])


@dataclass
class Aggregate:
    task: str
    method: str
    critic: str | None
    variant: tuple[tuple[str, Any], ...]
    runs: list[Run]
    steps: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mean: np.ndarray = field(default_factory=lambda: np.zeros(0))
    low: np.ndarray = field(default_factory=lambda: np.zeros(0))
    high: np.ndarray = field(default_factory=lambda: np.zeros(0))
    finals: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def seeds(self) -> list[int]:
        return sorted(run.config.seed for run in self.runs)

    @property
    def is_reference(self) -> bool:
        """A method that does not learn (LLM-greedy): a horizontal reference line."""
        return not METHODS[self.method].learns if self.method in METHODS else False

    @property
    def label(self) -> str:
        title = METHODS[self.method].title if self.method in METHODS else self.method
        parts = [title]
        if self.critic is not None:
            parts.append(f"[{self.critic}]")
        if self.variant:
            parts.append(f"({variant_title(self.variant)})")
        return " ".join(parts)

    @property
    def success_at_zero(self) -> float | None:
        return float(self.mean[0]) if len(self.mean) and self.steps[0] == 0 else None

    def steps_to(self, level: float) -> float | None:
        return steps_to_reach(self.steps, self.mean, level) if len(self.mean) else None

    @property
    def auc(self) -> float | None:
        return normalised_auc(self.steps, self.mean)

    @property
    def final_mean(self) -> float | None:
        return float(self.finals.mean()) if len(self.finals) else None

    @property
    def final_std(self) -> float | None:
        return float(self.finals.std()) if len(self.finals) else None

    def critic_usage(self) -> dict[str, float]:
        totals = {name: 0.0 for name in CRITIC_COUNTERS}
        for run in self.runs:
            for name, value in run.critic_usage().items():
                totals[name] += value
        return totals


def aggregate(runs: Sequence[Run], seed: int = 0) -> Aggregate:
    """Mean success over the runs (seeds) at the evaluation steps they all have."""
    first = runs[0]
    result = Aggregate(first.config.task, first.config.method, first.critic, first.variant,
                       list(runs))
    usable = [run for run in runs if len(run.steps)]
    if not usable:
        return result
    common = set(usable[0].steps.tolist())
    for run in usable[1:]:
        common &= set(run.steps.tolist())
    steps = np.array(sorted(common), dtype=float)
    matrix = np.array([[run.success[np.flatnonzero(run.steps == s)[0]] for s in steps]
                       for run in usable])
    result.steps = steps
    if len(steps):
        result.mean, result.low, result.high = bootstrap_band(matrix, seed=seed)
    result.finals = np.array([run.success[-1] for run in usable], dtype=float)
    return result


def group_runs(runs: Iterable[Run]) -> list[Aggregate]:
    """One aggregate per (task, method, critic, variant), in task / method order."""
    groups: dict[tuple, list[Run]] = {}
    for run in runs:
        groups.setdefault(run.key, []).append(run)
    method_order = {name: k for k, name in enumerate(METHODS)}
    task_order = {name: k for k, name in enumerate(TASKS)}

    def order(key):
        task, method, critic, variant = key
        return (task_order.get(task, 99), task, method_order.get(method, 99), method,
                critic or "", json.dumps(variant, default=str))

    return [aggregate(groups[key]) for key in sorted(groups, key=order)]


def ratio_to_tdqn(groups: Sequence[Aggregate], level: float = 0.9) -> dict[int, str]:
    """For each aggregate (by id), its steps to ``level`` over TDQN's on the same task.

    ``"< r"`` when TDQN never reached the level (its steps exceed its last evaluation),
    ``"n/a"`` when there is no TDQN run on the task or the method never reached it.
    """
    tdqn: dict[str, Aggregate] = {}
    for group in groups:
        if group.method == "tdqn" and (group.task not in tdqn or not group.variant):
            tdqn[group.task] = group
    out: dict[int, str] = {}
    for group in groups:
        base = tdqn.get(group.task)
        mine = group.steps_to(level)
        if base is None or mine is None or group.is_reference:
            out[id(group)] = "n/a"
            continue
        theirs = base.steps_to(level)
        if theirs is None:
            last = float(base.steps[-1]) if len(base.steps) else 0.0
            out[id(group)] = f"< {mine / last:.2f}" if last > 0 else "n/a"
        elif theirs == 0:
            out[id(group)] = "1.00" if mine == 0 else "n/a"
        else:
            out[id(group)] = f"{mine / theirs:.2f}"
    return out


def critic_label(critic: str | None) -> str:
    if critic is None:
        return "none"
    return critic if is_language_model(critic) else f"{critic} (not a language model)"
