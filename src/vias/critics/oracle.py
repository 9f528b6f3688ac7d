"""The oracle critic: exact Q* from the planner, optionally with Gaussian noise.

Not a language model: a perfect (``oracle``) or degraded (``oracle:SIGMA``) stand-in that
tells how much a critic of known quality helps. Q*(o, a) = gamma ** (optimal steps left
after a), so an action that reaches the goal is worth 1 and a dead end 0. Noise is drawn
from a generator seeded by (seed, observation, action), so the same question always gets
the same answer, whatever the order of the questions.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vias.critics.base import Critic, CriticError, CriticQuery
from vias.home.actions import Action
from vias.home.planner import PlanBudgetExceeded, q_star
from vias.home.tasks import TaskInstance
from vias.home.world import State


@dataclass(frozen=True)
class PlannerContext:
    """What the oracle needs beside the text: the instance, the state, the actions."""

    instance: TaskInstance
    state: State
    actions: tuple[Action, ...]


class OracleCritic(Critic):
    is_language_model = False
    prompt_version = "qstar-1"
    cacheable = False

    def __init__(self, sigma: float = 0.0, gamma: float = 0.9, seed: int = 0):
        super().__init__()
        if sigma < 0:
            raise CriticError(f"oracle noise must be >= 0, got {sigma}")
        if not 0.0 < gamma <= 1.0:
            raise CriticError(f"oracle gamma must be in (0, 1], got {gamma}")
        self.sigma, self.gamma, self.seed = sigma, gamma, seed
        self.name = "oracle" if sigma == 0 else f"oracle:{sigma:g}"
        self.model = "planner"

    def score(self, queries: Sequence[CriticQuery]) -> list[np.ndarray]:
        answers = []
        for query in queries:
            context = query.context
            if not isinstance(context, PlannerContext):
                raise CriticError(
                    "the oracle critic needs the simulator state: pass a PlannerContext as "
                    "CriticQuery.context"
                )
            try:
                values = np.asarray(
                    q_star(context.instance, context.state, list(context.actions), self.gamma)
                )
            except PlanBudgetExceeded:  # no exact answer: NaN, like a failed HTTP request
                values = np.full(len(context.actions), np.nan)
                self.stats.failures += 1
            if self.sigma > 0:
                values = np.clip(values + self.sigma * self._noise(query), 0.0, 1.0)
            answers.append(values)
            self.stats.queries += 1
        return answers

    def _noise(self, query: CriticQuery) -> np.ndarray:
        noise = np.empty(len(query.actions))
        for k, action in enumerate(query.actions):
            key = zlib.crc32(f"{self.seed}|{query.observation}|{action}".encode())
            noise[k] = np.random.default_rng(key).standard_normal()
        return noise

    def config(self) -> dict:
        return {**super().config(), "sigma": self.sigma, "gamma": self.gamma,
                "note": "planner oracle, not a language model"}
