"""The metrics of one short TDQN+VIAS run, pinned: a change to the arithmetic shows here.

Every part of a run is in it: VIS (collection, Eq. 3, a DAgger round), acting, VAS on the
admissible actions, D_init in the loss, prioritized replay, the target cache, evaluation.
An optimisation that only reorders floating-point operations may still move these numbers;
when it does, first show that learning is unchanged (3 tasks x 3 seeds, curves within seed
noise: see the README's section on speed), then repin with

    python tests/train/test_pinned_metrics.py

which prints the new ``PINNED``. A change that should not touch the arithmetic must pass.
"""

from __future__ import annotations

import pytest

from vias.train.config import RunConfig
from vias.train.loop import train

COLUMNS = ("success_rate", "mean_return", "mean_length", "loss", "td_loss", "vas_loss",
           "init_loss", "mean_q")
# repinned when the defaults changed: TD warm-up, TD on the action value, the averaged greedy
# policy (docs/design/onset-dip.md); then VIS's fitted values shrunk by their trust (vis_trust;
# docs/design/critic-trust.md); then VIS ending with the average of its weights (vis_averaging
# 0.01; docs/design/learner.md); then the evidence trust (critic_trust = evidence: VAS's
# lambda whole for a critic whose ranking agrees with the returns, as this oracle's does) and
# the fit shrunk towards the critic's mean answer (vis_prior = critic: this short VIS fits
# poorly and shrinks far, so mean_q sits near the oracle's mean answer, 0.21 -> 0.71;
# docs/design/vias-ablation.md)
PINNED: list[dict[str, float | None]] = [
    {"success_rate": 0.0, "mean_return": 0.0, "mean_length": 30.0, "loss": None,
     "td_loss": None, "vas_loss": None, "init_loss": None, "mean_q": None},
    {"success_rate": 0.0, "mean_return": 0.0, "mean_length": 30.0,
     "loss": 0.0070318898651748896, "td_loss": 0.0012934016502605607,
     "vas_loss": 0.006762577113337242, "init_loss": 0.0017029427432974514,
     "mean_q": 0.7104945457898654},
    {"success_rate": 0.0, "mean_return": 0.0, "mean_length": 30.0,
     "loss": 0.003800541781820357, "td_loss": 0.0009573266201186925,
     "vas_loss": 0.005401097037829459, "init_loss": 0.0008345137460855767,
     "mean_q": 0.7058190047740937},
]


def pinned_run(out) -> list[dict]:
    config = RunConfig(task="setup-table", method="tdqn-vias", critic="oracle:0.05", seed=0,
                       steps=400, eval_every=200, eval_episodes=3, checkpoint_every=400)
    config.agent.learning_starts = 100
    config.agent.batch_size = 16
    config.agent.init_batch = 4
    config.shaping.vis_observations = 60
    config.shaping.vis_updates = 20
    config.shaping.vis_rounds = 2
    config.shaping.vis_round_observations = 20
    config.shaping.vis_batch = 16
    rows = train(config, out, quiet=True).metrics
    return [{name: row[name] for name in COLUMNS} for row in rows]


def test_a_short_run_gives_the_pinned_metrics(tmp_path):
    rows = pinned_run(tmp_path / "run")
    assert len(rows) == len(PINNED)
    for row, pinned in zip(rows, PINNED, strict=True):
        for name in COLUMNS:
            if pinned[name] is None:
                assert row[name] is None, name
            else:
                assert row[name] == pytest.approx(pinned[name], rel=1e-6, abs=1e-9), name


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        print("PINNED = [")
        for row in pinned_run(folder + "/run"):
            print("    {" + ", ".join(f'"{k}": {v!r}' for k, v in row.items()) + "},")
        print("]")
