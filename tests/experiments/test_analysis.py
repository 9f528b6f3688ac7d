"""Curve statistics: bootstrap bands, steps to a threshold, AUC, grouping by variant."""

from __future__ import annotations

import numpy as np
import pytest
from experiments_testlib import fake_run

from vias.experiments.analysis import (
    aggregate,
    bootstrap_band,
    group_runs,
    load_runs,
    normalised_auc,
    ratio_to_tdqn,
    steps_to_reach,
)


def test_bootstrap_band_brackets_the_mean():
    rng = np.random.default_rng(1)
    for seeds in (2, 3, 5, 10):
        values = rng.random((seeds, 7))
        values[:, 0] = 0.0  # a point where every seed agrees
        mean, low, high = bootstrap_band(values)
        assert np.allclose(mean, values.mean(axis=0))
        assert np.all(low <= mean) and np.all(mean <= high)
        assert np.all(low >= values.min(axis=0) - 1e-12)
        assert np.all(high <= values.max(axis=0) + 1e-12)
        assert low[0] == high[0] == 0.0
    skewed = np.array([[0.0], [0.0], [0.0], [1.0]])
    mean, low, high = bootstrap_band(skewed)
    assert low[0] <= 0.25 <= high[0]


def test_bootstrap_band_shrinks_with_more_seeds_and_is_reproducible():
    rng = np.random.default_rng(2)
    few, many = rng.random((4, 1)), rng.random((64, 1))
    _, low_few, high_few = bootstrap_band(few)
    _, low_many, high_many = bootstrap_band(many)
    assert (high_many - low_many)[0] < (high_few - low_few)[0]
    assert np.array_equal(bootstrap_band(few)[1], low_few)


def test_one_seed_has_no_band():
    mean, low, high = bootstrap_band(np.array([[0.2, 0.5]]))
    assert np.array_equal(mean, low) and np.array_equal(mean, high)


@pytest.mark.parametrize(
    ("curve", "level", "expected"),
    [
        ([0.0, 0.2, 0.6, 0.95], 0.5, 2000),
        ([0.0, 0.2, 0.6, 0.95], 0.9, 3000),
        ([0.0, 0.5, 0.4, 0.6], 0.5, 1000),  # reaching it once counts, exactly the level too
        ([0.9, 0.1, 0.1, 0.1], 0.9, 0),
        ([0.0, 0.1, 0.89, 0.8], 0.9, None),
    ],
)
def test_steps_to_threshold(curve, level, expected):
    assert steps_to_reach([0, 1000, 2000, 3000], curve, level) == expected


def test_normalised_auc():
    steps = [0, 1000, 2000, 4000]
    assert normalised_auc(steps, [1, 1, 1, 1]) == pytest.approx(1.0)
    assert normalised_auc(steps, [0, 0, 0, 0]) == 0.0
    assert normalised_auc([0, 2000], [0.0, 1.0]) == pytest.approx(0.5)
    # non-uniform evaluation steps are weighted by the steps they span
    assert normalised_auc(steps, [0, 1, 1, 1]) == pytest.approx((500 + 1000 + 2000) / 4000)
    assert normalised_auc([0], [0.7]) == pytest.approx(0.7)
    assert normalised_auc([], []) is None


def test_groups_means_and_sample_efficiency(tmp_path, tiny):
    fake_run(tiny, tmp_path / "a0", [(0, 0.0), (100, 0.5), (200, 1.0)], method="tdqn", seed=0)
    fake_run(tiny, tmp_path / "a1", [(0, 0.0), (100, 0.0), (200, 0.8)], method="tdqn", seed=1)
    fake_run(tiny, tmp_path / "b0", [(0, 0.5), (100, 1.0), (200, 1.0)], method="tdqn-vias", seed=0)
    fake_run(tiny, tmp_path / "b1", [(0, 0.3), (100, 0.9), (200, 1.0)], method="tdqn-vias", seed=1)
    groups = group_runs(load_runs(tmp_path))
    tdqn, vias = groups
    assert (tdqn.method, vias.method) == ("tdqn", "tdqn-vias")
    assert tdqn.seeds == [0, 1] and tdqn.critic is None and vias.critic == "oracle"
    assert np.allclose(tdqn.mean, [0.0, 0.25, 0.9])
    assert tdqn.steps_to(0.5) == 200 and tdqn.steps_to(0.9) == 200
    assert vias.steps_to(0.3) == 0 and vias.steps_to(0.5) == 100 and vias.steps_to(0.9) == 100
    assert vias.success_at_zero == pytest.approx(0.4)
    assert tdqn.final_mean == pytest.approx(0.9) and tdqn.final_std == pytest.approx(0.1)
    ratios = ratio_to_tdqn(groups)
    assert ratios[id(vias)] == "0.50" and ratios[id(tdqn)] == "1.00"


def test_ratio_when_tdqn_never_reaches(tmp_path, tiny):
    fake_run(tiny, tmp_path / "a", [(0, 0.0), (1000, 0.2), (2000, 0.3)], method="tdqn")
    fake_run(tiny, tmp_path / "b", [(0, 0.0), (1000, 0.95), (2000, 1.0)], method="tdqn-vias")
    tdqn, vias = group_runs(load_runs(tmp_path))
    ratios = ratio_to_tdqn([tdqn, vias])
    assert ratios[id(vias)] == "< 0.50" and ratios[id(tdqn)] == "n/a"


def test_unequal_evaluation_steps_use_the_common_ones(tmp_path, tiny):
    fake_run(tiny, tmp_path / "a", [(0, 0.0), (100, 0.4), (200, 0.6)], seed=0)
    fake_run(tiny, tmp_path / "b", [(0, 0.2), (200, 0.8)], seed=1)
    (group,) = group_runs(load_runs(tmp_path))
    assert group.steps.tolist() == [0.0, 200.0]
    assert np.allclose(group.mean, [0.1, 0.7])
    assert aggregate(group.runs).finals.tolist() == [0.6, 0.8]


def test_variants_are_what_differs_within_a_method(tmp_path, tiny):
    from vias.agent.config import AgentConfig

    def agent(vas_lambda):
        return AgentConfig(hidden_size=32, embedding_dim=16, batch_size=16, learning_starts=40,
                           target_sync_every=50, buffer_size=2000, per_beta_steps=200,
                           vas_lambda=vas_lambda)

    curve = [(0, 0.0), (100, 1.0)]
    for k, value in enumerate((0.5, 2.0)):
        for seed in (0, 1):
            fake_run(tiny, tmp_path / f"v{k}s{seed}", curve, method="tdqn-vias", seed=seed,
                     agent=agent(value))
    fake_run(tiny, tmp_path / "tdqn", curve, method="tdqn", agent=agent(1.0))
    runs = load_runs(tmp_path)
    groups = group_runs(runs)
    variants = sorted(g.variant for g in groups if g.method == "tdqn-vias")
    assert variants == [(("vas_lambda", 0.5),), (("vas_lambda", 2.0),)]
    assert [g.variant for g in groups if g.method == "tdqn"] == [()]
    assert all(len(g.runs) == 2 for g in groups if g.method == "tdqn-vias")
    assert "vas_lambda=0.5" in next(g.label for g in groups if g.variant == variants[0])
