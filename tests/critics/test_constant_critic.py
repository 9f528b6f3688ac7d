"""The constant critic: one value for every action, labelled as a control."""

from __future__ import annotations

import numpy as np
import pytest

from vias.critics.base import CriticQuery, CriticUnavailable
from vias.critics.evaluation import evaluate_critic
from vias.critics.spec import make_critic, make_inner_critic
from vias.experiments.grid import is_language_model


def test_every_action_gets_the_value_asked_for():
    critic = make_inner_critic("constant:0.25", seed=3, gamma=0.9)
    queries = [CriticQuery("put the plate on the kitchentable.", f"Obs: room {k}.",
                           tuple(f"open the cabinet {j}" for j in range(k + 1)))
               for k in range(5)]
    answers = critic.score(queries)
    assert [len(a) for a in answers] == [1, 2, 3, 4, 5]
    assert all(np.array_equal(a, np.full(len(a), 0.25)) for a in answers)
    assert critic.stats.queries == 5
    assert critic.name == "constant:0.25"


def test_it_is_labelled_a_control_and_ranks_nothing():
    assert not is_language_model("constant:0.5")
    with make_critic("constant:0.5", cache_path=":memory:") as critic:
        assert not critic.is_language_model
        report = evaluate_critic(critic, "prepare-food", states=40, protocol="paper")
    assert np.isnan(report.spearman)  # all values tie: no ranking to correlate


@pytest.mark.parametrize("spec, message", [
    ("constant", "needs a value C in"),
    ("constant:high", "needs a value C in"),
    ("constant:1.5", r"needs C in \[0, 1\]"),
    ("constant:-0.1", r"needs C in \[0, 1\]"),
])
def test_a_value_outside_the_returns_is_refused_with_the_fix(spec, message):
    with pytest.raises(CriticUnavailable, match=message):
        make_inner_critic(spec)
