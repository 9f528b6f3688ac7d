"""Queries, ratings and statistics of the critic interface."""

from __future__ import annotations

import math

import numpy as np
import pytest
from critics_testlib import PLATE_ACTIONS, CountingCritic, plate_query
from hypothesis import given
from hypothesis import strategies as st

from vias.critics import CriticQuery, CriticStats, rating_from_values


def test_query_equality_ignores_context_and_takes_lists():
    a = plate_query(context={"state": 1})
    b = CriticQuery(a.goal, a.observation, list(a.actions), context=object())
    assert a == b and hash(a) == hash(b)
    assert isinstance(b.actions, tuple)
    assert "context" not in repr(a)
    assert a.index("grab the plate") == 1
    with pytest.raises(ValueError, match="not among"):
        a.index("grab the book")
    with pytest.raises(TypeError):
        CriticQuery("g", "o", ("ok", 3))  # type: ignore[arg-type]


def test_rating_rule():
    values = np.array([0.9, 0.88, 0.5, 0.1, 0.45])
    assert rating_from_values(values, 0) == 1  # the best
    assert rating_from_values(values, 1) == 1  # within the margin of the best
    assert rating_from_values(values, 2) == 0  # the median
    assert rating_from_values(values, 4) == 0  # within the margin below the median
    assert rating_from_values(values, 3) == -1  # bottom part
    assert rating_from_values(np.array([0.5, 0.52, 0.5]), 0) == 0  # no opinion
    assert rating_from_values(np.array([0.7]), 0) == 0  # one action
    assert rating_from_values(np.array([0.7, math.nan, 0.1]), 1) is None
    assert rating_from_values(np.array([0.7, math.nan, 0.1]), 2) == -1


@given(st.lists(st.floats(0, 1) | st.just(math.nan), min_size=1, max_size=12), st.data())
def test_rating_always_valid(values, data):
    i = data.draw(st.integers(0, len(values) - 1))
    arr = np.array(values)
    r = rating_from_values(arr, i)
    if math.isnan(values[i]):
        assert r is None
    else:
        assert r in (-1, 0, 1)
        finite = arr[np.isfinite(arr)]
        if values[i] == finite.max() and finite.max() - finite.min() > 0.05:
            assert r == 1


def test_score_based_rating_and_stats():
    critic = CountingCritic()
    q = plate_query()
    assert critic.rate(q, PLATE_ACTIONS[-1]) == 1  # fake values increase with the index
    assert critic.rate(q, PLATE_ACTIONS[0]) == -1
    d = critic.stats.as_dict()
    assert d["ratings"] == 2 and d["queries"] == 2
    assert set(d) >= {
        "queries",
        "hits",
        "misses",
        "failures",
        "prompt_tokens",
        "completion_tokens",
        "cost_usd",
        "seconds",
        "ms_per_query",
    }
    with critic as c:
        assert c is critic


def test_stats_add():
    a, b = CriticStats(queries=2, cost_usd=0.5), CriticStats(queries=3, failures=1)
    a.add(b)
    assert a.queries == 5 and a.failures == 1 and a.cost_usd == 0.5


def test_score_answers_flags_all_nan_as_failed():
    critic = CountingCritic(fail=True)
    (answer,) = critic.score_answers([plate_query()])
    assert answer.failed
    (empty,) = CountingCritic().score_answers([plate_query(actions=())])
    assert not empty.failed and empty.values.shape == (0,)
