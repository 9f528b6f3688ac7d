"""The llama.cpp critic against a real server started by vias (protocol, parsing, cache)."""

from __future__ import annotations

import httpx
import numpy as np
import pytest
from critics_testlib import plate_query

from vias.critics import CachedCritic, CriticCache, CriticQuery, make_critic
from vias.critics.llamacpp import _LIVE, LlamaCppCritic
from vias.critics.openai_compat import OpenAICritic

pytestmark = pytest.mark.server

ACTIONS = ("grab the plate", "walk to the livingroom", "put the plate on the kitchentable")


def test_server_answers_health_and_check(llama):
    assert llama.server.running and llama.base_url.startswith("http://127.0.0.1:")
    assert httpx.get(llama.server.address + "/health", timeout=5).json()["status"] == "ok"
    llama.check()
    assert llama.name == "llamacpp" and llama.model.startswith("SmolLM2-135M")
    assert llama.server in _LIVE  # stopped at exit if nobody closes it
    assert "api_key" not in llama.config() or llama.config()["api_key"] is None


def test_yesno_scores_real_queries(llama):
    before = llama.stats.requests
    queries = [plate_query(actions=ACTIONS), plate_query(goal="", actions=ACTIONS[:2])]
    answers = llama.score_answers(queries)
    assert [len(a.values) for a in answers] == [3, 2]
    for a in answers:
        assert not a.failed
        assert a.values.dtype == np.float64
        assert ((a.values >= 0) & (a.values <= 1)).all()  # P(yes) always defined here
    assert llama.stats.requests - before == 5  # one request per action
    assert llama.stats.prompt_tokens > 0 and llama.stats.cost_usd == 0.0
    assert llama.rates_by_scores
    assert llama.rate(queries[1], ACTIONS[0]) in (-1, 0, 1)


def test_cache_rerun_makes_no_requests(llama, tmp_path):
    critic = CachedCritic(llama, CriticCache(tmp_path / "c.sqlite"))
    q = CriticQuery("turn on the tv", "You are in the livingroom.", ("switch on the tv",))
    first = critic.score([q])
    requests = llama.stats.requests
    second = critic.score([q])
    assert llama.stats.requests == requests and critic.stats.hits == 1
    np.testing.assert_array_equal(first[0], second[0])
    critic.cache.close()


def test_json_prompt_protocol_on_real_server(llama):
    # the paper's few-shot prompt through the same server: a 135M model's answer may or may
    # not be usable JSON; either way the critic returns one value (or NaN) per action
    critic = OpenAICritic(
        llama.model, base_url=llama.base_url, max_tokens=12, timeout_s=120, max_retries=0
    )
    (answer,) = critic.score_answers([plate_query(actions=ACTIONS[:1])])
    assert answer.values.shape == (1,)
    finite = answer.values[np.isfinite(answer.values)]
    assert ((finite >= 0) & (finite <= 1)).all()
    assert critic.stats.requests in (1, 2) and critic.stats.repairs == critic.stats.requests - 1
    assert answer.failed == (not np.isfinite(answer.values).any())
    critic.close()


def test_make_critic_starts_and_close_stops_the_server(tmp_path):
    critic = make_critic("llamacpp", cache_path=tmp_path / "c.sqlite", n_threads=1)
    inner = critic.inner
    assert isinstance(inner, LlamaCppCritic) and inner.server.running  # check() started it
    address = inner.server.address
    critic.score([CriticQuery("turn on the tv", "", ("switch on the tv",))])
    critic.close()
    assert not inner.server.running
    with pytest.raises(httpx.HTTPError):
        httpx.get(address + "/health", timeout=2)


def test_offline_llamacpp_starts_nothing(tmp_path):
    critic = make_critic("llamacpp", cache_path=tmp_path / "c.sqlite", offline=True)
    assert not critic.inner.server.running
    critic.close()


def test_an_answer_does_not_depend_on_what_was_asked_before_or_beside_it(llama):
    # the cache stores whatever a run computed first: a later run must get the same bits
    first = plate_query(actions=ACTIONS)
    other = CriticQuery("turn on the tv", "You are in the livingroom. You see a tv (off).",
                        ("switch on the tv", "walk to the kitchen", "sit on the sofa"))
    (alone,) = llama.score([first])
    llama.score([other])
    (after_other,) = llama.score([first])
    _, in_a_batch = llama.score([other, first])
    np.testing.assert_array_equal(alone, after_other)
    np.testing.assert_array_equal(alone, in_a_batch)
