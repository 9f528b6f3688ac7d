"""The constant critic: one value for every action, a control rather than a language model.

Every (observation, action) gets the same value C (``constant:C``, C in [0, 1]). It ranks no
action above another, so whatever it changes in a method is not knowledge: a VAS term that
pulls every Q towards C tests whether a critic helps through optimism (C above the agent's
values) or shrinkage alone, apart from what it knows. Beside the random critic (mean 0.5,
no ranking either), ``constant:0.5`` tells the noise of random answers apart from their level.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vias.critics.base import Critic, CriticQuery


class ConstantCritic(Critic):
    is_language_model = False
    prompt_version = "constant-1"
    cacheable = False

    def __init__(self, value: float = 0.5):
        super().__init__()
        self.value = float(value)
        self.name = f"constant:{self.value:g}"
        self.model = "constant"

    def score(self, queries: Sequence[CriticQuery]) -> list[np.ndarray]:
        self.stats.queries += len(queries)
        return [np.full(len(query.actions), self.value) for query in queries]

    def config(self) -> dict:
        return {**super().config(), "value": self.value,
                "note": "one value for every action, not a language model"}
