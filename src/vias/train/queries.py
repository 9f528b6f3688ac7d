"""How many critic queries a run will make, how many the cache may hold, what they may cost.

Before a run (``vias train --dry-run``, ``vias sweep --dry-run``, ``vias reproduce --dry-run``):

* VIS asks once per collected observation: ``vis_observations`` plus ``vis_round_observations``
  per later round (at most: a collection may stop early);
* training asks every ``query_every`` environment steps of an episode (``query_fraction`` x
  the optimal plan length when unset: the mean over sampled training instances), so about
  ``steps / interval`` queries (an estimate); reward shaping with a critic that rates by a
  prompt of its own asks twice per queried step;
* LLM-greedy asks at every step of its evaluation episodes (at most the step limit each).

Which queries the cache already holds cannot be known before the run has met the states: the
figure given is the cache's answers of the same critic, capped at the total ("up to"). The
cost uses the tokens of a typical observation's prompt (about 4 characters a token) and the
critic's prices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vias.methods import get_method
from vias.methods.vas import query_interval
from vias.train.config import RunConfig

__all__ = ["QueryEstimate", "estimate_queries"]

SAMPLED_INSTANCES = 8
CHARS_PER_TOKEN = 4
ANSWER_TOKENS_PER_ACTION = 6  # '"12": 0.85, ' in a JSON answer


@dataclass(frozen=True)
class QueryEstimate:
    """The critic queries of one run (all zero for a method without a critic)."""

    vis: int = 0  # at most
    training: int = 0  # an estimate
    evaluation: int = 0  # at most
    interval: int | None = None  # steps between training queries
    cached_up_to: int = 0
    prompt_tokens: int = 0  # per query, estimated
    completion_tokens: int = 0
    price_per_1m: tuple[float, float] | None = None  # None: no known price
    budget: int | None = None  # --critic-budget: the most queries sent
    local: bool = False  # a server on a local address: no cost

    @property
    def total(self) -> int:
        return self.vis + self.training + self.evaluation

    @property
    def to_ask(self) -> int:
        """The queries that may reach the critic: the total less the cache's, at least, and
        no more than the budget."""
        left = max(0, self.total - self.cached_up_to)
        return left if self.budget is None else min(left, self.budget)

    @property
    def cost(self) -> float | None:
        """Estimated cost of the queries not in the cache (None without prices)."""
        if self.price_per_1m is None:
            return None
        p_in, p_out = self.price_per_1m
        per_query = (self.prompt_tokens * p_in + self.completion_tokens * p_out) / 1e6
        return self.to_ask * per_query

    def parts(self) -> str:
        words = []
        if self.vis:
            words.append(f"VIS up to {self.vis}")
        if self.training:
            words.append(f"training about {self.training} (every {self.interval} steps)")
        if self.evaluation:
            words.append(f"evaluation up to {self.evaluation}")
        return ", ".join(words) or "none"

    def line(self) -> str:
        """One line for a dry run."""
        if not self.total:
            return "critic queries: none (the method asks no critic)"
        text = (f"critic queries: about {self.total} ({self.parts()}); the cache holds up to "
                f"{self.cached_up_to} of them")
        if self.prompt_tokens:
            text += (f"; about {self.prompt_tokens} prompt + {self.completion_tokens} answer "
                     "tokens a query")
        if self.budget is not None and self.budget < self.total:
            text += f"; the budget sends at most {self.budget}"
        cost = self.cost
        if cost is not None:
            text += f"; estimated cost {cost:.2f}"
        elif self.local:
            text += "; no cost (a server on a local address)"
        elif self.prompt_tokens:
            text += "; no price known (--critic-option price_input=P price_output=P)"
        return text

    def as_dict(self) -> dict[str, Any]:
        return {"vis": self.vis, "training": self.training, "evaluation": self.evaluation,
                "total": self.total, "interval": self.interval,
                "cached_up_to": self.cached_up_to, "prompt_tokens": self.prompt_tokens,
                "completion_tokens": self.completion_tokens, "cost": self.cost,
                "budget": self.budget, "to_ask": self.to_ask}


def asks_in_training(method, config: RunConfig) -> bool:
    """Whether a run asks its critic during training: where an answer is used (VAS, RS, the
    agreement trust, which ranks the answers beside the returns)."""
    return method.asks_in_training or config.agent.critic_trust == "agreement"


def estimate_queries(config: RunConfig, *, cache_path: str | Path | None = None,
                     cache_entries: dict[str, int] | None = None) -> QueryEstimate:
    """The queries of the run of ``config`` (see the module docstring). ``cache_entries``
    (critic name -> answers, :func:`cache_entries`) saves reading the cache once per run."""
    method = get_method(config.method)
    if not method.uses_critic:
        return QueryEstimate()
    shaping = config.shaping
    from vias.methods.vis import critic_query

    env = config.make_env("train")
    lengths, limits, typical = [], [], None
    for seed in range(SAMPLED_INSTANCES):
        observation, info = env.reset(seed=seed)
        lengths.append(info["instance"]["optimal_length"])
        limits.append(info["max_steps"])
        typical = typical or critic_query(env, observation)
    optimal = sum(lengths) / len(lengths)
    vis = 0
    if method.vis:
        vis = shaping.vis_observations + (shaping.vis_rounds - 1) * shaping.vis_round_observations
    training, interval = 0, None
    if asks_in_training(method, config) and config.steps:
        interval = query_interval(round(optimal), shaping.query_every, shaping.query_fraction)
        training = math.ceil(config.steps / interval)
        if method.rs and _rates_by_prompt(config):
            training *= 2
    evaluation = 0 if method.learns else config.eval_episodes * max(limits)
    total = vis + training + evaluation
    if cache_entries is None:
        cache_entries = cache_counts(config.critic_cache if cache_path is None else cache_path)
    prompt_tokens, completion_tokens = _tokens(config, typical)
    return QueryEstimate(
        vis=vis, training=training, evaluation=evaluation, interval=interval,
        cached_up_to=min(total, cache_entries.get(config.critic.strip(), 0)),
        prompt_tokens=prompt_tokens, completion_tokens=completion_tokens,
        price_per_1m=_price(config), budget=config.critic_budget, local=_local(config),
    )


def cache_counts(path: str | Path | None) -> dict[str, int]:
    """Stored score answers per critic name in the cache at ``path`` (nothing is created)."""
    from vias.critics.cache import CriticCache, default_cache_path

    path = Path(path) if path else default_cache_path()
    if str(path) == ":memory:" or not path.is_file():
        return {}
    cache = CriticCache(path)
    try:
        counts: dict[str, int] = {}
        for group in cache.summary()["groups"]:
            if group["kind"] == "score":
                counts[group["critic"]] = counts.get(group["critic"], 0) + group["entries"]
        return counts
    finally:
        cache.close()


def _kind(config: RunConfig) -> str:
    from vias.critics.spec import parse_spec

    return parse_spec(config.critic)[0]


def _mode(config: RunConfig) -> str | None:
    """json / yesno for the chat critics, None for the others."""
    kind = _kind(config)
    if kind not in ("openai", "llamacpp"):
        return None
    return config.critic_options.get("mode", "json" if kind == "openai" else "yesno")


def _rates_by_prompt(config: RunConfig) -> bool:
    return _mode(config) == "json"


def _tokens(config: RunConfig, query) -> tuple[int, int]:
    """Prompt and answer tokens of one query about a typical observation (chat critics)."""
    from vias.critics import prompt as prompts

    mode = _mode(config)
    if mode is None:
        return 0, 0
    if mode == "yesno":  # one request per action, one answer token each
        chars = sum(len(m["content"]) for a in query.actions
                    for m in prompts.yesno_messages(query, a))
        return math.ceil(chars / CHARS_PER_TOKEN), len(query.actions)
    messages = prompts.score_messages(query, gamma=config.agent.gamma,
                                      few_shot=config.critic_options.get("few_shot", "paper"))
    chars = sum(len(m["content"]) for m in messages)
    return math.ceil(chars / CHARS_PER_TOKEN), ANSWER_TOKENS_PER_ACTION * len(query.actions)


def _local(config: RunConfig) -> bool:
    from vias.critics.openai_compat import DEFAULT_BASE_URL, is_local_url

    kind = _kind(config)
    return kind == "llamacpp" or (kind == "openai" and is_local_url(
        config.critic_options.get("base_url", DEFAULT_BASE_URL)))


def _price(config: RunConfig) -> tuple[float, float] | None:
    from vias.critics.openai_compat import PRICES_PER_1M
    from vias.critics.options import has_prices

    options = config.critic_options
    if not has_prices(config.critic, options):
        return None
    if "price_input" in options:
        return float(options["price_input"]), float(options["price_output"])
    model = config.critic.partition(":")[2].strip()
    best = max((k for k in PRICES_PER_1M if model.startswith(k)), key=len)
    return PRICES_PER_1M[best]
