"""Multi-step transitions (``n_step``) against a naive oracle, and their TD target."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from agent_testlib import ARITY
from hypothesis import given, settings
from hypothesis import strategies as st

from vias.agent import losses
from vias.agent.network import Heads, arity_tensor
from vias.agent.replay import Transition, collate
from vias.agent.replay.n_step import NStepFolder

GAMMA = 0.9


def episode(rewards: list[float], terminated: bool) -> list[Transition]:
    """One-step transitions t = 0..T-1 with o_t = [t + 1] (o_T = [T + 1]), action (t, 0, 0),
    f = t / 100; only the last may be terminal."""
    last = len(rewards) - 1
    return [
        Transition(obs=[t + 1], action=(t, 0, 0), reward=r, next_obs=[t + 2],
                   terminated=terminated and t == last, next_admissible=[[t, 0, 0]],
                   f=t / 100, admissible=[[t, 0, 0]], f_admissible=[t / 100])
        for t, r in enumerate(rewards)
    ]


def naive(rewards: list[float], terminated: bool, n: int) -> list[tuple]:
    """(obs, reward, next_obs, terminated, k) of each step's N-step transition, summed by hand."""
    T = len(rewards)
    out = []
    for t in range(T):
        k = min(n, T - t)
        reward = sum(GAMMA ** i * rewards[t + i] for i in range(k))
        out.append((t + 1, reward, t + k + 1, terminated and t + k == T, k))
    return out


def folded(folder: NStepFolder, steps: list[Transition]) -> list[Transition]:
    out = []
    for t, step in enumerate(steps):
        out += folder.push(step, episode_over=t == len(steps) - 1)
    return out


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 5),
    episodes=st.lists(
        st.tuples(st.lists(st.sampled_from([0.0, 0.5, 1.0, -0.1]), min_size=1, max_size=9),
                  st.booleans()),
        min_size=1, max_size=4),
)
def test_folded_transitions_match_the_discounted_sums_episode_by_episode(n, episodes):
    folder = NStepFolder(n, GAMMA)
    for rewards, terminated in episodes:  # one folder across episodes: nothing leaks over
        got = folded(folder, episode(rewards, terminated))
        assert not folder.pending
        want = naive(rewards, terminated, n)
        assert [(int(t.obs[0]), int(t.next_obs[0]), t.terminated, t.bootstrap_steps)
                for t in got] == [(o, o2, term, k) for o, _, o2, term, k in want]
        for t, (_, reward, _, _, _) in zip(got, want, strict=True):
            assert math.isclose(t.reward, reward, rel_tol=1e-12, abs_tol=1e-12)
            step = int(t.obs[0]) - 1  # the first step's action and critic values stay
            assert t.action == (step, 0, 0) and t.f == step / 100
            assert t.f_admissible.tolist() == [step / 100]
            assert t.next_admissible.tolist() == [[int(t.next_obs[0]) - 2, 0, 0]]


def test_one_step_passes_each_transition_through_unchanged():
    folder = NStepFolder(1, GAMMA)
    step = episode([0.0, 1.0], True)[0]
    assert folder.push(step, episode_over=False) == [step]


def test_nothing_is_released_before_n_steps_unless_the_episode_ends():
    folder = NStepFolder(3, GAMMA)
    steps = episode([0.0, 0.0, 0.0, 1.0], True)
    assert folder.push(steps[0], False) == [] and folder.push(steps[1], False) == []
    assert [t.bootstrap_steps for t in folder.push(steps[2], False)] == [3]
    assert [t.bootstrap_steps for t in folder.push(steps[3], True)] == [3, 2, 1]


def test_the_waiting_steps_survive_a_checkpoint():
    steps = episode([0.0, 0.0, 0.5, 0.0, 1.0], True)
    whole = folded(NStepFolder(3, GAMMA), steps)
    first = NStepFolder(3, GAMMA)
    out = first.push(steps[0], False) + first.push(steps[1], False)
    second = NStepFolder(3, GAMMA)
    second.load_state_dict(first.state_dict())
    for t, step in enumerate(steps[2:], start=2):
        out += second.push(step, episode_over=t == len(steps) - 1)
    assert [t.to_dict().keys() for t in out] == [t.to_dict().keys() for t in whole]
    assert [(t.reward, t.bootstrap_steps, int(t.obs[0])) for t in out] == [
        (t.reward, t.bootstrap_steps, int(t.obs[0])) for t in whole]


def test_bad_n_and_bad_bootstrap_steps_are_refused():
    with pytest.raises(ValueError, match="n_step must be >= 1"):
        NStepFolder(0, GAMMA)
    with pytest.raises(ValueError, match="bootstrap_steps must be >= 1"):
        Transition(obs=[1], action=(0, 0, 0), reward=0.0, next_obs=[2], terminated=False,
                   next_admissible=[[0, 0, 0]], bootstrap_steps=0)


def test_a_checkpointed_transition_without_the_field_is_one_step():
    saved = episode([1.0], True)[0].to_dict()
    del saved["bootstrap_steps"]
    assert Transition.from_dict(saved).bootstrap_steps == 1


def test_the_target_bootstraps_with_gamma_to_the_k():
    arity = arity_tensor(ARITY)
    heads = Heads(torch.tensor([[0.1, 0.2, 0.3, 0.4, 0.5]]).repeat(3, 1),
                  torch.zeros(3, 9), torch.zeros(3, 9))
    rows = torch.tensor([0, 1, 2])
    actions = torch.tensor([[2, 0, 0]] * 3)  # Q_target(o', a') = 0.3 (arity 0)
    batch = collate([Transition(obs=[1], action=(0, 0, 0), reward=0.25, next_obs=[2],
                                terminated=False, next_admissible=[[2, 0, 0]],
                                bootstrap_steps=k) for k in (1, 2, 3)], np.arange(3))
    assert batch.bootstrap_steps.tolist() == [1.0, 2.0, 3.0]
    y = losses.td_targets(heads, rows, rows, actions, arity, batch.rewards, batch.terminated,
                          GAMMA, bootstrap_steps=batch.bootstrap_steps)
    torch.testing.assert_close(y, torch.tensor([0.25 + 0.3 * GAMMA ** k for k in (1, 2, 3)]))
    one_step = losses.td_targets(heads, rows, rows, actions, arity, batch.rewards,
                                 batch.terminated, GAMMA)
    with_ones = losses.td_targets(heads, rows, rows, actions, arity, batch.rewards,
                                  batch.terminated, GAMMA, bootstrap_steps=torch.ones(3))
    assert torch.equal(one_step, with_ones)
