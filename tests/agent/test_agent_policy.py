from __future__ import annotations

import numpy as np
import pytest
import torch
from agent_testlib import ARITY, N_OBJECTS, N_TEMPLATES, VOCAB, random_admissible, random_obs

from vias.agent import Policy, TDQNNetwork, linear_schedule, score_actions
from vias.agent.network import action_values
from vias.agent.policy import softmax_probs
from vias.agent.tokenizer import pad_sequences


def net():
    torch.manual_seed(0)
    return TDQNNetwork(VOCAB, N_TEMPLATES, N_OBJECTS, embedding_dim=8, hidden_size=16)


def test_score_actions_one_pass_matches_per_state_values():
    rng = np.random.default_rng(0)
    n = net()
    obs = [random_obs(rng) for _ in range(4)]
    adm = [random_admissible(rng) for _ in range(4)]
    scored = score_actions(n, obs, adm, ARITY)
    for o, a, q in zip(obs, adm, scored, strict=True):
        with torch.no_grad():
            heads = n(*pad_sequences([o]))
            want = action_values(
                heads, torch.zeros(len(a), dtype=torch.long), torch.as_tensor(a), ARITY
            )
        assert q.shape == (len(a),)
        np.testing.assert_allclose(q, want.double().numpy(), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("mode", ["softmax", "epsilon_greedy", "greedy"])
def test_chooses_only_admissible_rows_and_is_deterministic_given_seed(mode):
    rng = np.random.default_rng(1)
    n = net()
    states = [(random_obs(rng), random_admissible(rng, 4)) for _ in range(20)]
    runs = []
    for _ in range(2):
        pol = Policy(mode, temperature=0.5, epsilon=0.3, seed=42)
        runs.append([pol.act(n, o, a, ARITY) for o, a in states])
    assert runs[0] == runs[1]
    assert all(0 <= i < 4 for i in runs[0])


def test_softmax_frequencies_follow_softmax():
    q = np.array([0.1, 0.5, 0.2, 0.9, 0.0])
    pol = Policy("softmax", temperature=0.25, seed=7)
    n = 40_000
    counts = np.bincount([pol.select(q) for _ in range(n)], minlength=5)
    expected = np.exp(q / 0.25) / np.exp(q / 0.25).sum()
    sigma = np.sqrt(expected * (1 - expected) / n)
    assert np.all(np.abs(counts / n - expected) < 4 * sigma)


def test_temperature_to_zero_is_greedy():
    q = np.array([0.3, 0.31, 0.1])
    pol = Policy("softmax", temperature=1e-6, seed=0)
    assert {pol.select(q) for _ in range(200)} == {1}
    assert Policy("softmax", temperature=0.0).select(q) == 1
    assert softmax_probs(np.array([1e4, 0.0]), 1e-9).tolist() == [1.0, 0.0]  # no overflow
    tie = Policy("softmax", temperature=1e-9, seed=0)
    assert {tie.select(np.array([1.0, 1.0, 0.0])) for _ in range(200)} == {0, 1}


def test_epsilon_greedy_rate_and_greedy_mode():
    q = np.array([0.0, 1.0, 0.5, 0.2])
    pol = Policy("epsilon_greedy", epsilon=0.2, seed=3)
    picks = np.array([pol.select(q) for _ in range(20_000)])
    # greedy with prob 0.8, plus 0.2 / 4 from the uniform part
    assert abs(np.mean(picks == 1) - 0.85) < 0.015
    assert abs(np.mean(picks == 0) - 0.05) < 0.01
    assert Policy("greedy").select(q) == 1


def test_state_dict_resumes_the_same_random_stream():
    q = np.linspace(0, 1, 6)
    pol = Policy("softmax", temperature=0.5, seed=11)
    for _ in range(5):
        pol.select(q)
    state = pol.state_dict()
    a = [pol.select(q) for _ in range(30)]
    other = Policy()
    other.load_state_dict(state)
    assert [other.select(q) for _ in range(30)] == a
    assert other.temperature == 0.5 and other.mode == "softmax"


def test_linear_schedule_and_validation():
    assert linear_schedule(1.0, 0.1, 10, 0) == 1.0
    assert linear_schedule(1.0, 0.1, 10, 5) == pytest.approx(0.55)
    assert linear_schedule(1.0, 0.1, 10, 10) == 0.1 == linear_schedule(1.0, 0.1, 10, 99)
    with pytest.raises(ValueError):
        Policy("boltzmann")
    with pytest.raises(ValueError):
        Policy().select(np.array([]))
