"""Aggregate statistics: IQM and probability of improvement against naive oracles and
rliable's own, stratified bootstrap intervals, verdicts, and the groups of a report."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from experiments_testlib import fake_run
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from rliable import metrics as rliable_metrics

from vias.experiments.analysis import Run, group_runs, load_runs
from vias.experiments.statistics import (
    Estimate,
    StatisticsConfig,
    comparison_pairs,
    estimates,
    improvement_per_task_and_overall,
    improvement_probability,
    interquartile_mean,
    iqm_per_task_and_overall,
    run_scores,
    section_statistics,
    verdict,
)

FAST = StatisticsConfig(reps=300)


def naive_iqm(values) -> float:
    ordered = sorted(np.ravel(values))
    quarter = len(ordered) // 4
    middle = ordered[quarter:len(ordered) - quarter]
    return sum(middle) / len(middle)


def naive_improvement(x, y) -> float:
    wins = sum(1.0 if a > b else 0.5 if a == b else 0.0 for a in x for b in y)
    return wins / (len(x) * len(y))


def test_iqm_of_a_known_array_is_the_mean_of_its_middle_half():
    scores = np.arange(8.0)[::-1].reshape(8, 1, 1)  # order does not matter
    assert interquartile_mean(scores)[0] == pytest.approx(3.5)  # mean of 2, 3, 4, 5
    outliers = np.array([0.0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 100.0]).reshape(8, 1, 1)
    assert interquartile_mean(outliers)[0] == pytest.approx(0.5)


score_arrays = hnp.arrays(np.float64, hnp.array_shapes(min_dims=3, max_dims=3, max_side=6),
                          elements=st.sampled_from([0.0, 0.1, 0.25, 0.5, 0.9, 1.0]))


@settings(max_examples=60, deadline=None)
@given(score_arrays)
def test_iqm_is_the_naive_one_and_rliables(scores):
    got = interquartile_mean(scores)
    for metric in range(scores.shape[-1]):
        assert got[metric] == pytest.approx(naive_iqm(scores[..., metric]))
        assert got[metric] == pytest.approx(rliable_metrics.aggregate_iqm(scores[..., metric]))
    per_task = iqm_per_task_and_overall(scores).reshape(-1, scores.shape[-1])
    for task in range(scores.shape[1]):
        assert per_task[task] == pytest.approx(interquartile_mean(scores[:, task:task + 1]))
    assert per_task[-1] == pytest.approx(got)


def test_probability_of_improvement_of_dominated_and_identical_samples():
    low = np.array([0.1, 0.2, 0.3]).reshape(3, 1, 1)
    high = low + 0.5
    assert improvement_probability(high, low)[0] == 1.0
    assert improvement_probability(low, high)[0] == 0.0
    assert improvement_probability(low, low)[0] == 0.5
    same = np.full((4, 2, 1), 0.7)
    assert improvement_probability(same, same[:2])[0] == 0.5  # all ties, other run counts


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_probability_of_improvement_is_the_naive_one_and_rliables(data):
    tasks = data.draw(st.integers(1, 3))
    elements = st.sampled_from([0.0, 0.2, 0.5, 0.8, 1.0])
    x = data.draw(hnp.arrays(np.float64, (data.draw(st.integers(1, 5)), tasks, 2),
                             elements=elements))
    y = data.draw(hnp.arrays(np.float64, (data.draw(st.integers(1, 5)), tasks, 2),
                             elements=elements))
    got = improvement_probability(x, y)
    for metric in range(2):
        naive = np.mean([naive_improvement(x[:, t, metric], y[:, t, metric])
                         for t in range(tasks)])
        assert got[metric] == pytest.approx(naive)
        assert got[metric] == pytest.approx(
            rliable_metrics.probability_of_improvement(x[..., metric], y[..., metric]))
    per_task = improvement_per_task_and_overall(x, y).reshape(-1, 2)
    assert per_task[-1] == pytest.approx(per_task[:-1].mean(axis=0))


def _scores(seed: int, shape: tuple[int, ...]) -> np.ndarray:
    return np.random.default_rng(seed).random(shape)


def test_intervals_hold_their_estimate_and_narrow_with_more_seeds():
    few, many = _scores(1, (4, 2, 2)), _scores(1, (40, 2, 2))
    widths = []
    for scores in (few, many):
        per_task, overall = estimates(iqm_per_task_and_overall, [scores], FAST)
        for estimate in [e for task in per_task for e in task] + overall:
            assert estimate.low <= estimate.value <= estimate.high
            assert estimate.low >= 0.0 and estimate.high <= 1.0
        widths.append(overall[0].high - overall[0].low)
    assert widths[1] < widths[0]
    per_task, overall = estimates(improvement_per_task_and_overall,
                                  [few, few[:3]], FAST)
    for estimate in [e for task in per_task for e in task] + overall:
        assert estimate.low <= estimate.value <= estimate.high


def test_the_bootstrap_is_deterministic_and_leaves_numpys_generator_alone():
    scores = _scores(2, (5, 3, 2))
    np.random.seed(123)
    before = np.random.random()
    np.random.seed(123)
    first = estimates(iqm_per_task_and_overall, [scores], FAST)
    assert np.random.random() == before  # the global generator is given back as it was
    np.random.seed(7)  # another global state: the same intervals all the same
    assert estimates(iqm_per_task_and_overall, [scores], FAST) == first
    other = estimates(iqm_per_task_and_overall, [scores], StatisticsConfig(reps=300, seed=1))
    assert other != first  # the seed is the bootstrap's


def test_one_seed_gives_no_interval_and_two_seeds_give_one():
    per_task, overall = estimates(iqm_per_task_and_overall, [_scores(3, (1, 2, 2))], FAST)
    assert per_task[0][0].low is None and overall[0].high is None
    assert "no CI: 1 seed" in overall[0].text()
    assert verdict(overall[0]) == "no CI (1 seed)"
    per_task, _ = estimates(improvement_per_task_and_overall,
                            [_scores(3, (2, 1, 2)), _scores(4, (2, 1, 2))], FAST)
    assert per_task[0][0].low is not None and per_task[0][0].high is not None


@pytest.mark.parametrize(("estimate", "words"), [
    (Estimate(0.62, 0.45, 0.80), "within noise"),
    (Estimate(0.50, 0.50, 0.50), "within noise"),  # identical runs
    (Estimate(0.90, 0.51, 1.00), "better"),
    (Estimate(0.10, 0.00, 0.49), "worse"),
    (Estimate(1.00), "no CI (1 seed)"),
    (Estimate(None), "—"),
])
def test_verdict_reads_the_interval_against_one_half(estimate, words):
    assert verdict(estimate) == words


CURVES = {  # per method: the success curve of seed s is base + s * spread
    "tdqn": (0.1, 0.05), "tdqn-vis": (0.12, 0.05), "tdqn-vas": (0.5, 0.02),
    "tdqn-vias": (0.8, 0.02),
}


def _grid(tiny, root: Path, tasks=("setup-table", "prepare-food"), seeds=range(4)) -> None:
    for task in tasks:
        for method, (base, spread) in CURVES.items():
            critic = None if method == "tdqn" else "oracle"
            for seed in seeds:
                level = base + seed * spread
                fake_run(tiny, root / f"{task}/{method}/{critic}/seed{seed}",
                         [(0, 0.0), (100, level / 2), (200, level)], task=task,
                         method=method, critic=critic, seed=seed, steps=200)


def test_section_statistics_of_a_grid(tmp_path, tiny):
    _grid(tiny, tmp_path)
    groups = group_runs(load_runs(tmp_path))
    stats = section_statistics(groups, FAST)
    cells = {(c.task, c.method): c for c in stats.cells}
    assert len(cells) == 4 * 2 + 4  # per task, and over both tasks
    vias = cells[("setup-table", "tdqn-vias")]
    finals = 0.8 + 0.02 * np.arange(4)
    assert vias.final.value == pytest.approx(naive_iqm(finals))
    assert vias.seeds == [0, 1, 2, 3]
    assert cells[(None, "tdqn-vias")].final.value == pytest.approx(naive_iqm([finals] * 2))
    pairs = {(c.task, c.x, c.y): c for c in stats.comparisons}
    assert verdict(pairs[("setup-table", "TDQN+VIAS [oracle]", "TDQN")].final) == "better"
    assert verdict(pairs[("setup-table", "TDQN+VIS [oracle]", "TDQN")].auc) == "within noise"
    assert verdict(pairs[("setup-table", "TDQN+VIAS [oracle]", "TDQN+VAS [oracle]")].auc) \
        == "better"
    assert verdict(pairs[(None, "TDQN+VIAS [oracle]", "TDQN+VIS [oracle]")].final) == "better"
    assert pairs[("prepare-food", "TDQN+VIAS [oracle]", "TDQN")].final.value == 1.0
    # every method against TDQN on each task (3 x 2), VIAS against VIS and VAS (2 x 2), and
    # each of the 5 over both tasks
    assert len(stats.comparisons) == 6 + 4 + 5
    again = section_statistics(group_runs(load_runs(tmp_path)), FAST)
    assert again.as_dict() == stats.as_dict()


def test_comparisons_pair_vias_with_vis_and_vas_of_the_same_critic(tmp_path, tiny):
    for method, critic in (("tdqn", None), ("tdqn-vias", "oracle"), ("tdqn-vis", "oracle"),
                           ("tdqn-vas", "random"), ("tdqn-vias", "random")):
        fake_run(tiny, tmp_path / f"{method}/{critic}", [(0, 0.0), (100, 0.5)],
                 method=method, critic=critic, steps=100)
    labels = {(x.label, y.label) for x, y in comparison_pairs(group_runs(load_runs(tmp_path)))}
    assert labels == {
        ("TDQN+VIAS [oracle]", "TDQN"), ("TDQN+VIS [oracle]", "TDQN"),
        ("TDQN+VAS [random]", "TDQN"), ("TDQN+VIAS [random]", "TDQN"),
        ("TDQN+VIAS [oracle]", "TDQN+VIS [oracle]"), ("TDQN+VIAS [random]", "TDQN+VAS [random]"),
    }


def test_tasks_with_different_seed_counts_get_no_all_tasks_row(tmp_path, tiny):
    _grid(tiny, tmp_path, tasks=("setup-table",), seeds=range(3))
    _grid(tiny, tmp_path, tasks=("prepare-food",), seeds=range(2))
    stats = section_statistics(group_runs(load_runs(tmp_path)), FAST)
    assert {c.task for c in stats.cells} == {"setup-table", "prepare-food"}
    assert {c.task for c in stats.comparisons} == {"setup-table", "prepare-food"}
    two = next(c for c in stats.cells if c.task == "prepare-food" and c.method == "tdqn")
    assert len(two.seeds) == 2 and two.auc.low is not None


def test_runs_without_a_finite_score_are_left_out(tmp_path, tiny):
    _grid(tiny, tmp_path, tasks=("setup-table",), seeds=range(3))
    runs = [r for r in load_runs(tmp_path) if r.config.method == "tdqn"]
    broken = runs[0]
    runs[0] = Run(broken.path, broken.relpath, broken.config, broken.steps,
                  np.array([0.0, 0.1, np.nan]), broken.rows, True, broken.result)
    unevaluated = Run(broken.path, "x", dataclasses.replace(broken.config, seed=9),
                      np.zeros(0), np.zeros(0), [], False, None)
    (group,) = group_runs([*runs, unevaluated])
    assert run_scores(group).shape == (2, 2)
    (cell,) = section_statistics([group], FAST).cells
    assert cell.seeds == [1, 2]  # the seeds of the scores
    assert np.isfinite(cell.auc.value) and cell.auc.low is not None
