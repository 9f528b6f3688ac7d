"""D_init (InitBuffer): what VIS pre-trains on and what init_weight keeps in the loss."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from agent_testlib import random_admissible, random_obs
from hypothesis import given, settings
from hypothesis import strategies as st

from vias.agent.replay.init_buffer import InitBuffer


def _filled(seed: int, n: int = 6) -> tuple[InitBuffer, list]:
    rng = np.random.default_rng(seed)
    buffer, rows = InitBuffer(), []
    for _ in range(n):
        obs, adm = random_obs(rng), random_admissible(rng)
        f = rng.random(len(adm))
        f[rng.random(len(adm)) < 0.3] = np.nan
        if buffer.add(obs, adm, f):
            rows.append((obs, adm[~np.isnan(f)], f[~np.isnan(f)]))
    return buffer, rows


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n_obs=st.integers(1, 8))
def test_a_sample_is_exactly_the_rows_it_names(seed, n_obs):
    buffer, rows = _filled(seed)
    if not len(buffer):
        return
    batch = buffer.sample(n_obs, np.random.default_rng(seed))
    assert len(batch.obs_tokens) == min(n_obs, len(buffer))
    # naive oracle: rebuild every (observation, action, f) pair from the stored rows
    seen = []
    for u in range(len(batch.obs_tokens)):
        tokens = batch.obs_tokens[u, : int(batch.obs_lengths[u])].numpy()
        match = [r for r in rows if np.array_equal(r[0], tokens)]
        assert match, "a sampled observation that was never stored"
        seen.append(tokens.tobytes())
        pairs = batch.obs_index == u
        _, adm, f = match[0]
        np.testing.assert_array_equal(batch.actions[pairs].numpy(), adm)
        np.testing.assert_allclose(batch.f[pairs].numpy(), f.astype(np.float32))
    assert len(set(seen)) == len(seen)  # without replacement
    assert not torch.isnan(batch.f).any()


def test_nan_values_are_dropped_and_an_unanswered_observation_is_not_stored():
    buffer = InitBuffer()
    adm = np.array([[0, 1, 0], [3, 2, 0]])
    assert not buffer.add(np.array([4, 5]), adm, [np.nan, np.nan])
    assert buffer.add(np.array([4, 5]), adm, [0.5, np.nan])
    assert len(buffer) == 1 and buffer.n_pairs == 1
    with pytest.raises(ValueError, match="2 actions but 3 values"):
        buffer.add(np.array([4]), adm, [0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="empty"):
        InitBuffer().sample(4, np.random.default_rng(0))


def test_state_dict_round_trip_gives_the_same_samples():
    buffer, _ = _filled(3, n=10)
    copy = InitBuffer()
    copy.load_state_dict(buffer.state_dict())
    a = buffer.sample(4, np.random.default_rng(9))
    b = copy.sample(4, np.random.default_rng(9))
    for name in ("obs_tokens", "obs_lengths", "obs_index", "actions", "f"):
        assert torch.equal(getattr(a, name), getattr(b, name))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), prior=st.floats(-1, 1), trust=st.floats(0, 1))
def test_a_shrunk_buffer_carries_prior_plus_trust_times_the_answer(seed, prior, trust):
    buffer, _ = _filled(seed)
    if not len(buffer):
        return
    rows = np.arange(len(buffer))
    answered = buffer.batch(rows).f.numpy().astype(np.float64)
    buffer.shrink(prior, trust)
    np.testing.assert_allclose(buffer.batch(rows).f.numpy(), prior + trust * (answered - prior),
                               atol=1e-6)
    copy = InitBuffer()
    copy.load_state_dict(buffer.state_dict())
    assert (copy.prior, copy.trust) == (buffer.prior, buffer.trust)
    np.testing.assert_array_equal(copy.batch(rows).f.numpy(), buffer.batch(rows).f.numpy())
    assert buffer.values[0] is not None and np.allclose(  # the answers themselves are kept
        np.concatenate(buffer.values), answered, atol=1e-6)


def test_a_state_saved_before_shrinking_existed_loads_unshrunk_and_bad_trust_is_refused():
    buffer, _ = _filled(3)
    state = buffer.state_dict()
    del state["prior"], state["trust"]
    copy = InitBuffer()
    copy.load_state_dict(state)
    assert (copy.prior, copy.trust) == (0.0, 1.0)
    for prior, trust in ((0.0, 1.5), (0.0, -0.1), (float("nan"), 0.5)):
        with pytest.raises(ValueError, match="shrink"):
            buffer.shrink(prior, trust)


def test_mean_value_is_the_mean_answer_over_every_stored_pair_before_any_shrink():
    from vias.agent.replay.init_buffer import InitBuffer

    buffer = InitBuffer()
    buffer.add(np.array([1, 2]), np.array([[0, 1, 2], [1, 1, 1]]), np.array([0.2, np.nan]))
    buffer.add(np.array([3]), np.array([[0, 0, 0], [2, 2, 2]]), np.array([0.5, 0.8]))
    assert buffer.mean_value() == pytest.approx(0.5)  # (0.2 + 0.5 + 0.8) / 3, NaN dropped
    buffer.shrink(0.0, 0.5)
    assert buffer.mean_value() == pytest.approx(0.5)
    with pytest.raises(ValueError, match="empty"):
        InitBuffer().mean_value()
