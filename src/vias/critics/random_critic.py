"""The uniform-random critic: the floor of critic quality, not a language model.

Every (observation, action) gets a value drawn uniformly from [0, 1] by a generator seeded
with (seed, observation, action): the same question always gets the same answer, whatever
the order of the questions, and the answers carry no information about the task. It marks
the left end of the critic-quality curve (what VIAS does with a critic that knows nothing).
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence

import numpy as np

from vias.critics.base import Critic, CriticQuery


class RandomCritic(Critic):
    is_language_model = False
    prompt_version = "uniform-1"
    cacheable = False

    def __init__(self, seed: int = 0, gamma: float = 0.9):
        super().__init__()
        self.seed = seed
        self.name = "random"
        self.model = "uniform"

    def score(self, queries: Sequence[CriticQuery]) -> list[np.ndarray]:
        answers = []
        for query in queries:
            values = np.empty(len(query.actions))
            for k, action in enumerate(query.actions):
                key = zlib.crc32(f"{self.seed}|{query.observation}|{action}".encode())
                values[k] = np.random.default_rng(key).random()
            answers.append(values)
            self.stats.queries += 1
        return answers

    def config(self) -> dict:
        return {**super().config(), "seed": self.seed,
                "note": "uniform-random values, not a language model"}
