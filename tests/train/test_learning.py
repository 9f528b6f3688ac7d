"""Real learning signals, asserted on the evaluation metric (minutes, not seconds)."""

import multiprocessing

import numpy as np
import pytest

from vias.train.config import RunConfig
from vias.train.loop import train


def _evaluations(config: RunConfig, out: str) -> list[dict]:
    return train(config, out, quiet=True).metrics


def _in_two_processes(configs: list[RunConfig], tmp_path) -> list[list[dict]]:
    """The evaluation rows of each config's run, two runs at a time."""
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        return pool.starmap(_evaluations, [
            (config, str(tmp_path / f"seed{config.seed}")) for config in configs])


def _column(runs: list[list[dict]], field: str) -> np.ndarray:
    """[seed, evaluation] values of one metric."""
    return np.array([[row[field] for row in rows] for rows in runs])


@pytest.mark.slow
def test_tdqn_learns_setup_table_from_rewards_alone(tmp_path):
    # Held out: its 20-step episodes give more episodes per step than the paper protocol's 30.
    # TDQN's first test successes come between 1,000 and 10,000 steps, at a step that moves
    # with the seed and with the last bits of the arithmetic (at 6,000 steps one seed's best
    # was 0.5 on one code path and 0.1 on an exact rewrite of it), so the test runs past the
    # onset and pools 5 seeds. Measured, the mean of the last 4 evaluations of seeds 0-4: at
    # the batch of 64, 0.50 0.60 0.38 0.85 0.28 (mean 0.52); at today's 32, 0.65 0.40 0.00
    # 0.70 0.33 (mean 0.42), where some 3 of the 5 average 0.24: 3 seeds and a bar of 0.25
    # would fail on another CPU's float path (benchmarks/learning_check.py,
    # docs/design/run-time.md). A learner that does not learn stays at 0.
    configs = [RunConfig(task="setup-table", method="tdqn", steps=10_000, eval_every=500,
                         seed=seed, protocol="heldout") for seed in range(5)]
    success = _column(_in_two_processes(configs, tmp_path), "success_rate")
    assert (success[:, 0] == 0.0).all(), success  # an untrained greedy policy never finishes
    assert success[:, -4:].mean() >= 0.2, success


@pytest.mark.slow
def test_vis_with_the_exact_oracle_keeps_its_head_start_when_td_begins(tmp_path):
    # The onset dip (docs/onset-dip.md): with a fresh Adam the first TD update moved every
    # weight by about lr, and one update took Prepare Food from 0.97 to 0.47. The method
    # guarantees the mean over seeds, not one seed's float path: 3 seeds, 30 episodes per
    # evaluation, two processes. Measured drop with the defaults: 0.01. Step 0 is also the
    # warm start itself: the greedy policy of the critic-fitted network finishes, and near
    # the shortest plan (measured: 1.03-1.22 x optimal, docs/results/head-start-avg/paper).
    configs = [RunConfig(task="prepare-food", method="tdqn-vis", critic="oracle", steps=1500,
                         eval_every=250, eval_episodes=30, seed=seed) for seed in (0, 1, 2)]
    runs = _in_two_processes(configs, tmp_path)
    curves = _column(runs, "success_rate")
    mean = curves.mean(0)
    assert mean[0] >= 0.9, curves
    length_ratio = _column(runs, "mean_length")[:, 0] / _column(runs, "optimal_length")[:, 0]
    assert length_ratio.mean() <= 1.5, length_ratio
    assert mean[1:].min() >= mean[0] - 0.15, curves  # the old defaults dropped 0.49
