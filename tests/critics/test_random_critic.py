"""The uniform-random critic: deterministic answers that carry no information."""

from __future__ import annotations

import numpy as np
import pytest

from vias.critics.base import CriticQuery, CriticUnavailable
from vias.critics.evaluation import evaluate_critic
from vias.critics.spec import make_critic, make_inner_critic
from vias.experiments.grid import is_language_model


def _queries(count=30):
    return [CriticQuery("put the plate on the kitchentable.", f"Obs: room {k}.",
                        ("walk to the kitchen", "grab the plate", f"open the cabinet {k}"))
            for k in range(count)]


def test_answers_are_uniform_deterministic_and_independent_of_order():
    critic = make_inner_critic("random")
    queries = _queries()
    first = critic.score(queries)
    again = critic.score(list(reversed(queries)))[::-1]
    for a, b in zip(first, again, strict=True):
        assert np.array_equal(a, b)
    values = np.concatenate(first)
    assert ((values >= 0) & (values <= 1)).all()
    assert 0.35 < values.mean() < 0.65 and values.std() > 0.2
    assert critic.stats.queries == 60
    other_seed = make_inner_critic("random", seed=1).score(queries)
    assert not np.array_equal(np.concatenate(other_seed), values)


def test_it_is_labelled_and_knows_nothing_of_the_task():
    assert not is_language_model("random")
    with make_critic("random", cache_path=":memory:") as critic:
        assert not critic.is_language_model
        report = evaluate_critic(critic, "prepare-food", states=60, protocol="paper")
    assert abs(report.spearman) < 0.3


def test_the_random_critic_takes_no_argument():
    with pytest.raises(CriticUnavailable, match="takes no argument"):
        make_inner_critic("random:0.3")
