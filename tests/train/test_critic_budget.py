"""A run's critic budget: it stops asking, goes on with f unknown, and survives a resume."""

import json

import numpy as np
import pytest

from vias.critics.budget import QueryBudget
from vias.critics.cache import CachedCritic, CriticCache
from vias.critics.oracle import OracleCritic
from vias.train.folder import NONDETERMINISTIC_COLUMNS, RunFolder
from vias.train.loop import Trainer

BUDGET = 100  # VIS asks 70 (30 + 4 rounds x 10), training the rest until the budget is spent


class Interrupted(Exception):
    pass


class StopsAfter(CachedCritic):
    """A cached critic whose process dies (an exception) at its N-th batch."""

    def __init__(self, *args, stop_at: int | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.stop_at, self.batches = stop_at, 0

    def score_answers(self, queries):
        self.batches += 1
        if self.batches == self.stop_at:
            raise Interrupted
        return super().score_answers(queries)


def _critic(stop_at=None):
    # the oracle is never cached: every query reaches it, so the budget is spent alike in
    # every run, whatever the cache holds
    return StopsAfter(OracleCritic(sigma=0.1, seed=0), CriticCache(":memory:"),
                      budget=QueryBudget(BUDGET), stop_at=stop_at)


def _config(tiny):
    return tiny(method="tdqn-vias", critic="oracle:0.1", steps=240, critic_budget=BUDGET)


def comparable(out):
    return [{k: v for k, v in row.items() if k not in NONDETERMINISTIC_COLUMNS}
            for row in RunFolder(out).read_metrics()]


def test_a_spent_budget_leaves_f_unknown_and_is_recorded(tmp_path, tiny, capsys):
    trainer = Trainer(_config(tiny), tmp_path / "run", critic=_critic())
    trainer.run()
    assert trainer.budget.asked == BUDGET and trainer.budget.unasked > 0
    printed = capsys.readouterr()
    assert (printed.out + printed.err).count("critic budget reached") == 1
    rows = RunFolder(tmp_path / "run").read_metrics()
    assert rows[0]["critic_over_budget"] == "0" and rows[-1]["critic_over_budget"] == "1"
    assert rows[-1]["critic_budget_left"] == "0"
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    assert result["critic_budget"]["reached"] and result["critic_budget"]["asked"] == BUDGET
    f = np.array([t.f for t in trainer.replay.storage.items])
    assert np.isnan(f[-50:]).all()  # the last steps were not asked


def test_a_resumed_run_goes_on_with_what_is_left(tmp_path, tiny):
    Trainer(_config(tiny), tmp_path / "reference", quiet=True, critic=_critic()).run()
    out = tmp_path / "stopped"
    with pytest.raises(Interrupted):  # dies after the step-80 checkpoint, budget not yet spent
        Trainer(_config(tiny), out, quiet=True, critic=_critic(stop_at=80)).run()
    saved = RunFolder(out).load_checkpoint()
    assert 0 < saved["critic_budget"]["asked"] < BUDGET
    resumed = Trainer(_config(tiny), out, quiet=True, critic=_critic())
    resumed.run()
    assert resumed.budget.asked == BUDGET
    assert comparable(out) == comparable(tmp_path / "reference")
