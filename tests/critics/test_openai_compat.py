"""The OpenAI-compatible critic against a real, scripted, fault-injecting HTTP server."""

from __future__ import annotations

import email.utils
import json
import logging
import math
import random
import time

import numpy as np
import pytest
from critics_testlib import PLATE_ACTIONS, Reply, chat_body, plate_query

from vias.critics import CriticUnavailable, make_critic
from vias.critics.openai_compat import OpenAICritic, is_local_url

SECRET = "sk-test-SECRET-0123456789"
GOOD = {"1": 0.8, "2": 0.9, "3": 0.5, "4": 0.1, "5": 0.05}


def ok(content: str | dict = GOOD, **kw) -> Reply:
    text = content if isinstance(content, str) else json.dumps(content)
    return Reply(200, chat_body(text, **kw))


def critic_for(server, sleeps, **options) -> OpenAICritic:
    options.setdefault("max_retries", 3)
    options.setdefault("timeout_s", 5.0)
    return OpenAICritic(
        "test-model", base_url=server.url, sleep=sleeps, rng=random.Random(0), **options
    )


def test_valid_answer_values_tokens_and_cost(fault_server, sleeps):
    fault_server.default = lambda body: ok(prompt_tokens=1000, completion_tokens=50)
    critic = critic_for(fault_server, sleeps, prices={"test-model": (2.0, 10.0)})
    (values,) = critic.score([plate_query()])
    assert values.dtype == np.float64
    np.testing.assert_allclose(values, [0.8, 0.9, 0.5, 0.1, 0.05])
    s = critic.stats
    assert (s.queries, s.requests, s.retries, s.failures) == (1, 1, 0, 0)
    assert (s.prompt_tokens, s.completion_tokens) == (1000, 50)
    assert s.cost_usd == pytest.approx((1000 * 2.0 + 50 * 10.0) / 1e6)
    (request,) = fault_server.chat_requests()
    body = request.body
    assert body["model"] == "test-model" and body["temperature"] == 0.0
    # few-shot: system, three examples (user + assistant), then the query
    roles = [m["role"] for m in body["messages"]]
    assert roles == ["system"] + ["user", "assistant"] * 3 + ["user"]
    assert "discount" in body["messages"][0]["content"]
    last = body["messages"][-1]["content"]
    for i, action in enumerate(PLATE_ACTIONS, start=1):
        assert f"{i}. {action}" in last
    assert "Authorization" not in request.headers  # local server, no key given
    critic.close()


def test_out_of_range_clipped_and_missing_actions_nan(fault_server, sleeps):
    fault_server.default = lambda body: ok({"1": 1.7, "2": -0.3, "4": "0.5", "9": 0.7})
    critic = critic_for(fault_server, sleeps)
    (values,) = critic.score([plate_query()])
    assert values[0] == 1.0 and values[1] == 0.0 and values[3] == 0.5
    assert math.isnan(values[2]) and math.isnan(values[4])
    answer = critic.score_answers([plate_query()])[0]
    assert not answer.failed  # the model answered; missing actions are "unknown"
    assert critic.stats.failures == 0 and critic.stats.repairs == 0


def test_non_json_answer_gets_one_repair_request(fault_server, sleeps):
    fault_server.script = [ok("I think grabbing the plate is best."), ok(GOOD)]
    critic = critic_for(fault_server, sleeps)
    (values,) = critic.score([plate_query()])
    np.testing.assert_allclose(values, list(GOOD.values()))
    requests = fault_server.chat_requests()
    assert len(requests) == 2
    repair = requests[1].body["messages"]
    assert repair[-2] == {"role": "assistant", "content": "I think grabbing the plate is best."}
    assert "not a valid JSON" in repair[-1]["content"]
    assert critic.stats.repairs == 1 and critic.stats.failures == 0


def test_garbage_twice_gives_all_nan_and_one_failure(fault_server, sleeps):
    fault_server.default = lambda body: ok("no idea, sorry")
    critic = critic_for(fault_server, sleeps)
    (answer,) = critic.score_answers([plate_query()])
    assert answer.failed and np.isnan(answer.values).all() and len(answer.values) == 5
    assert len(fault_server.chat_requests()) == 2  # the answer and exactly one repair
    assert critic.stats.failures == 1 and critic.stats.repairs == 1


def test_429_honours_retry_after(fault_server, sleeps):
    fault_server.script = [Reply(429, {"error": "slow down"}, headers={"Retry-After": "3"})]
    fault_server.default = lambda body: ok()
    critic = critic_for(fault_server, sleeps)
    (values,) = critic.score([plate_query()])
    assert np.isfinite(values).all()
    assert len(fault_server.chat_requests()) == 2
    assert len(sleeps.delays) == 1 and 3.0 <= sleeps.delays[0] <= 3.3
    assert critic.stats.retries == 1 and critic.stats.failures == 0


def test_retry_after_http_date(fault_server, sleeps):
    when = email.utils.formatdate(time.time() + 20, usegmt=True)
    fault_server.script = [Reply(503, {"error": "busy"}, headers={"Retry-After": when})]
    fault_server.default = lambda body: ok()
    critic = critic_for(fault_server, sleeps)
    critic.score([plate_query()])
    assert 17.0 <= sleeps.delays[0] <= 22.5


def test_5xx_retried_with_exponential_backoff(fault_server, sleeps):
    fault_server.script = [Reply(500, "oops"), Reply(502, "bad gateway"), Reply(503, "")]
    fault_server.default = lambda body: ok()
    critic = critic_for(fault_server, sleeps, backoff_s=1.0)
    (values,) = critic.score([plate_query()])
    assert np.isfinite(values).all()
    assert len(fault_server.chat_requests()) == 4 and critic.stats.retries == 3
    # equal jitter: attempt k waits in [0.5, 1] * backoff * 2**k
    for k, delay in enumerate(sleeps.delays):
        assert 0.5 * 2**k <= delay <= 2**k
    assert sleeps.delays[2] > sleeps.delays[0]


def test_persistent_5xx_gives_nan_without_raising(fault_server, sleeps):
    fault_server.default = lambda body: Reply(500, {"error": "down"})
    critic = critic_for(fault_server, sleeps, max_retries=2)
    answers = critic.score_answers([plate_query(), plate_query(goal="turn on the tv")])
    assert all(a.failed and np.isnan(a.values).all() for a in answers)
    assert len(fault_server.chat_requests()) == 6  # 2 queries x (1 + 2 retries)
    assert critic.stats.failures == 2 and critic.stats.retries == 4


def test_4xx_not_retried(fault_server, sleeps):
    fault_server.default = lambda body: Reply(400, {"error": "bad request"})
    critic = critic_for(fault_server, sleeps)
    (answer,) = critic.score_answers([plate_query()])
    assert answer.failed and np.isnan(answer.values).all()
    assert len(fault_server.chat_requests()) == 1 and sleeps.delays == []
    assert critic.stats.failures == 1


def test_slow_response_times_out_and_is_retried(fault_server, sleeps):
    fault_server.script = [Reply(200, chat_body(json.dumps(GOOD)), delay_s=1.5)]
    fault_server.default = lambda body: ok()
    critic = critic_for(fault_server, sleeps, timeout_s=0.3)
    start = time.perf_counter()
    (values,) = critic.score([plate_query()])
    assert time.perf_counter() - start < 1.4
    assert np.isfinite(values).all()
    assert len(fault_server.chat_requests()) == 2 and critic.stats.retries == 1


def test_truncated_and_non_json_bodies_are_retried(fault_server, sleeps):
    fault_server.script = [
        Reply(200, chat_body(json.dumps(GOOD)), truncate=True),
        Reply(200, "<html>Bad Gateway</html>"),
        Reply(200, {"unexpected": "shape"}),
    ]
    fault_server.default = lambda body: ok()
    critic = critic_for(fault_server, sleeps)
    (values,) = critic.score([plate_query()])
    np.testing.assert_allclose(values, list(GOOD.values()))
    assert len(fault_server.chat_requests()) == 4 and critic.stats.retries == 3
    assert critic.stats.failures == 0


def test_unreachable_server_scores_nan(sleeps):
    critic = OpenAICritic(
        "m", base_url="http://127.0.0.1:9/v1", max_retries=1, sleep=sleeps, timeout_s=1.0
    )
    (answer,) = critic.score_answers([plate_query()])
    assert answer.failed and critic.stats.failures == 1 and critic.stats.retries == 1
    with pytest.raises(CriticUnavailable, match="unreachable"):
        critic.check()


def test_concurrency_limit(fault_server, sleeps):
    fault_server.default = lambda body: Reply(200, chat_body(json.dumps(GOOD)), delay_s=0.15)
    critic = critic_for(fault_server, sleeps, max_concurrency=2)
    queries = [plate_query(goal=f"goal {i}") for i in range(6)]
    start = time.perf_counter()
    answers = critic.score(queries)
    elapsed = time.perf_counter() - start
    assert len(answers) == 6 and all(np.isfinite(a).all() for a in answers)
    assert fault_server.max_in_flight == 2
    assert elapsed < 6 * 0.15  # ran in parallel
    critic.close()


def test_key_sent_but_never_leaked(fault_server, sleeps, caplog, tmp_path):
    # the server echoes the key into its error bodies
    fault_server.script = [
        Reply(500, {"error": "auth was Bearer " + SECRET}),
        Reply(401, {"error": f"invalid key {SECRET}"}),
    ]
    fault_server.default = lambda body: ok()
    caplog.set_level(logging.DEBUG)
    critic = make_critic(
        "openai:test-model",
        cache_path=tmp_path / "c.sqlite",
        base_url=fault_server.url,
        api_key=SECRET,
        sleep=sleeps,
        max_retries=3,
        check=False,
    )
    answers = critic.score([plate_query()])  # 500 (retried), then 401 (final): NaN
    assert np.isnan(answers[0]).all()
    fault_server.get_reply = Reply(401, {"error": f"invalid key {SECRET}"})
    with pytest.raises(CriticUnavailable) as info:
        critic.check()
    critic.score([plate_query(goal="other")])  # succeeds, stored in the cache
    assert any(r.headers.get("Authorization") == f"Bearer {SECRET}" for r in fault_server.requests)
    texts = [
        repr(critic),
        str(critic),
        repr(critic.inner),
        repr(critic.inner.client),
        json.dumps(critic.stats.as_dict()),
        json.dumps(critic.config()),
        json.dumps(critic.inner.config()),
        str(info.value),
        caplog.text,
    ]
    for text in texts:
        assert SECRET not in text
    critic.close()
    for path in tmp_path.iterdir():
        assert SECRET.encode() not in path.read_bytes()


def test_missing_key_for_remote_server_fails_early(monkeypatch):
    monkeypatch.delenv("VIAS_OPENAI_API_KEY", raising=False)
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    monkeypatch.delenv("VIAS_OPENAI_BASE_URL", raising=False)
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    with pytest.raises(CriticUnavailable, match="OPENAI_API_KEY"):
        make_critic("openai:gpt-4o", cache_path=":memory:")
    with pytest.raises(CriticUnavailable, match="OPENAI_API_KEY"):
        OpenAICritic("gpt-4o", base_url="https://example.invalid/v1")
    # offline mode needs no key and no server
    critic = make_critic("openai:gpt-4o", cache_path=":memory:", offline=True)
    assert critic.name == "openai:gpt-4o"


def test_env_vars_give_url_and_key(monkeypatch, fault_server, sleeps):
    monkeypatch.setenv("VIAS_OPENAI_BASE_URL", fault_server.url)
    monkeypatch.setenv("VIAS_OPENAI_API_KEY", SECRET)
    fault_server.default = lambda body: ok()
    critic = OpenAICritic("test-model", sleep=sleeps)
    critic.check()
    critic.score([plate_query()])
    assert fault_server.chat_requests()[0].headers["Authorization"] == f"Bearer {SECRET}"
    assert SECRET not in repr(critic)


def test_check_rejected_key(fault_server, sleeps):
    fault_server.get_reply = Reply(401, {"error": "bad key"})
    critic = critic_for(fault_server, sleeps, api_key="k")
    with pytest.raises(CriticUnavailable, match="rejected the API key"):
        critic.check()


def test_rerun_answers_from_cache_with_zero_requests(fault_server, sleeps, tmp_path):
    fault_server.default = lambda body: ok()
    path = tmp_path / "cache.sqlite"
    queries = [plate_query(goal=f"goal {i}") for i in range(4)]
    options = dict(base_url=fault_server.url, sleep=sleeps)
    first = make_critic("openai:test-model", cache_path=path, **options)
    a = first.score(queries)
    n = len(fault_server.chat_requests())
    assert n == 4 and first.stats.misses == 4
    first.close()
    second = make_critic("openai:test-model", cache_path=path, **options)
    b = second.score(queries)
    assert len(fault_server.chat_requests()) == n  # zero new requests
    assert second.stats.hits == 4 and second.stats.misses == 0
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    second.close()


def test_failed_answers_not_cached_and_filled_later(fault_server, sleeps, tmp_path):
    path = tmp_path / "cache.sqlite"
    fault_server.default = lambda body: Reply(503, "down")
    options = dict(base_url=fault_server.url, sleep=sleeps, max_retries=1, check=False)
    critic = make_critic("openai:test-model", cache_path=path, **options)
    assert np.isnan(critic.score([plate_query()])[0]).all()
    assert critic.stats.failures == 1 and len(critic.cache) == 0
    fault_server.default = lambda body: ok()
    assert np.isfinite(critic.score([plate_query()])[0]).all()
    assert len(critic.cache) == 1
    critic.close()


def test_rating_prompt(fault_server, sleeps, tmp_path):
    fault_server.script = [ok("Good."), ok("bad"), ok("hmm"), ok("neutral")]
    critic = make_critic(
        "openai:test-model",
        cache_path=tmp_path / "c.sqlite",
        base_url=fault_server.url,
        sleep=sleeps,
    )
    q = plate_query()
    assert critic.rate(q, "grab the plate") == 1
    assert critic.rate(q, "walk to the livingroom") == -1
    assert critic.rate(q, "open the fridge") == 0  # after one repair request
    assert critic.rate(q, "grab the plate") == 1  # cached
    requests = fault_server.chat_requests()
    assert len(requests) == 4
    assert "good, neutral or bad" in requests[0].body["messages"][-1]["content"]
    assert (
        "The agent took the action: grab the plate" in requests[0].body["messages"][-1]["content"]
    )
    assert critic.stats.repairs == 1 and critic.stats.hits == 1
    with pytest.raises(ValueError, match="not among"):
        critic.rate(q, "fly to the moon")
    critic.close()


def test_rating_failure_is_none(fault_server, sleeps):
    fault_server.default = lambda body: Reply(500, "down")
    critic = critic_for(fault_server, sleeps, max_retries=1)
    assert critic.rate(plate_query(), "grab the plate") is None
    assert critic.stats.failures == 1


def _logprob_body(yes: float, no: float) -> dict:
    body = chat_body("Yes", prompt_tokens=30, completion_tokens=1)
    top = [
        {"token": "Yes", "logprob": math.log(yes)},
        {"token": " no", "logprob": math.log(no)},
        {"token": "Maybe", "logprob": math.log(0.01)},
    ]
    body["choices"][0]["logprobs"] = {
        "content": [{"token": "Yes", "logprob": math.log(yes), "top_logprobs": top}]
    }
    return body


def test_yesno_mode_uses_logprobs(fault_server, sleeps):
    fault_server.script = [
        Reply(200, _logprob_body(0.6, 0.2)),
        Reply(500, "flaky"),
        Reply(200, _logprob_body(0.1, 0.3)),
        Reply(200, chat_body("No")),  # no logprobs: falls back to the text
    ]
    critic = critic_for(fault_server, sleeps, mode="yesno")
    query = plate_query(actions=PLATE_ACTIONS[:3])
    (answer,) = critic.score_answers([query])
    np.testing.assert_allclose(answer.values, [0.75, 0.25, 0.0])
    assert not answer.failed and critic.stats.retries == 1
    bodies = [r.body for r in fault_server.chat_requests()]
    assert all(b["max_tokens"] == 1 and b["logprobs"] is True for b in bodies)
    assert PLATE_ACTIONS[1] in bodies[2]["messages"][-1]["content"]
    # ratings derive from the values in yes / no mode
    assert critic.rates_by_scores


def test_is_local_url():
    assert is_local_url("http://localhost:11434/v1")
    assert is_local_url("http://127.0.0.1:8000/v1")
    assert is_local_url("http://192.168.1.5:8000/v1")
    assert not is_local_url("https://api.openai.com/v1")
    assert not is_local_url("https://generativelanguage.googleapis.com/v1beta/openai")


def test_unexpected_errors_become_failures(fault_server, sleeps, monkeypatch):
    fault_server.default = lambda body: ok()
    critic = critic_for(fault_server, sleeps)

    def broken(text, actions):
        raise RuntimeError("bug")

    monkeypatch.setattr("vias.critics.prompt.parse_values", broken)
    answers = critic.score_answers([plate_query(), plate_query(goal="g")])
    assert all(a.failed and np.isnan(a.values).all() for a in answers)
    assert critic.stats.failures == 2


def test_malformed_usage_is_retried(fault_server, sleeps):
    bad = chat_body(json.dumps(GOOD))
    bad["usage"] = ["not", "a", "dict"]
    fault_server.script = [Reply(200, bad), Reply(200, {"choices": []})]
    fault_server.default = lambda body: ok()
    critic = critic_for(fault_server, sleeps)
    (values,) = critic.score([plate_query()])
    assert np.isfinite(values).all() and critic.stats.retries == 2
