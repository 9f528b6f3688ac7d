"""The SQLite answer cache and the cached critic wrapper."""

from __future__ import annotations

import multiprocessing
import sqlite3

import numpy as np
import pytest
from critics_testlib import PLATE_ACTIONS, CountingCritic, plate_query

from vias.critics import CachedCritic, CacheMiss, CriticCache, default_cache_path
from vias.critics.cache import cache_key


def test_default_path(monkeypatch, tmp_path):
    monkeypatch.setenv("VIAS_CACHE_DIR", str(tmp_path))
    assert default_cache_path() == tmp_path / "critic-cache.sqlite"
    monkeypatch.delenv("VIAS_CACHE_DIR")
    assert default_cache_path().parts[-3:] == (".cache", "vias", "critic-cache.sqlite")


def test_key_depends_on_identity_and_query_not_context():
    ident = {"critic": "c", "model": "m", "prompt_version": "v1"}
    q = plate_query()
    k = cache_key(ident, "score", q)
    assert k == cache_key(ident, "score", plate_query(context=object()))
    assert len(k) == 64
    assert k != cache_key({**ident, "prompt_version": "v2"}, "score", q)
    assert k != cache_key({**ident, "model": "m2"}, "score", q)
    assert k != cache_key(ident, "rate", q, extra="grab the plate")
    assert k != cache_key(ident, "score", plate_query(actions=PLATE_ACTIONS[::-1]))
    assert k != cache_key(ident, "score", plate_query(observation="other"))


def test_wal_mode_and_schema(tmp_path):
    cache = CriticCache(tmp_path / "sub" / "c.sqlite")
    assert len(cache) == 0
    conn = sqlite3.connect(tmp_path / "sub" / "c.sqlite")
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    conn.close()
    cache.close()


def test_hits_misses_and_batching(tmp_path):
    inner = CountingCritic()
    critic = CachedCritic(inner, CriticCache(tmp_path / "c.sqlite"))
    q1, q2, q3 = plate_query(), plate_query(goal="g2"), plate_query(goal="g3")
    first = critic.score([q1, q2, q1])  # the repeated query is asked once
    assert inner.calls == [2]
    np.testing.assert_array_equal(first[0], first[2])
    second = critic.score([q1, q3, q2])
    assert inner.calls == [2, 1]  # only q3 went to the critic
    np.testing.assert_array_equal(second[0], first[0])
    np.testing.assert_array_equal(second[2], first[1])
    s = critic.stats
    assert (s.queries, s.hits, s.misses) == (6, 2, 4)
    assert s.saved_seconds >= 0 and s.seconds > 0
    assert critic.name == "fake" and critic.model == "fake-model"
    # a new process-level wrapper on the same file answers everything from the DB
    other_inner = CountingCritic()
    other = CachedCritic(other_inner, CriticCache(tmp_path / "c.sqlite"))
    other.score([q1, q2, q3])
    assert other_inner.calls == [] and other.stats.hits == 3


def test_nan_values_round_trip_but_failures_not_cached():
    class Partial(CountingCritic):
        def score(self, queries):
            out = super().score(queries)
            for v in out:
                v[1] = np.nan  # "could not say" for one action: a legitimate answer
            return out

    critic = CachedCritic(Partial(), CriticCache(":memory:"))
    (v,) = critic.score([plate_query()])
    (w,) = critic.score([plate_query()])
    assert np.isnan(v[1]) and np.isnan(w[1]) and critic.stats.hits == 1

    failing = CountingCritic(fail=True)
    critic = CachedCritic(failing, CriticCache(":memory:"))
    critic.score([plate_query()])
    critic.score([plate_query()])
    assert failing.calls == [1, 1] and len(critic.cache) == 0
    assert critic.stats.failures == 2 and critic.stats.hits == 0
    failing.fail = False
    critic.score([plate_query()])
    critic.score([plate_query()])
    assert failing.calls == [1, 1, 1] and len(critic.cache) == 1


def test_offline_answers_hits_and_raises_on_miss(tmp_path):
    path = tmp_path / "c.sqlite"
    CachedCritic(CountingCritic(), CriticCache(path)).score([plate_query()])
    inner = CountingCritic()
    offline = CachedCritic(inner, CriticCache(path), offline=True)
    (v,) = offline.score([plate_query()])
    assert v.shape == (5,) and inner.calls == []
    with pytest.raises(CacheMiss, match="1 of 2 score queries are not in the cache"):
        offline.score([plate_query(), plate_query(goal="new")])
    assert inner.calls == []


def test_rating_cache():
    inner = CountingCritic(rates_by_scores=False)
    critic = CachedCritic(inner, CriticCache(":memory:"))
    q = plate_query()
    assert critic.rate(q, PLATE_ACTIONS[0]) == 1
    assert critic.rate(q, PLATE_ACTIONS[0]) == 1
    assert critic.rate(q, PLATE_ACTIONS[1]) == -1
    assert inner.rate_calls == 2 and critic.stats.hits == 1
    # score-derived ratings go through the cached scores
    derived = CountingCritic()
    critic = CachedCritic(derived, CriticCache(":memory:"))
    assert critic.rate(q, PLATE_ACTIONS[-1]) == 1
    assert critic.rate(q, PLATE_ACTIONS[0]) == -1
    assert derived.calls == [1]


def test_uncacheable_critic_passes_through():
    inner = CountingCritic()
    inner.cacheable = False
    critic = CachedCritic(inner, CriticCache(":memory:"))
    critic.score([plate_query()])
    critic.score([plate_query()])
    assert inner.calls == [1, 1] and len(critic.cache) == 0


def test_summary_and_clear(tmp_path):
    cache = CriticCache(tmp_path / "c.sqlite")
    a = CachedCritic(CountingCritic(), cache)
    a.score([plate_query(goal=f"g{i}") for i in range(3)])
    b_inner = CountingCritic()
    b_inner.name = "other"
    CachedCritic(b_inner, cache).score([plate_query()])
    summary = cache.summary()
    assert summary["entries"] == 4 and summary["bytes"] > 0
    by = {g["critic"]: g for g in summary["groups"]}
    assert by["fake"]["entries"] == 3 and by["fake"]["prompt_version"] == "fake-v1"
    assert cache.clear("other") == 1 and len(cache) == 3
    assert cache.clear() == 3 and len(cache) == 0


def _writer(path: str, worker: int, n: int, queue) -> None:
    try:
        critic = CachedCritic(CountingCritic(), CriticCache(path))
        for i in range(n):
            # overlapping keys: both workers ask the even goals
            goal = f"goal {i}" if i % 2 == 0 else f"goal {i} of worker {worker}"
            critic.score([plate_query(goal=goal)])
        queue.put(("ok", worker, critic.stats.misses))
    except BaseException as error:  # report to the parent
        queue.put(("error", worker, repr(error)))


def test_two_processes_write_the_same_db(tmp_path):
    path = str(tmp_path / "shared.sqlite")
    CriticCache(path).close()
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    n = 60
    procs = [ctx.Process(target=_writer, args=(path, w, n, queue)) for w in (1, 2)]
    for p in procs:
        p.start()
    results = [queue.get(timeout=60) for _ in procs]
    for p in procs:
        p.join(timeout=30)
    assert all(r[0] == "ok" for r in results), results
    cache = CriticCache(path)
    assert len(cache) == n // 2 + 2 * (n // 2)  # shared even goals once, odd goals per worker
    ident = CountingCritic().cache_identity()
    rows = cache.get_many(
        [cache_key(ident, "score", plate_query(goal=f"goal {i}")) for i in range(0, n, 2)]
    )
    assert len(rows) == n // 2
    cache.close()
