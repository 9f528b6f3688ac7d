from __future__ import annotations

import pickle

import numpy as np
import pytest
from agent_testlib import random_transition

from vias.agent import PrioritizedReplay


def filled(capacity=50, n=None, seed=0, **kw) -> PrioritizedReplay:
    rng = np.random.default_rng(seed)
    buf = PrioritizedReplay(capacity, **kw)
    for _ in range(capacity if n is None else n):
        buf.add(random_transition(rng))
    return buf


def test_sampling_frequency_proportional_to_priority_power_alpha():
    buf = filled(capacity=8, alpha=0.7)
    td = np.array([0.0, 0.1, 0.5, 1.0, 2.0, 4.0, 0.05, 3.0])
    buf.update_priorities(np.arange(8), td)
    expected = (td + buf.eps) ** 0.7
    expected /= expected.sum()
    rng = np.random.default_rng(123)
    n_batches, batch = 3000, 32
    counts = np.zeros(8)
    for _ in range(n_batches):
        idx, _ = buf.sample_indices(batch, rng)
        counts += np.bincount(idx, minlength=8)
    freq = counts / counts.sum()
    # stratified sampling has less variance than multinomial: a 4-sigma multinomial bound holds
    sigma = np.sqrt(expected * (1 - expected) / counts.sum())
    assert np.all(np.abs(freq - expected) < 4 * sigma + 1e-12)
    assert counts[0] <= 0.001 * counts.sum()  # TD 0 -> priority eps^alpha, almost never drawn


def test_importance_weights_formula():
    buf = filled(capacity=6, alpha=1.0, beta_start=0.5, beta_steps=10)
    td = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    buf.update_priorities(np.arange(6), td)
    rng = np.random.default_rng(0)
    beta = buf.beta
    idx, w = buf.sample_indices(16, rng)
    p = (td + buf.eps) / (td + buf.eps).sum()
    raw = (6 * p[idx]) ** (-beta)
    np.testing.assert_allclose(w, raw / raw.max(), rtol=1e-12)
    assert w.max() == 1.0
    batch = filled(capacity=6, alpha=1.0).sample(4, rng)
    assert batch.weights.dtype.is_floating_point and len(batch.weights) == 4


def test_beta_anneals_linearly_to_exactly_one():
    buf = filled(capacity=4, beta_start=0.4, beta_steps=7)
    rng = np.random.default_rng(0)
    betas = []
    for _ in range(10):
        betas.append(buf.beta)
        buf.sample_indices(2, rng)
    np.testing.assert_allclose(betas[:8], 0.4 + 0.6 * np.arange(8) / 7)
    assert betas[7] == 1.0 and betas[8:] == [1.0, 1.0]


def test_new_transitions_get_max_priority_seen():
    buf = filled(capacity=10, n=3, alpha=0.5)
    assert np.allclose(buf.tree.priorities[:3], 1.0)  # initial max priority
    buf.update_priorities(np.array([0, 1, 2]), np.array([0.2, 8.0, 0.1]))
    rng = np.random.default_rng(0)
    buf.add(random_transition(rng))
    assert buf.tree.get(3) == pytest.approx((8.0 + buf.eps) ** 0.5)
    buf.update_priorities(np.array([1]), np.array([0.0]))  # max stays the max ever seen
    buf.add(random_transition(rng))
    assert buf.tree.get(4) == pytest.approx((8.0 + buf.eps) ** 0.5)


def test_capacity_and_wraparound_overwrite_oldest():
    buf = filled(capacity=5, n=12)
    assert len(buf) == 5 and buf.storage.pos == 12 % 5
    assert np.count_nonzero(buf.tree.priorities) == 5


def test_state_dict_round_trip_reproduces_future_samples():
    buf = filled(capacity=30, n=45, seed=3)
    rng = np.random.default_rng(9)
    for _ in range(3):
        b = buf.sample(8, rng)
        buf.update_priorities(b.indices, rng.random(8) * 3)
    state = pickle.loads(pickle.dumps(buf.state_dict()))
    rng_state = rng.bit_generator.state
    other = PrioritizedReplay(30)
    other.load_state_dict(state)
    rng2 = np.random.default_rng()
    rng2.bit_generator.state = rng_state
    for _ in range(4):
        a, b = buf.sample(8, rng), other.sample(8, rng2)
        np.testing.assert_array_equal(a.indices, b.indices)
        np.testing.assert_array_equal(a.weights.numpy(), b.weights.numpy())
        assert a.obs_tokens.equal(b.obs_tokens) and a.next_actions.equal(b.next_actions)
        td = rng.random(8)
        rng2.random(8)
        buf.update_priorities(a.indices, td)
        other.update_priorities(b.indices, td)
    assert other.beta == buf.beta and other.max_priority == buf.max_priority
    with pytest.raises(ValueError, match="capacity"):
        PrioritizedReplay(31).load_state_dict(state)


def test_update_priorities_rejects_non_finite():
    buf = filled(capacity=3)
    with pytest.raises(ValueError):
        buf.update_priorities(np.array([0]), np.array([np.nan]))
