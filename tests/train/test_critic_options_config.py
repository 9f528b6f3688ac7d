"""Critic options and budgets in a run's config: checked before training, kept on resume."""

import pytest

from vias.train.config import RunConfig
from vias.train.queries import estimate_queries


def test_options_are_checked_and_typed_by_validate():
    config = RunConfig(method="tdqn-vias", critic="openai:m",
                       critic_options={"temperature": "0.5", "mode": "yesno"})
    config.validate()
    assert config.critic_options == {"mode": "yesno", "temperature": 0.5}
    with pytest.raises(ValueError, match="valid keys: base_url"):
        RunConfig(method="tdqn-vias", critic="openai:m", critic_options={"x": 1}).validate()


def test_a_method_without_critic_ignores_them():
    RunConfig(method="tdqn", critic="minilm", critic_options={"mode": "json"}).validate()


@pytest.mark.parametrize(("changes", "words"), [
    ({"critic_budget": 0}, "critic_budget must be >= 1"),
    ({"critic_cost_budget": 5.0}, "needs prices"),
    ({"critic_cost_budget": -1.0, "critic_options": {"price_input": 1, "price_output": 1}},
     "must be > 0"),
])
def test_bad_budgets(changes, words):
    with pytest.raises(ValueError, match=words):
        RunConfig(method="tdqn-vias", critic="openai:my-model", **changes).validate()


def test_identity_holds_the_answer_changing_options_only():
    plain = RunConfig(method="tdqn-vias", critic="openai:m")
    served = RunConfig(method="tdqn-vias", critic="openai:m", critic_budget=10,
                       critic_options={"base_url": "http://127.0.0.1:1/v1", "max_retries": 1})
    assert served.identity() == plain.identity()
    assert "critic_options" not in plain.identity()  # configs from before options still match
    hotter = RunConfig(method="tdqn-vias", critic="openai:m",
                       critic_options={"temperature": 0.7})
    assert hotter.identity()["critic_options"] == {"temperature": 0.7}


def test_options_survive_the_config_file():
    config = RunConfig(method="tdqn-vias", critic="openai:m", critic_budget=5,
                       critic_options={"mode": "yesno"})
    again = RunConfig.from_dict(config.to_dict())
    assert again.critic_options == {"mode": "yesno"} and again.critic_budget == 5
    old = config.to_dict()
    for name in ("critic_options", "critic_budget", "critic_cost_budget"):
        old.pop(name)
    assert RunConfig.from_dict(old).critic_options == {}


def test_query_estimate_follows_the_method(tiny):
    vias = estimate_queries(tiny(method="tdqn-vias", critic="minilm", steps=300,
                                 critic_cache=":memory:"))
    assert vias.vis == 30 + 4 * 10  # vis_observations + (vis_rounds - 1) x round observations
    assert vias.training == -(-300 // vias.interval)
    assert vias.evaluation == 0 and vias.cost is None
    vis = tiny(method="tdqn-vias", critic="minilm", steps=300, critic_cache=":memory:")
    vis.shaping.query_every = 5
    assert estimate_queries(vis).training == 60
    greedy = estimate_queries(tiny(method="llm-greedy", critic="minilm",
                                   critic_cache=":memory:"))
    assert greedy.vis == greedy.training == 0 and greedy.evaluation > 0
    assert estimate_queries(tiny(method="tdqn")).total == 0


def test_query_estimate_prices_a_chat_critic_and_honours_the_budget(tiny):
    config = tiny(method="tdqn-vas", critic="openai:my-model", steps=400, critic_budget=50,
                  critic_cache=":memory:",
                  critic_options={"price_input": 1.0, "price_output": 2.0})
    estimate = estimate_queries(config)
    assert estimate.prompt_tokens > 100 and estimate.completion_tokens > 0
    assert estimate.to_ask == 50
    per_query = (estimate.prompt_tokens * 1.0 + estimate.completion_tokens * 2.0) / 1e6
    assert estimate.cost == pytest.approx(50 * per_query)
    zero_shot = estimate_queries(tiny(method="tdqn-vas", critic="openai:my-model",
                                      critic_cache=":memory:",
                                      critic_options={"few_shot": "none"}))
    assert zero_shot.prompt_tokens < estimate.prompt_tokens


def test_query_estimate_counts_what_the_cache_holds(tmp_path, tiny):
    from vias.critics.spec import make_critic

    cache = tmp_path / "cache.sqlite"
    with make_critic("minilm", cache_path=cache) as critic:
        env = tiny().make_env("train")
        from vias.methods.vis import critic_query

        observation, _ = env.reset(seed=0)
        critic.score([critic_query(env, observation)])
    config = tiny(method="tdqn-vias", critic="minilm", critic_cache=str(cache))
    assert estimate_queries(config).cached_up_to == 1


def test_vis_is_shared_only_between_runs_whose_critic_answers_alike(tiny):
    from vias.train.vis_share import vis_key

    plain = tiny(method="tdqn-vias", critic="openai:m")
    served = tiny(method="tdqn-vias", critic="openai:m",
                  critic_options={"base_url": "http://127.0.0.1:1/v1", "max_concurrency": 2})
    hotter = tiny(method="tdqn-vias", critic="openai:m", critic_options={"temperature": 0.5})
    limited = tiny(method="tdqn-vias", critic="openai:m", critic_budget=10)
    assert vis_key(served) == vis_key(plain)
    assert len({vis_key(plain), vis_key(hotter), vis_key(limited)}) == 3
