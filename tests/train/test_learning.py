"""Real learning signals, asserted on the evaluation metric (minutes, not seconds)."""

import multiprocessing

import numpy as np
import pytest

from vias.train.config import RunConfig
from vias.train.loop import train


@pytest.mark.slow
def test_tdqn_learns_setup_table_from_rewards_alone(tmp_path):
    # held out: its 20-step episodes give more episodes per step than the paper protocol's 30
    # (there TDQN's first success in evaluation comes at about 9,000 steps)
    config = RunConfig(task="setup-table", method="tdqn", steps=6000, eval_every=500, seed=0,
                       protocol="heldout")
    rows = train(config, tmp_path / "tdqn", quiet=True).metrics
    success = [row["success_rate"] for row in rows]
    assert success[0] == 0.0  # an untrained greedy policy never finishes
    assert max(success[1:]) >= 0.3, success


@pytest.mark.slow
def test_vis_with_the_exact_oracle_starts_warm(tmp_path):
    config = RunConfig(task="setup-table", method="tdqn-vis", critic="oracle", steps=0,
                       eval_episodes=20, seed=0)
    (row,) = train(config, tmp_path / "vis", quiet=True).metrics
    assert row["step"] == 0
    assert row["success_rate"] >= 0.9
    assert row["mean_length"] <= 1.5 * row["optimal_length"]


def _success_curve(config: RunConfig, out: str) -> list[float]:
    return [row["success_rate"] for row in train(config, out, quiet=True).metrics]


@pytest.mark.slow
def test_vis_with_the_exact_oracle_keeps_its_head_start_when_td_begins(tmp_path):
    # The onset dip (docs/onset-dip.md): with a fresh Adam the first TD update moved every
    # weight by about lr, and one update took Prepare Food from 0.97 to 0.47. The method
    # guarantees the mean over seeds, not one seed's float path: 3 seeds, 30 episodes per
    # evaluation, two processes. Measured drop with the defaults: 0.01.
    configs = [RunConfig(task="prepare-food", method="tdqn-vis", critic="oracle", steps=1500,
                         eval_every=250, eval_episodes=30, seed=seed) for seed in (0, 1, 2)]
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        curves = pool.starmap(_success_curve, [(config, str(tmp_path / f"seed{config.seed}"))
                                               for config in configs])
    mean = np.mean(curves, axis=0)
    assert mean[0] >= 0.9, curves
    assert mean[1:].min() >= mean[0] - 0.15, curves  # the old defaults dropped 0.49
