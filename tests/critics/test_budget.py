"""A query budget: only queries that reach the critic count; past it, values are unknown."""

import numpy as np
from critics_testlib import CountingCritic, plate_query

from vias.critics.budget import QueryBudget
from vias.critics.cache import CachedCritic, CriticCache


def _critic(budget):
    return CachedCritic(CountingCritic(), CriticCache(":memory:"), budget=budget)


def test_cache_hits_are_free_and_unasked_queries_are_unknown_and_not_stored():
    reached = []
    budget = QueryBudget(queries=2, on_reached=reached.append)
    critic = _critic(budget)
    a, b, c = (plate_query(observation=f"state {i}") for i in range(3))
    first = critic.score([a, b])
    assert all(np.isfinite(v).all() for v in first)
    again = critic.score([a, b, c])  # two hits, one query past the budget
    assert np.array_equal(again[0], first[0]) and np.isnan(again[2]).all()
    assert budget.asked == 2 and budget.unasked == 1 and budget.reached
    assert len(reached) == 1 and "budget reached" in reached[0]
    critic.score([c])
    assert len(reached) == 1  # said once
    assert len(critic.cache) == 2  # the unknown answer was not stored
    assert critic.inner.calls == [2]


def test_a_batch_is_cut_at_the_budget():
    budget = QueryBudget(queries=3)
    values = _critic(budget).score([plate_query(observation=f"s{i}") for i in range(5)])
    assert [bool(np.isfinite(v).all()) for v in values] == [True] * 3 + [False] * 2
    assert budget.queries_left() == 0


def test_ratings_past_the_budget_are_unknown():
    critic = _critic(QueryBudget(queries=0))
    query = plate_query()
    assert critic.rate(query, query.actions[0]) is None


def test_a_cost_budget_stops_once_the_cost_is_reached():
    budget = QueryBudget(cost=1.0)
    assert budget.allow(5, cost_now=0.5) == 5
    assert budget.allow(5, cost_now=1.0) == 0 and budget.reached
    assert budget.cost_left(1.0) == 0.0


def test_the_state_carries_over_to_a_new_process():
    budget = QueryBudget(queries=10, cost=2.0)
    budget.allow(4, cost_now=0.0)
    state = budget.state_dict(cost_now=0.75)
    resumed = QueryBudget(queries=10, cost=2.0)
    resumed.load_state_dict(state, cost_now=0.0)
    assert resumed.queries_left() == 6
    assert resumed.cost_left(0.25) == 1.0


def test_a_larger_budget_on_resume_extends_it():
    budget = QueryBudget(queries=2)
    budget.allow(3, cost_now=0.0)
    larger = QueryBudget(queries=5)
    larger.load_state_dict(budget.state_dict(cost_now=0.0))
    assert not larger.reached and larger.allow(5, cost_now=0.0) == 3
