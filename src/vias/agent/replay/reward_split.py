"""TDQN's own replay (Hausknecht et al. 2020): transitions with a positive reward are kept in a
separate ring, and a fixed fraction of every batch is drawn from it, so the rare successes are
not drowned by the many zero-reward steps. Both parts are sampled uniformly with replacement.

Sample indices: slot ``i`` of the ordinary ring is ``i``; slot ``i`` of the positive ring
is ``capacity + i``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vias.agent.replay.base import Batch, Transition, check_sample_args, collate
from vias.agent.replay.uniform import RingStorage, _check_kind


class RewardSplitReplay:
    kind = "reward_split"

    def __init__(
        self, capacity: int, positive_fraction: float = 0.5, positive_capacity: int | None = None
    ):
        if not 0 <= positive_fraction <= 1:
            raise ValueError(f"positive_fraction must be in [0, 1], got {positive_fraction}")
        self.rest = RingStorage(capacity)
        self.capacity = self.rest.capacity
        self.positive = RingStorage(positive_capacity or capacity)
        self.positive_fraction = float(positive_fraction)

    def add(self, transition: Transition) -> None:
        (self.positive if transition.reward > 0 else self.rest).add(transition)

    def __len__(self) -> int:
        return len(self.rest) + len(self.positive)

    def sample_indices(self, batch_size: int, rng: np.random.Generator) -> np.ndarray:
        check_sample_args(len(self), batch_size)
        n_pos = round(self.positive_fraction * batch_size) if len(self.positive) else 0
        if not len(self.rest):
            n_pos = batch_size
        empty = np.zeros(0, dtype=np.int64)
        pos = rng.integers(0, len(self.positive), size=n_pos) if n_pos else empty
        n_rest = batch_size - n_pos
        rest = rng.integers(0, len(self.rest), size=n_rest) if n_rest else empty
        return np.concatenate([pos + self.capacity, rest]).astype(np.int64)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        indices = self.sample_indices(batch_size, rng)
        is_pos = indices >= self.capacity
        transitions = [
            self.positive.items[i - self.capacity] if p else self.rest.items[i]
            for i, p in zip(indices.tolist(), is_pos.tolist(), strict=True)
        ]
        return collate(transitions, indices)

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """No priorities here: nothing to do."""

    def state_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "positive_fraction": self.positive_fraction,
            "rest": self.rest.state_dict(),
            "positive": self.positive.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        _check_kind(state, self.kind)
        self.rest.load_state_dict(state["rest"], self.kind)
        self.positive.load_state_dict(state["positive"], self.kind)
        self.positive_fraction = float(state["positive_fraction"])
