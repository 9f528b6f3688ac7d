"""Spec strings and make_critic."""

from __future__ import annotations

import pytest
from critics_testlib import plate_query

from vias.critics import CachedCritic, CriticError, CriticUnavailable, make_critic, parse_spec


def test_parse_spec():
    assert parse_spec("minilm") == ("minilm", "")
    assert parse_spec("openai:gpt-4o") == ("openai", "gpt-4o")
    assert parse_spec(" llamacpp:/m/x.gguf ") == ("llamacpp", "/m/x.gguf")
    assert parse_spec("oracle:0.2") == ("oracle", "0.2")
    assert parse_spec("openai:models/gemini-2.0-flash") == ("openai", "models/gemini-2.0-flash")


@pytest.mark.parametrize("spec", ["gpt4", "", "anthropic:claude", "minilm:big"])
def test_unknown_specs_name_the_valid_forms(spec):
    with pytest.raises(CriticUnavailable) as info:
        make_critic(spec, cache_path=":memory:")
    if spec != "minilm:big":
        assert "openai:MODEL" in str(info.value) and "llamacpp" in str(info.value)


def test_bad_arguments():
    with pytest.raises(CriticUnavailable, match="needs a model"):
        make_critic("openai:", cache_path=":memory:")
    with pytest.raises(CriticUnavailable, match="gguf"):
        make_critic("llamacpp:/tmp/model.bin", cache_path=":memory:")
    with pytest.raises(CriticUnavailable, match="not found"):
        make_critic("llamacpp:/nonexistent/model.gguf", cache_path=":memory:")
    with pytest.raises(CriticUnavailable, match="number"):
        make_critic("oracle:lots", cache_path=":memory:")
    with pytest.raises(CriticError, match="unknown option"):
        make_critic("minilm", cache_path=":memory:", temperature=0.5)
    with pytest.raises(CriticError, match="unknown option"):
        make_critic("openai:m", cache_path=":memory:", base_url="http://127.0.0.1:9", tau=1)


def test_minilm_is_cached(tmp_path, minilm):
    critic = make_critic("minilm", cache_path=tmp_path / "c.sqlite")
    assert isinstance(critic, CachedCritic)
    assert critic.config()["critic"] == "minilm" and critic.config()["cache"].endswith("c.sqlite")
    critic.score([plate_query()])
    critic.close()


def test_common_options_gamma_and_seed(minilm):
    # the training loop passes the same two options to every kind
    make_critic("minilm", cache_path=":memory:", gamma=0.95, seed=3).close()
    url = "http://127.0.0.1:9/v1"
    one, two = (
        make_critic(
            "openai:m", cache_path=":memory:", base_url=url, gamma=0.95, seed=seed, check=False
        )
        for seed in (1, 2)
    )
    assert one.cache_identity() == two.cache_identity()  # answers shared across run seeds
    assert one.cache_identity()["gamma"] == 0.95
    one.close()
    two.close()


def test_check_runs_at_make_time():
    with pytest.raises(CriticUnavailable, match="unreachable"):
        make_critic("openai:m", cache_path=":memory:", base_url="http://127.0.0.1:9/v1")
    # check=False defers it
    critic = make_critic(
        "openai:m", cache_path=":memory:", base_url="http://127.0.0.1:9/v1", check=False
    )
    critic.close()


def test_oracle_is_not_a_language_model():
    try:
        critic = make_critic("oracle:0.2", cache_path=":memory:")
    except CriticUnavailable as error:
        pytest.skip(f"oracle not available: {error}")
    assert not critic.is_language_model
    assert critic.name == "oracle:0.2"
    critic.close()
