from __future__ import annotations

import pytest

from vias.agent import AgentConfig, make_policy, make_replay
from vias.agent.replay import PrioritizedReplay, RewardSplitReplay, UniformReplay


@pytest.mark.parametrize(
    ("field", "value", "allowed"),
    [
        ("gamma", 1.5, "[0, 1]"),
        ("gamma", -0.1, "[0, 1]"),
        ("gamma", float("nan"), "a number"),
        ("lr", 0.0, "> 0"),
        ("batch_size", 0, ">= 1"),
        ("batch_size", 2.5, "integer"),
        ("batch_size", True, "integer"),
        ("update_every", 0, ">= 1"),
        ("target_sync_every", 0, ">= 1"),
        ("grad_clip_norm", -1.0, "> 0"),
        ("temperature", -1.0, ">= 0"),
        ("greedy_episode_every", -1, ">= 0"),
        ("greedy_episode_every", 0.5, "integer"),
        ("n_step", 0, ">= 1"),
        ("n_step", 1.5, "integer"),
        ("per_alpha", 1.2, "[0, 1]"),
        ("per_beta_start", -0.5, "[0, 1]"),
        ("buffer_size", 0, ">= 1"),
        ("replay", "ring", "'prioritized'"),
        ("policy", "boltzmann", "'softmax'"),
        ("vas_lambda", -1.0, ">= 0"),
        ("vas_lambda", float("inf"), "finite"),
        ("positive_fraction", 2.0, "[0, 1]"),
        ("td_fit", "both", "'heads'"),
        ("critic_fit", "both", "'heads'"),
    ],
)
def test_nonsense_raises_naming_field_and_range(field, value, allowed):
    with pytest.raises(ValueError) as err:
        AgentConfig(**{field: value})
    assert f"AgentConfig.{field}" in str(err.value) and allowed in str(err.value)


def test_defaults_and_dict_round_trip():
    cfg = AgentConfig()
    assert (cfg.gamma, cfg.lr, cfg.batch_size, cfg.buffer_size, cfg.grad_clip_norm) == (
        0.9,
        1e-3,
        32,
        50_000,
        5.0,
    )
    assert (cfg.per_alpha, cfg.per_beta_start, cfg.replay, cfg.validity_loss_weight) == (
        0.6,
        0.4,
        "prioritized",
        0.0,
    )
    assert AgentConfig.from_dict(cfg.to_dict()) == cfg
    assert AgentConfig(grad_clip_norm=float("inf")).grad_clip_norm == float("inf")
    with pytest.raises(ValueError, match="unknown field"):
        AgentConfig.from_dict({"gama": 0.9})


def test_factories_follow_config():
    assert isinstance(make_replay(AgentConfig()), PrioritizedReplay)
    assert isinstance(make_replay(AgentConfig(replay="uniform")), UniformReplay)
    split = make_replay(AgentConfig(replay="reward_split", positive_fraction=0.3))
    assert isinstance(split, RewardSplitReplay) and split.positive_fraction == 0.3
    per = make_replay(AgentConfig(per_alpha=0.5, per_beta_steps=7, buffer_size=9))
    assert (per.alpha, per.beta_steps, per.capacity) == (0.5, 7, 9)
    assert make_policy(AgentConfig(policy="epsilon_greedy")).epsilon == 1.0
    assert make_policy(AgentConfig(), greedy=True).mode == "greedy"


def test_every_agent_field_has_its_line_of_help():
    """`vias train --help` shows each field with a sentence, not a bare default."""
    import dataclasses

    missing = [f.name for f in dataclasses.fields(AgentConfig) if not f.metadata.get("help")]
    assert missing == []
