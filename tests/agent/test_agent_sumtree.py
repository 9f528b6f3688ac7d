"""SumTree against a naive oracle: cumulative sum + searchsorted."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vias.agent.replay.sumtree import SumTree


def oracle_find(priorities: np.ndarray, values: np.ndarray) -> np.ndarray:
    """First slot whose cumulative sum exceeds v; clamped to the positive slots."""
    cum = np.cumsum(priorities)
    positive = np.flatnonzero(priorities > 0)
    idx = np.searchsorted(cum, np.maximum(values, 0), side="right")
    return np.clip(idx, positive[0], positive[-1])


def build(priorities) -> SumTree:
    tree = SumTree(len(priorities))
    tree.update(np.arange(len(priorities)), priorities)
    return tree


# integer priorities: every prefix sum is exact, so boundary queries have one right answer
int_priorities = st.lists(st.integers(0, 20), min_size=1, max_size=70).filter(lambda p: sum(p) > 0)


@given(int_priorities)
def test_find_on_exact_boundaries_and_edges(prio):
    p = np.array(prio, dtype=np.float64)
    tree = build(p)
    cum = np.cumsum(p)
    total = cum[-1]
    queries = np.concatenate([[0.0, total - 1e-9, total, total + 5, -3.0], cum[:-1], cum - 0.5])
    np.testing.assert_array_equal(tree.find(queries), oracle_find(p, queries))
    assert tree.total == total
    found = tree.find(queries)
    assert np.all(p[found] > 0)  # never an empty slot


@given(
    st.integers(1, 40),
    st.lists(st.tuples(st.integers(0, 200), st.floats(0, 10, allow_subnormal=False)), max_size=80),
    st.lists(st.floats(0, 1), min_size=1, max_size=30),
)
def test_updates_including_wraparound_match_oracle(capacity, writes, fractions):
    """Writes go to slot (i mod capacity), like a ring buffer; the tree tracks the last write."""
    tree = SumTree(capacity)
    naive = np.zeros(capacity)
    for i, (slot, prio) in enumerate(writes):
        s = (slot + i) % capacity
        tree.update(s, prio)
        naive[s] = prio
    np.testing.assert_allclose(tree.priorities, naive)
    assert tree.total == pytest.approx(naive.sum(), rel=1e-12, abs=1e-12)
    if naive.sum() <= 0:
        return
    values = np.array(fractions) * naive.sum()
    cum = np.cumsum(naive)
    # away from boundaries float summation order cannot matter
    safe = np.min(np.abs(values[:, None] - cum[None, :]), axis=1) > 1e-9 * max(1.0, cum[-1])
    np.testing.assert_array_equal(tree.find(values[safe]), oracle_find(naive, values[safe]))


@settings(max_examples=30)
@given(st.integers(1, 300), st.integers(0, 2**31))
def test_vectorised_update_with_repeats_last_value_wins(capacity, seed):
    rng = np.random.default_rng(seed)
    tree = SumTree(capacity)
    naive = np.zeros(capacity)
    for _ in range(5):
        idx = rng.integers(0, capacity, size=int(rng.integers(1, 50)))
        val = rng.random(len(idx))
        tree.update(idx, val)
        for i, v in zip(idx, val, strict=True):
            naive[i] = v
        np.testing.assert_allclose(tree.priorities, naive)
        np.testing.assert_allclose(tree.get(np.arange(capacity)), naive)
    # no drift: the root is the exact sum of the current leaves' tree, not accumulated deltas
    assert tree.total == pytest.approx(naive.sum(), rel=1e-12)


def test_rejects_bad_input():
    tree = SumTree(4)
    with pytest.raises(ValueError):
        tree.find(0.5)  # all zero
    with pytest.raises(ValueError):
        tree.update(0, -1.0)
    with pytest.raises(ValueError):
        tree.update(0, float("nan"))
    with pytest.raises(IndexError):
        tree.update(4, 1.0)
    with pytest.raises(ValueError):
        SumTree(0)


def test_state_dict_round_trip():
    tree = build(np.array([1.0, 0.0, 2.5, 3.0, 0.25]))
    other = SumTree(5)
    other.load_state_dict(tree.state_dict())
    np.testing.assert_array_equal(other.priorities, tree.priorities)
    assert other.find(np.array([0.9, 1.0, 3.4, 6.6])).tolist() == [0, 2, 2, 4]
