"""The cost estimate of a grid: its CPU model, VIS counted once per share, critic queries."""

from __future__ import annotations

import pytest

from vias.experiments import estimate
from vias.experiments.grid import SweepSpec
from vias.train.config import RunConfig

RATES = estimate.Rates(step=0.002, sample=0.0005)


def config(method: str, **fields) -> RunConfig:
    return RunConfig(task="setup-table", method=method, critic="oracle", **fields)


def test_a_run_costs_more_with_more_steps_a_larger_batch_and_vis():
    short, long = (estimate.run_seconds(config("tdqn", steps=s), RATES) for s in (1000, 20000))
    assert long > short
    big_batch = config("tdqn", steps=20000)
    big_batch.agent.batch_size *= 2
    assert estimate.run_seconds(big_batch, RATES) > long
    vias = estimate.run_seconds(config("tdqn-vias", steps=20000), RATES)
    no_vis = estimate.run_seconds(config("tdqn-vias", steps=20000), RATES, with_vis=False)
    assert vias - no_vis == pytest.approx(estimate.vis_seconds(config("tdqn-vias"), RATES))
    assert no_vis > long  # a pre-trained run updates with D_init in its loss
    # LLM-greedy learns nothing: its evaluation and start-up only
    greedy = estimate.run_seconds(config("llm-greedy", steps=20000), RATES)
    assert greedy < short


def test_vis_is_priced_once_for_the_runs_that_share_it():
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn-vis,tdqn-vias",
                            critics="oracle,random", seeds="0-1", steps=2000)
    runs = spec.expand()
    seconds = estimate.plan_seconds(runs, RATES)
    with_vis = [run.path for run in runs
                if seconds[run.path] > estimate.run_seconds(run.config, RATES, with_vis=False)]
    # one VIS per (task, critic, seed): 2 critics x 2 seeds, the first method of each
    assert len(with_vis) == 4 and all("/tdqn-vis/" in path for path in with_vis)


def test_critic_queries():
    assert estimate.critic_queries(config("tdqn")) == 0
    vas = estimate.critic_queries(config("tdqn-vas", steps=20000))
    vias = estimate.critic_queries(config("tdqn-vias", steps=20000))
    assert 0 < vas < vias  # VIS asks about every observation it collects
    sparse = config("tdqn-vas", steps=20000)
    sparse.shaping.query_every = 10
    assert estimate.critic_queries(sparse) == 2000
    greedy = config("llm-greedy", eval_episodes=30, max_episode_steps=20)
    assert estimate.critic_queries(greedy) == 600


def test_calibration_measures_both_rates_here():
    rates = estimate.calibrate(steps=80)
    assert rates.step > 0 and rates.sample > 0
    assert "ms a training step" in rates.line()
