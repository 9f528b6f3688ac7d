"""Real learning signals, asserted on the evaluation metric (minutes, not seconds)."""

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


@pytest.mark.slow
def test_vis_with_the_exact_oracle_keeps_its_head_start_on_prepare_food(tmp_path):
    # Before D_init stayed in the loss, this fell from 0.7 to 0.0 within the first 125
    # updates: TD fitted the states the near-random behaviour visits, and the values of the
    # states and actions it does not visit, those on the greedy path, drifted away.
    # Measured on the held-out protocol, which this test was written for. Under the paper
    # protocol (40-step episodes, smaller goals) the same run dips to 0.4 at step 500 before
    # coming back to 0.8-0.9 (0.9, 0.4, 0.8, 0.9, 0.8): not yet understood.
    config = RunConfig(task="prepare-food", method="tdqn-vis", critic="oracle", steps=2000,
                       eval_every=500, seed=0, protocol="heldout")
    rows = train(config, tmp_path / "vis", quiet=True).metrics
    success = [row["success_rate"] for row in rows]
    assert success[0] >= 0.8, success
    assert min(success[1:]) >= success[0] - 0.2, success
