"""Language-model critics that estimate Q for (observation, action) pairs, and their cache.

Typical use (the training loop)::

    from vias.critics import CriticQuery, make_critic

    critic = make_critic("minilm")              # or "openai:gpt-4o", "llamacpp", "oracle:0.2"
    values = critic.score([CriticQuery(goal, obs_text, tuple(actions))])[0]  # NaN = unknown
    rating = critic.rate(query, executed_action)                             # +1 / 0 / -1 / None
    stats = critic.stats.as_dict()
    critic.close()

Heavy modules (torch, httpx, xllamacpp) load only when their critic is made.
"""

from vias.critics.base import (
    RATING_MARGIN,
    Answer,
    CacheMiss,
    Critic,
    CriticError,
    CriticQuery,
    CriticStats,
    CriticUnavailable,
    rating_from_values,
)
from vias.critics.cache import CachedCritic, CriticCache, default_cache_path
from vias.critics.spec import SPEC_FORMS, make_critic, make_inner_critic, parse_spec

__all__ = [
    "RATING_MARGIN",
    "SPEC_FORMS",
    "Answer",
    "CacheMiss",
    "CachedCritic",
    "Critic",
    "CriticCache",
    "CriticError",
    "CriticQuery",
    "CriticStats",
    "CriticUnavailable",
    "default_cache_path",
    "make_critic",
    "make_inner_critic",
    "parse_spec",
    "rating_from_values",
]
