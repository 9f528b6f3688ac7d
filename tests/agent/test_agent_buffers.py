"""Uniform and reward-split replay, Transition, and the collate into a Batch."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import torch
from agent_testlib import random_admissible, random_transition

from vias.agent import (
    AgentConfig,
    PrioritizedReplay,
    RewardSplitReplay,
    Transition,
    UniformReplay,
    collate,
    make_replay,
)


def test_uniform_capacity_wrap_and_uniform_sampling():
    rng = np.random.default_rng(0)
    buf = UniformReplay(10)
    ts = [random_transition(rng) for _ in range(25)]
    for t in ts:
        buf.add(t)
    assert len(buf) == 10
    assert {id(t) for t in buf.storage.items} == {id(t) for t in ts[15:]}  # the 10 newest
    counts = np.bincount(buf.sample_indices(20_000, np.random.default_rng(1)), minlength=10)
    assert counts.min() > 1800 and counts.max() < 2200  # ~2000 each
    batch = buf.sample(7, rng)
    assert torch.equal(batch.weights, torch.ones(7))


def test_reward_split_keeps_positive_apart_and_samples_fraction():
    rng = np.random.default_rng(0)
    buf = RewardSplitReplay(20, positive_fraction=0.25)
    for i in range(60):
        buf.add(random_transition(rng, reward=1.0 if i % 10 == 0 else 0.0))
    assert len(buf.positive) == 6 and len(buf.rest) == 20  # positive ring not overwritten
    idx = buf.sample_indices(64, rng)
    assert np.sum(idx >= buf.capacity) == 16
    batch = buf.sample(64, rng)
    assert (batch.rewards > 0).sum().item() == 16


def test_reward_split_falls_back_when_one_part_is_empty():
    rng = np.random.default_rng(0)
    buf = RewardSplitReplay(5, positive_fraction=0.5)
    for _ in range(3):
        buf.add(random_transition(rng, reward=0.0))
    assert np.all(buf.sample_indices(8, rng) < 5)
    only_pos = RewardSplitReplay(5)
    only_pos.add(random_transition(rng, reward=1.0))
    assert np.all(only_pos.sample_indices(8, rng) >= 5)


@pytest.mark.parametrize("kind", ["uniform", "reward_split", "prioritized"])
def test_state_dict_is_plain_data_and_round_trips(kind):
    rng = np.random.default_rng(4)
    buf = make_replay(AgentConfig(replay=kind, buffer_size=12))
    for _ in range(17):
        buf.add(random_transition(rng))
    blob = pickle.dumps(buf.state_dict())
    other = make_replay(AgentConfig(replay=kind, buffer_size=12))
    other.load_state_dict(pickle.loads(blob))
    assert len(other) == len(buf)
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    a, b = buf.sample(9, r1), other.sample(9, r2)
    np.testing.assert_array_equal(a.indices, b.indices)
    for name in ("obs_tokens", "actions", "rewards", "next_tokens", "next_actions", "terminated"):
        assert torch.equal(getattr(a, name), getattr(b, name)), name
    assert torch.equal(a.f.isnan(), b.f.isnan())
    assert other.state_dict().keys() == buf.state_dict().keys()


def test_state_dict_rejects_other_kind():
    state = UniformReplay(4).state_dict()
    with pytest.raises(ValueError, match="kind"):
        PrioritizedReplay(4).load_state_dict(state)


def test_shared_observation_arrays_stay_shared_through_pickle():
    obs = np.arange(2, 9)
    obs.setflags(write=False)
    t1 = Transition(obs, (0, 1, 0), 0.0, obs, False, np.zeros((0, 3), np.int64))
    assert t1.obs is obs  # read-only int64 arrays (the tokenizer's) are not copied
    buf = UniformReplay(3)
    buf.add(t1)
    buf.add(Transition(obs, (0, 2, 0), 0.0, obs, False, [[0, 1, 0]]))
    other = UniformReplay(3)
    other.load_state_dict(pickle.loads(pickle.dumps(buf.state_dict())))
    items = other.storage.items
    assert items[0].obs is items[1].obs is items[0].next_obs
    assert not items[0].obs.flags.writeable


def test_transition_validates_and_copies_writable_arrays():
    obs = np.array([3, 4, 5])
    t = Transition(obs, (1, 2, 3), 1, obs, 0, [[1, 2, 3]])
    obs[0] = 99
    assert t.obs[0] == 3 and t.reward == 1.0 and t.terminated is False
    assert math.isnan(t.f) and t.admissible.shape == (0, 3)
    with pytest.raises(ValueError):
        Transition(obs, (1, 2, 3), 0.0, obs, False, np.zeros((2, 2)))


def test_collate_dedups_pads_and_flattens():
    o1, o2 = np.array([5, 6, 7]), np.array([8])
    adm_a = np.array([[0, 1, 0], [1, 2, 3]])
    adm_b = np.array([[2, 0, 0]])
    ts = [
        Transition(o1, (0, 1, 0), 0.0, o2, False, adm_a, f=0.5, admissible=adm_b),
        Transition(o2, (2, 0, 0), 1.0, o1, True, adm_b),
        Transition(o1, (1, 2, 3), 0.0, o2, False, np.zeros((0, 3))),
    ]
    b = collate(ts, np.array([4, 7, 9]), np.array([0.5, 1.0, 0.25]))
    assert b.obs_tokens.tolist() == [[5, 6, 7], [8, 0, 0]] and b.obs_lengths.tolist() == [3, 1]
    assert b.obs_index.tolist() == [0, 1, 0]
    assert b.next_tokens.tolist() == [[8, 0, 0], [5, 6, 7]] and b.next_index.tolist() == [0, 1, 0]
    assert b.next_keys == [o2.tobytes(), o1.tobytes()]
    assert b.next_row.tolist() == [0, 0, 1]
    assert b.next_actions.tolist() == [[0, 1, 0], [1, 2, 3], [2, 0, 0]]
    assert b.adm_row.tolist() == [0] and b.adm_actions.tolist() == [[2, 0, 0]]
    assert b.terminated.tolist() == [0.0, 1.0, 0.0] and b.rewards.tolist() == [0.0, 1.0, 0.0]
    assert b.f[0].item() == 0.5 and b.f[1:].isnan().all()
    assert b.weights.tolist() == [0.5, 1.0, 0.25] and b.indices.tolist() == [4, 7, 9]
    assert b.actions.dtype == torch.long and len(b) == 3


def test_sample_errors():
    with pytest.raises(ValueError, match="empty"):
        UniformReplay(3).sample(2, np.random.default_rng(0))
    buf = UniformReplay(3)
    buf.add(random_transition(np.random.default_rng(0)))
    with pytest.raises(ValueError, match="batch_size"):
        buf.sample(0, np.random.default_rng(0))
    with pytest.raises(TypeError):
        buf.add({"obs": [1]})


def test_collate_aligns_the_critic_values_of_the_admissible_actions():
    rng = np.random.default_rng(4)
    fields = {**random_transition(rng).to_dict(), "admissible": random_admissible(rng, 3)}
    asked = Transition(**{**fields, "f_admissible": [0.1, 0.5, 0.9]})
    not_asked = random_transition(rng)
    batch = collate([not_asked, asked], np.arange(2))
    first = batch.adm_row == 0
    assert torch.isnan(batch.adm_f[first]).all()
    np.testing.assert_allclose(
        batch.adm_f[~first].numpy(), asked.f_admissible.astype(np.float32)
    )
    with pytest.raises(ValueError, match="f_admissible has 1 values"):
        Transition(**{**asked.to_dict(), "f_admissible": [0.5]})
