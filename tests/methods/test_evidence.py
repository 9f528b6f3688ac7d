"""The critic's weight where the agent has its own evidence: n0 / (n0 + n(o, a))."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from vias.agent import AgentConfig, Transition
from vias.agent.learner import CriticPairWeights, TDQNLearner
from vias.agent.replay.base import collate
from vias.agent.replay.init_buffer import InitBuffer
from vias.methods import evidence

STEPS = st.lists(
    st.tuples(st.lists(st.integers(2, 6), min_size=1, max_size=3),
              st.tuples(st.integers(0, 2), st.integers(0, 2), st.integers(0, 2))),
    max_size=40,
)


@settings(max_examples=60, deadline=None)
@given(STEPS)
def test_counts_are_those_of_a_naive_counter_and_survive_a_checkpoint(steps):
    counts, naive = evidence.VisitCounts(), Counter()
    for obs, action in steps:
        counts.add(np.array(obs, dtype=np.int64), action)
        naive[(tuple(obs), action)] += 1
    restored = evidence.VisitCounts()
    restored.load_state_dict(counts.state_dict())
    for table in (counts, restored):
        assert len(table) == len(naive)
        for (obs, action), n in naive.items():
            key = np.array(obs, dtype=np.int64).tobytes()
            got = table.visits([key], torch.zeros(1, dtype=torch.long), torch.tensor([action]))
            assert got.tolist() == [n]


def _transition(obs, action, admissible):
    return Transition(obs=np.array(obs), action=action, reward=0.0, next_obs=np.array([2, 3]),
                      terminated=False, next_admissible=np.array([[0, 1, 0]]),
                      admissible=np.array(admissible), f_admissible=np.full(len(admissible), 0.5))


def test_weights_of_a_batch_and_of_d_init_follow_the_agents_own_tries():
    counts = evidence.VisitCounts()
    for _ in range(3):
        counts.add(np.array([4, 5, 6]), (1, 2, 0))
    counts.add(np.array([4, 5]), (1, 2, 0))
    counts.add(np.array([4, 5, 6]), (0, 1, 0))
    batch = collate([_transition([4, 5, 6], (1, 2, 0), [[0, 1, 0], [1, 2, 0], [1, 3, 0]]),
                     _transition([4, 5], (0, 1, 0), [[0, 1, 0], [1, 2, 0]])], np.arange(2))
    admissible, taken = evidence.batch_critic_weights(counts, batch, prior_visits=2.0)
    # n per admissible action: o1: 1, 3, 0; o2: 0, 1
    assert admissible.tolist() == pytest.approx([2 / 3, 2 / 5, 1.0, 1.0, 2 / 3])
    assert taken.tolist() == pytest.approx([2 / 5, 1.0])

    buffer = InitBuffer()
    buffer.add(np.array([4, 5, 6]), np.array([[1, 2, 0], [2, 0, 0]]), np.array([0.9, 0.1]))
    init = buffer.sample(1, np.random.default_rng(0))
    assert evidence.init_critic_weights(counts, init, 2.0).tolist() == pytest.approx([2 / 5, 1])


def _learner():
    config = AgentConfig(hidden_size=16, embedding_dim=8, vas_actions="admissible")
    return TDQNLearner(config, vocab_size=10, n_templates=3, n_objects=4,
                       template_arity=[1, 1, 0], seed=0)


def _gradients(pairs):
    learner = _learner()
    batch = collate([_transition([4, 5, 6], (1, 2, 0), [[0, 1, 0], [1, 2, 0], [1, 3, 0]]),
                     _transition([4, 5], (0, 1, 0), [[0, 1, 0], [1, 2, 0]])], np.arange(2))
    buffer = InitBuffer()
    buffer.add(np.array([4, 7]), np.array([[1, 2, 0], [2, 0, 0]]), np.array([0.9, 0.1]))
    init = buffer.sample(1, np.random.default_rng(0))
    learner.optimizer.step = lambda: None  # keep the parameters: compare the gradients
    stats = learner.update(batch, init, pairs=pairs(batch, init))
    return stats, [p.grad.clone() for p in learner.online.parameters() if p.grad is not None]


def test_unit_weights_are_the_constant_critic_and_zero_weights_leave_td_alone():
    plain, plain_grads = _gradients(lambda batch, init: None)
    ones, ones_grads = _gradients(lambda batch, init: CriticPairWeights(
        torch.ones(len(batch.adm_row)), torch.ones(len(batch)), torch.ones(len(init))))
    assert ones["loss"] == plain["loss"]
    assert all(torch.equal(a, b) for a, b in zip(plain_grads, ones_grads, strict=True))
    zeros, _ = _gradients(lambda batch, init: CriticPairWeights(
        torch.zeros(len(batch.adm_row)), torch.zeros(len(batch)), torch.zeros(len(init))))
    assert zeros["vas_loss"] == 0.0 and zeros["init_loss"] == 0.0
    assert zeros["loss"] == pytest.approx(zeros["td_loss"])  # importance weights are 1 here
    assert plain["vas_loss"] > 0 and plain["init_loss"] > 0


# -- the critic's agreement with the returns -----------------------------------------------
@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from([0.0, 0.0, 1.0]), min_size=1, max_size=12),
       st.floats(0.0, 1.0))
def test_discounted_returns_are_the_naive_sums(rewards, gamma):
    naive = [sum(gamma ** k * r for k, r in enumerate(rewards[t:])) for t in range(len(rewards))]
    np.testing.assert_allclose(evidence.discounted_returns(rewards, gamma), naive, atol=1e-12)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([0.1, 0.2, 0.5, 0.9]),
                          st.sampled_from([0.0, 0.0, 0.81, 0.9, 1.0])), min_size=3, max_size=40))
def test_rank_correlation_is_spearmans_rho_with_ties(pairs):
    from scipy.stats import spearmanr

    x, y = zip(*pairs, strict=True)
    got = evidence.rank_correlation(x, y)
    if len(set(x)) == 1 or len(set(y)) == 1:
        assert np.isnan(got)
    else:
        assert got == pytest.approx(spearmanr(x, y).statistic, abs=1e-9)


def test_the_agreement_weight_turns_down_only_a_ranking_against_the_returns():
    weight = evidence.agreement_weight
    assert weight(0.6, 0.2) == weight(0.0, 0.2) == weight(float("nan"), 0.2) == 1.0
    assert weight(-0.05, 0.2) == pytest.approx(0.75)
    assert weight(-0.2, 0.2) == weight(-0.9, 0.2) == 0.0


def test_pairs_enter_when_their_episode_ends_and_survive_a_checkpoint():
    agreement = evidence.ReturnAgreement(gamma=0.5)
    agreement.add_step(0.2, 0.0, False)
    agreement.add_step(float("nan"), 0.0, False)  # not asked: no pair
    assert len(agreement) == 0  # its return is not known yet
    agreement.add_step(0.9, 1.0, True)
    assert agreement.values == [0.2, 0.9] and agreement.returns == [0.25, 1.0]
    agreement.add_step(0.4, 0.0, False)
    restored = evidence.ReturnAgreement(gamma=0.5)
    restored.load_state_dict(agreement.state_dict())
    for table in (agreement, restored):
        table.add_step(0.1, 0.0, True)  # a failed episode: returns 0
        assert table.values == [0.2, 0.9, 0.4, 0.1] and table.returns == [0.25, 1.0, 0.0, 0.0]
        assert table.correlation() > 0.5
