"""Critic options: checked against each critic's own keys; what changes answers is keyed."""

import json

import pytest
from critics_testlib import Reply, chat_body, plate_query

from vias.critics.options import (
    OPTIONS,
    CriticOptionError,
    answer_options,
    check_options,
    constructor_options,
    describe_options,
    has_prices,
    parse_pairs,
)
from vias.critics.prompt import score_messages
from vias.critics.spec import make_critic


def test_strings_become_the_options_types():
    checked = check_options("openai:m", parse_pairs([
        "temperature=0.2", "max_tokens=64", "mode=YESNO", "max_concurrency=2",
        "base_url=http://127.0.0.1:8080/v1", "few_shot=none"]))
    assert checked == {"base_url": "http://127.0.0.1:8080/v1", "few_shot": "none",
                       "max_concurrency": 2, "max_tokens": 64, "mode": "yesno",
                       "temperature": 0.2}


@pytest.mark.parametrize(("spec", "options", "words"), [
    ("openai:m", {"temp": "1"}, "unknown critic option 'temp'"),
    ("openai:m", {"mode": "xml"}, "expected one of json, yesno"),
    ("openai:m", {"temperature": "hot"}, "expected a number in [0, 2]"),
    ("openai:m", {"temperature": 3}, "expected a number in [0, 2]"),
    ("openai:m", {"max_concurrency": 0}, "in [1, 64]"),
    ("openai:m", {"max_tokens": 1.5}, "a whole number"),
    ("openai:m", {"base_url": "127.0.0.1:8080"}, "an http(s) URL"),
    ("openai:m", {"price_input": 1.0}, "go together"),
    ("minilm", {"mode": "json"}, "valid keys: tau, q_lo, q_hi, obs_weight"),
    ("minilm", {"tau": 0}, "tau"),
    ("oracle", {"tau": 1}, "takes no options"),
    ("llamacpp", {"base_url": "http://x/v1"}, "unknown critic option 'base_url'"),
])
def test_bad_options_are_one_line_naming_the_valid_keys(spec, options, words):
    with pytest.raises(CriticOptionError) as raised:
        check_options(spec, options)
    message = str(raised.value)
    assert words in message and "\n" not in message


def test_an_api_key_is_never_an_option():
    with pytest.raises(CriticOptionError, match="api_key_env=NAME"):
        check_options("openai:m", {"api_key": "sk-secret"})


def test_the_answer_changing_options_are_the_sampling_and_the_prompt():
    everything = {"base_url": "http://127.0.0.1:1/v1", "api_key_env": "MY_KEY", "mode": "json",
                  "temperature": 0.5, "max_tokens": 10, "few_shot": "none",
                  "max_concurrency": 2, "timeout_s": 5, "max_retries": 1,
                  "price_input": 1, "price_output": 2}
    assert set(answer_options("openai:m", everything)) == {"mode", "temperature",
                                                           "max_tokens", "few_shot"}
    assert constructor_options("openai:m", everything)["price_per_1m"] == (1.0, 2.0)


def test_every_option_is_a_keyword_of_its_critic():
    import inspect

    from vias.critics.llamacpp import LlamaCppCritic
    from vias.critics.minilm import MiniLMCritic
    from vias.critics.openai_compat import OpenAICritic

    keywords = {
        "openai": set(inspect.signature(OpenAICritic).parameters),
        "llamacpp": set(inspect.signature(LlamaCppCritic).parameters)
        | set(inspect.signature(OpenAICritic).parameters),
        "minilm": set(inspect.signature(MiniLMCritic).parameters),
    }
    for kind, names in keywords.items():
        given = {o.key for o in OPTIONS[kind]} - {"price_input", "price_output"}
        assert given <= names, kind


def test_help_lists_every_key():
    text = describe_options("openai:m")
    assert all(o.key in text for o in OPTIONS["openai"])


def test_prices_known_for_list_models_and_given_prices_only():
    assert has_prices("openai:gpt-4o-mini", {})
    assert not has_prices("openai:my-model", {})
    assert not has_prices("openai:gpt-4o", {"base_url": "http://127.0.0.1:9/v1"})
    assert has_prices("openai:my-model", {"price_input": 1, "price_output": 1})
    assert not has_prices("minilm", {})


def test_zero_shot_prompt_has_no_worked_examples():
    query = plate_query()
    assert len(score_messages(query)) == 8  # system, 3 examples (2 turns each), the question
    assert len(score_messages(query, few_shot="none")) == 2


def test_the_key_comes_from_the_named_variable_and_is_kept_out_of_config(monkeypatch):
    from vias.critics.base import CriticUnavailable

    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    monkeypatch.delenv("VIAS_OPENAI_API_KEY", raising=False)
    with pytest.raises(CriticUnavailable, match="MY_PROVIDER_KEY"):
        make_critic("openai:m", cache_path=":memory:", check=False,
                    base_url="https://api.example.com/v1", api_key_env="MY_PROVIDER_KEY")
    monkeypatch.setenv("MY_PROVIDER_KEY", "sk-very-secret")
    critic = make_critic("openai:m", cache_path=":memory:", check=False,
                         base_url="https://api.example.com/v1", api_key_env="MY_PROVIDER_KEY")
    with critic:
        assert "sk-very-secret" not in json.dumps(critic.config()) + repr(critic)
        assert "sk-very-secret" not in json.dumps(critic.cache_identity())


def _server_critic(fault_server, cache, **options):
    fault_server.default = lambda body: Reply(200, chat_body(json.dumps(
        {str(i): 0.1 * i for i in range(1, 6)})))
    return make_critic("openai:test-model", cache_path=cache, check=False,
                       **constructor_options("openai:test-model", {
                           "base_url": fault_server.url, **options}))


def test_options_that_do_not_change_answers_share_the_cache(fault_server, tmp_path):
    cache = tmp_path / "cache.sqlite"
    with _server_critic(fault_server, cache, max_concurrency=1) as first:
        first.score([plate_query()])
    asked = len([r for r in fault_server.requests if r.method == "POST"])
    with _server_critic(fault_server, cache, max_concurrency=3, timeout_s=9, max_retries=0,
                        price_input=1, price_output=1) as second:
        values = second.score([plate_query()])[0]
        assert second.stats.hits == 1
    assert len([r for r in fault_server.requests if r.method == "POST"]) == asked == 1
    assert values[0] == pytest.approx(0.1)


@pytest.mark.parametrize("change", [{"temperature": 0.7}, {"few_shot": "none"},
                                    {"max_tokens": 50}])
def test_options_that_change_answers_miss_the_cache(fault_server, tmp_path, change):
    cache = tmp_path / "cache.sqlite"
    with _server_critic(fault_server, cache) as first:
        first.score([plate_query()])
    with _server_critic(fault_server, cache, **change) as second:
        second.score([plate_query()])
        assert second.stats.hits == 0
    posts = [r for r in fault_server.requests if r.method == "POST"]
    assert len(posts) == 2
    if "temperature" in change:
        assert posts[1].body["temperature"] == 0.7


def test_the_guide_lists_every_option_of_every_critic():
    import re
    from pathlib import Path

    guide = Path(__file__).parents[2] / "docs" / "guide" / "critics.md"
    for section in re.split(r"^### ", guide.read_text(), flags=re.M)[1:]:
        kind = re.match(r"`(\w+)", section).group(1)
        listed = re.findall(r"^\| `(\w+)` \|", section, flags=re.M)
        assert listed == [o.key for o in OPTIONS[kind]], kind


def test_critic_eval_checks_its_options_before_making_the_critic(capsys):
    from vias.cli import main

    assert main(["critic-eval", "--critic", "minilm", "--critic-option", "mode=json"]) == 2
    assert "valid keys: tau, q_lo, q_hi, obs_weight" in capsys.readouterr().err
    assert main(["critic-eval", "--critic", "openai:m", "--critic-option", "help=1"]) == 0
    assert "api_key_env" in capsys.readouterr().out
