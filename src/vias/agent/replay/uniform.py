"""Uniform replay: a ring of the last ``capacity`` transitions, sampled with replacement."""

from __future__ import annotations

from typing import Any

import numpy as np

from vias.agent.replay.base import Batch, Transition, check_sample_args, collate


class RingStorage:
    """The last ``capacity`` transitions; slot ``pos`` is written next (overwriting the oldest)."""

    def __init__(self, capacity: int):
        if capacity < 1:
            raise ValueError(f"replay capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.items: list[Transition] = []
        self.pos = 0

    def add(self, transition: Transition) -> int:
        """Store a transition; returns its slot."""
        if not isinstance(transition, Transition):
            raise TypeError(f"expected a Transition, got {type(transition).__name__}")
        slot = self.pos
        if len(self.items) < self.capacity:
            self.items.append(transition)
        else:
            self.items[slot] = transition
        self.pos = (slot + 1) % self.capacity
        return slot

    def __len__(self) -> int:
        return len(self.items)

    def gather(self, indices: np.ndarray) -> list[Transition]:
        items = self.items
        return [items[i] for i in indices.tolist()]

    def state_dict(self) -> dict[str, Any]:
        return {
            "capacity": self.capacity,
            "pos": self.pos,
            "items": [t.to_dict() for t in self.items],
        }

    def load_state_dict(self, state: dict[str, Any], kind: str) -> None:
        if int(state["capacity"]) != self.capacity:
            raise ValueError(
                f"{kind} replay capacity mismatch: checkpoint {state['capacity']}, "
                f"buffer {self.capacity}"
            )
        self.items = [Transition.from_dict(dict(d)) for d in state["items"]]
        self.pos = int(state["pos"])


class UniformReplay:
    kind = "uniform"

    def __init__(self, capacity: int):
        self.storage = RingStorage(capacity)
        self.capacity = self.storage.capacity

    def add(self, transition: Transition) -> None:
        self.storage.add(transition)

    def __len__(self) -> int:
        return len(self.storage)

    def sample_indices(self, batch_size: int, rng: np.random.Generator) -> np.ndarray:
        check_sample_args(len(self), batch_size)
        return rng.integers(0, len(self), size=batch_size)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        indices = self.sample_indices(batch_size, rng)
        return collate(self.storage.gather(indices), indices)

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """Uniform replay has no priorities: nothing to do."""

    def state_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **self.storage.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        _check_kind(state, self.kind)
        self.storage.load_state_dict(state, self.kind)


def _check_kind(state: dict[str, Any], kind: str) -> None:
    if state.get("kind") != kind:
        raise ValueError(f"replay state is of kind {state.get('kind')!r}, buffer is {kind!r}")
