"""Aggregate statistics across seeds, as the field reports them (Agarwal et al. 2021, rliable).

Two scores per run: the normalised area under its success curve (at the evaluation steps
its group shares) and its final success. For each group (task, method, critic, variant):

- the interquartile mean (IQM) of each score over seeds, with a 95% stratified bootstrap
  confidence interval (``rliable.library.get_interval_estimates``); a method that ran on
  several tasks also gets an "all tasks" IQM, the bootstrap resampling runs within each task;
- the probability of improvement P(X > Y) (ties count one half) of each method X over TDQN on
  the same task, and of TDQN+VIAS over TDQN+VIS and TDQN+VAS with the same critic, with its
  bootstrap interval (X's and Y's runs resampled apart, within each task), and the same
  averaged over tasks.

A comparison is "within noise" when the interval of P(X > Y) holds 0.5, else "better" or
"worse". Fewer than two seeds on either side give no interval. The bootstrap draws from a
fixed seed, so the same runs give the same numbers bit for bit.

The resampled statistics are numpy twins of ``rliable.metrics.aggregate_iqm`` and
``rliable.metrics.probability_of_improvement`` (the tests hold them equal): rliable's own
call scipy once per task and metric, thousands of times a comparison.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from vias.experiments.analysis import Aggregate, normalised_auc

METRICS = ("auc", "final")  # the columns of a score array's last axis
METRIC_TITLES = {"auc": "AUC", "final": "final success"}
NOISE_RULE = ('"within noise" where the 95% confidence interval of P(X > Y) holds 0.5, '
              '"better" / "worse" where it lies wholly above / below 0.5')


@dataclass(frozen=True)
class StatisticsConfig:
    reps: int = 2000  # bootstrap resamples per interval
    confidence: float = 0.95
    seed: int = 0  # of the bootstrap's resampling


class StatisticsUnavailable(RuntimeError):
    """rliable cannot be imported here (the message says why and what to install)."""


# -- the statistics on score arrays [runs, tasks, metrics] ---------------------------------
def interquartile_mean(scores: np.ndarray) -> np.ndarray:
    """The mean of the middle 50% of all runs and tasks, per metric: [metrics].

    ``scipy.stats.trim_mean(..., 0.25, axis=None)`` (rliable's ``aggregate_iqm``) per metric.
    """
    scores = np.asarray(scores, dtype=float)
    return _trimmed_mean_of_runs(scores.reshape(-1, 1, scores.shape[-1]))[0]


def _trimmed_mean_of_runs(scores: np.ndarray) -> np.ndarray:
    """[runs, tasks, metrics] -> [tasks, metrics]: the IQM over runs of each task."""
    ordered = np.sort(scores, axis=0)
    cut = int(0.25 * ordered.shape[0])
    return ordered[cut:ordered.shape[0] - cut].mean(axis=0)


def improvement_probability(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 for a random run of each, per task, averaged over tasks:
    [metrics] (rliable's ``probability_of_improvement``, the Mann-Whitney U over nx * ny)."""
    return _improvement_per_task(np.asarray(x, dtype=float),
                                 np.asarray(y, dtype=float)).mean(axis=0)


def _improvement_per_task(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """[runs_x, tasks, metrics], [runs_y, tasks, metrics] -> [tasks, metrics]."""
    signs = np.sign(x[:, None] - y[None, :])  # [nx, ny, tasks, metrics]: 1, 0 (a tie), -1
    return 0.5 + 0.5 * signs.mean(axis=(0, 1))


def iqm_per_task_and_overall(scores: np.ndarray) -> np.ndarray:
    """[(tasks + 1) * metrics]: each task's IQM, then the IQM of all tasks together."""
    return np.concatenate([_trimmed_mean_of_runs(scores).ravel(), interquartile_mean(scores)])


def improvement_per_task_and_overall(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """[(tasks + 1) * metrics]: P(X > Y) on each task, then its mean over tasks."""
    per_task = _improvement_per_task(x, y)
    return np.concatenate([per_task.ravel(), per_task.mean(axis=0)])


@contextmanager
def _seeded_global_numpy(seed: int) -> Iterator[None]:
    # rliable's bootstraps draw their indices from numpy's global generator, not from the
    # random_state they are given: seed it for the call and give it back as it was
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def _rliable_library():
    try:
        from rliable import library
    except Exception as error:  # arch<8 fails on import (a TypeError) under pandas 3
        raise StatisticsUnavailable(
            f"rliable cannot be imported ({type(error).__name__}: {error}); install it with "
            "`pip install 'rliable>=1.2' 'pandas<3'`") from error
    return library


@dataclass(frozen=True)
class Estimate:
    value: float | None  # None: no score
    low: float | None = None  # None: no interval (fewer than two seeds)
    high: float | None = None

    def text(self, digits: int = 2) -> str:
        if self.value is None:
            return "—"
        if self.low is None or self.high is None:
            return f"{self.value:.{digits}f} (no CI: 1 seed)"
        return f"{self.value:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"


def estimates(
    statistic: Callable[..., np.ndarray],
    arrays: Sequence[np.ndarray],
    config: StatisticsConfig,
) -> tuple[list[list[Estimate]], list[Estimate]]:
    """A ``*_per_task_and_overall`` statistic of score arrays [runs, tasks, metrics] (one
    array, or two for a comparison), with stratified bootstrap intervals.

    Returns ``(per_task, overall)``: per_task[t][m] and overall[m]. Intervals need two runs
    or more in every array; each holds its point estimate (the percentile interval widened
    to it where it misses it, which only happens with few runs).
    """
    tasks, metrics = arrays[0].shape[1], arrays[0].shape[-1]
    points = statistic(*arrays)
    if min(a.shape[0] for a in arrays) < 2:
        lows = highs = None
    else:
        library = _rliable_library()
        scores = arrays[0] if len(arrays) == 1 else list(arrays)
        with _seeded_global_numpy(config.seed):
            _, intervals = library.get_interval_estimates(
                {"scores": scores}, statistic, reps=config.reps,
                confidence_interval_size=config.confidence)
        lows, highs = intervals["scores"]
    flat = []
    for k, value in enumerate(points):
        if lows is None:
            flat.append(Estimate(float(value)))
        else:
            flat.append(Estimate(float(value), float(min(lows[k], value)),
                                 float(max(highs[k], value))))
    per_task = [flat[t * metrics:(t + 1) * metrics] for t in range(tasks)]
    return per_task, flat[tasks * metrics:]


# -- scores of report groups ---------------------------------------------------------------
def _scored_runs(group: Aggregate) -> list[tuple[int, float, float]]:
    """(seed, AUC, final success) of each run with finite scores: its normalised AUC at the
    group's shared evaluation steps, its success at its last evaluation."""
    if not len(group.steps):
        return []
    scored = []
    for run in group.runs:
        if not len(run.steps):
            continue
        auc = normalised_auc(group.steps, run.success[np.isin(run.steps, group.steps)])
        final = float(run.success[-1])
        if np.isfinite(auc) and np.isfinite(final):
            scored.append((run.config.seed, auc, final))
    return scored


def run_scores(group: Aggregate) -> np.ndarray:
    """[runs, metrics]: the scores of the group's runs (runs without finite ones left out)."""
    rows = [scores for _, *scores in _scored_runs(group)]
    return np.array(rows, dtype=float).reshape(-1, len(METRICS))


def _seeds(group: Aggregate) -> list[int]:
    """The seeds of the runs that ``run_scores`` holds."""
    return [seed for seed, *_ in _scored_runs(group)]


GroupKey = tuple[str, str | None, tuple]  # method, critic, variant


def group_key(group: Aggregate) -> GroupKey:
    return (group.method, group.critic, group.variant)


@dataclass
class Cell:
    """The IQMs of one group, or of one method over all its tasks (``task`` None)."""

    task: str | None
    method: str
    critic: str | None
    variant: tuple
    label: str
    seeds: list[int]  # of its runs (over its tasks for an all-tasks cell)
    auc: Estimate
    final: Estimate

    def as_dict(self) -> dict[str, Any]:
        return {"task": self.task, "method": self.method, "critic": self.critic,
                "variant": dict(self.variant), "label": self.label, "seeds": self.seeds,
                "auc": asdict(self.auc), "final": asdict(self.final)}


def verdict(probability: Estimate) -> str:
    """The plain-words reading of P(X > Y) by ``NOISE_RULE``."""
    if probability.value is None:
        return "—"
    if probability.low is None or probability.high is None:
        return "no CI (1 seed)"
    if probability.low <= 0.5 <= probability.high:
        return "within noise"
    return "better" if probability.low > 0.5 else "worse"


@dataclass
class Comparison:
    """P(X > Y) of a method X over a baseline Y on one task, or over tasks (``task`` None)."""

    task: str | None
    x: str  # labels
    y: str
    seeds: tuple[list[int], list[int]]  # of X's runs and of Y's
    auc: Estimate
    final: Estimate

    def as_dict(self) -> dict[str, Any]:
        return {"task": self.task, "x": self.x, "y": self.y, "seeds": list(self.seeds),
                "auc": {**asdict(self.auc), "verdict": verdict(self.auc)},
                "final": {**asdict(self.final), "verdict": verdict(self.final)}}


@dataclass
class Statistics:
    cells: list[Cell] = field(default_factory=list)
    comparisons: list[Comparison] = field(default_factory=list)
    config: StatisticsConfig = field(default_factory=StatisticsConfig)

    def as_dict(self) -> dict[str, Any]:
        return {"config": asdict(self.config), "metrics": list(METRICS), "rule": NOISE_RULE,
                "aggregate": [c.as_dict() for c in self.cells],
                "comparisons": [c.as_dict() for c in self.comparisons]}


def _stack(scores: Sequence[np.ndarray]) -> np.ndarray | None:
    """Per-task scores [runs, metrics] as one array [runs, tasks, metrics] (None: the tasks
    have different numbers of runs, which rliable's stratified bootstrap does not take)."""
    if len({len(s) for s in scores}) != 1:
        return None
    return np.stack(scores, axis=1)


def _by_task(
    statistic: Callable[..., np.ndarray],
    sides: Sequence[Sequence[np.ndarray]],
    config: StatisticsConfig,
) -> tuple[list[list[Estimate]], list[Estimate] | None]:
    """Estimates per task and over tasks for each side's per-task scores; one bootstrap for
    all tasks where every side has the same number of runs on each task (the per-task
    intervals are the same as alone: runs are resampled within each task)."""
    tasks = len(sides[0])
    stacked = [_stack(side) for side in sides]
    if all(s is not None for s in stacked):
        per_task, overall = estimates(statistic, stacked, config)
        return per_task, overall if tasks > 1 else None
    per_task = [estimates(statistic, [side[t][:, None] for side in sides], config)[1]
                for t in range(tasks)]
    return per_task, None


def _reference(groups: Sequence[Aggregate], task: str, method: str, critic: str | None,
               variant: tuple) -> Aggregate | None:
    """The group of ``method`` on ``task`` with the same critic and variant, else the one
    with the same critic and the default settings."""
    found = [g for g in groups if g.task == task and g.method == method and g.critic == critic]
    return (next((g for g in found if g.variant == variant), None)
            or next((g for g in found if not g.variant), None))


def _tdqn(groups: Sequence[Aggregate], task: str) -> Aggregate | None:
    found = [g for g in groups if g.task == task and g.method == "tdqn"]
    return next((g for g in found if not g.variant), found[0] if found else None)


def comparison_pairs(groups: Sequence[Aggregate]) -> list[tuple[Aggregate, Aggregate]]:
    """(X, Y): every group against TDQN on its task, and TDQN+VIAS against TDQN+VIS and
    TDQN+VAS with the same critic."""
    pairs = []
    for group in groups:
        baseline = _tdqn(groups, group.task)
        if baseline is not None and baseline is not group:
            pairs.append((group, baseline))
        if group.method == "tdqn-vias":
            for method in ("tdqn-vis", "tdqn-vas"):
                other = _reference(groups, group.task, method, group.critic, group.variant)
                if other is not None:
                    pairs.append((group, other))
    return pairs


def section_statistics(groups: Sequence[Aggregate],
                       config: StatisticsConfig | None = None) -> Statistics:
    """The aggregate table and the comparisons of a report section's groups."""
    config = config or StatisticsConfig()
    scores = {id(g): run_scores(g) for g in groups}
    scored = [g for g in groups if len(scores[id(g)])]
    return Statistics(_cells(scored, scores, config), _comparisons(scored, scores, config),
                      config)


def _cells(groups: Sequence[Aggregate], scores: dict[int, np.ndarray],
           config: StatisticsConfig) -> list[Cell]:
    """One cell per group, in their order, then one per key over its tasks."""
    by_key: dict[GroupKey, list[Aggregate]] = {}
    for group in groups:
        by_key.setdefault(group_key(group), []).append(group)
    cell_of: dict[int, Cell] = {}
    overall_cells = []
    for key, members in by_key.items():
        per_task, overall = _by_task(iqm_per_task_and_overall,
                                     [[scores[id(g)] for g in members]], config)
        for group, (auc, final) in zip(members, per_task, strict=True):
            cell_of[id(group)] = Cell(group.task, *key, group.label, _seeds(group), auc, final)
        if overall is not None:
            seeds = sorted({s for g in members for s in _seeds(g)})
            overall_cells.append(Cell(None, *key, members[0].label, seeds, *overall))
    return [cell_of[id(g)] for g in groups] + overall_cells


def _comparisons(groups: Sequence[Aggregate], scores: dict[int, np.ndarray],
                 config: StatisticsConfig) -> list[Comparison]:
    """One comparison per pair of ``comparison_pairs``, then one per kind of pair (the same
    two keys) over its tasks."""
    by_keys: dict[tuple[GroupKey, GroupKey], list[tuple[Aggregate, Aggregate]]] = {}
    for x, y in comparison_pairs(groups):
        by_keys.setdefault((group_key(x), group_key(y)), []).append((x, y))
    comparison_of: dict[tuple[int, int], Comparison] = {}
    overall_comparisons = []
    for pairs in by_keys.values():
        sides = [[scores[id(x)] for x, _ in pairs], [scores[id(y)] for _, y in pairs]]
        per_task, overall = _by_task(improvement_per_task_and_overall, sides, config)
        for (x, y), (auc, final) in zip(pairs, per_task, strict=True):
            comparison_of[(id(x), id(y))] = Comparison(x.task, x.label, y.label,
                                                       (_seeds(x), _seeds(y)), auc, final)
        if overall is not None:
            x, y = pairs[0]
            seeds = tuple(sorted({s for pair in pairs for s in _seeds(pair[k])})
                          for k in (0, 1))
            overall_comparisons.append(Comparison(None, x.label, y.label, seeds, *overall))
    in_order = [comparison_of[(id(x), id(y))] for x, y in comparison_pairs(groups)]
    return in_order + overall_comparisons
