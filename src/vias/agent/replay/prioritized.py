"""Proportional prioritized experience replay (Schaul et al. 2016), the paper's default (Sec. 4.3).

    P(i) = p_i / sum_k p_k,  p_i = (|TD_i| + eps)^alpha
    w_i = (N * P(i))^-beta / max_j w_j    (max over the sampled batch)

New transitions get the largest priority seen so far, so each is replayed at least once soon.
beta rises linearly from beta_start to exactly 1 over ``beta_steps`` calls to ``sample``
(one per learner update). Sampling is stratified: the total mass is cut into batch_size
equal segments and one point is drawn uniformly in each.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vias.agent.replay.base import Batch, Transition, check_sample_args, collate
from vias.agent.replay.sumtree import SumTree
from vias.agent.replay.uniform import RingStorage, _check_kind


class PrioritizedReplay:
    kind = "prioritized"

    def __init__(
        self,
        capacity: int,
        alpha: float = 0.6,
        beta_start: float = 0.4,
        beta_steps: int = 20_000,
        eps: float = 1e-6,
    ):
        if alpha < 0:
            raise ValueError(f"PER alpha must be >= 0, got {alpha}")
        if not 0 <= beta_start <= 1:
            raise ValueError(f"PER beta_start must be in [0, 1], got {beta_start}")
        if beta_steps < 1:
            raise ValueError(f"PER beta_steps must be >= 1, got {beta_steps}")
        if eps <= 0:
            raise ValueError(f"PER eps must be > 0, got {eps}")
        self.storage = RingStorage(capacity)
        self.capacity = self.storage.capacity
        self.tree = SumTree(self.capacity)
        self.alpha, self.beta_start, self.beta_steps, self.eps = alpha, beta_start, beta_steps, eps
        self.max_priority = 1.0  # largest p_i seen (already raised to alpha)
        self.n_sampled = 0  # calls to sample so far: drives beta

    @property
    def beta(self) -> float:
        """beta of the next sample: beta_start + (1 - beta_start) * n / beta_steps, capped at 1."""
        frac = min(1.0, self.n_sampled / self.beta_steps)
        return 1.0 if frac >= 1.0 else self.beta_start + (1.0 - self.beta_start) * frac

    def add(self, transition: Transition) -> None:
        slot = self.storage.add(transition)
        self.tree.update(slot, self.max_priority)

    def __len__(self) -> int:
        return len(self.storage)

    def sample_indices(
        self, batch_size: int, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """Slots drawn in proportion to priority, and their normalised importance weights."""
        check_sample_args(len(self), batch_size)
        total = self.tree.total
        points = (np.arange(batch_size) + rng.random(batch_size)) * (total / batch_size)
        indices = self.tree.find(points)
        probs = self.tree.get(indices) / total
        weights = (len(self) * probs) ** (-self.beta)
        weights /= weights.max()
        self.n_sampled += 1
        return indices, weights

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        indices, weights = self.sample_indices(batch_size, rng)
        return collate(self.storage.gather(indices), indices, weights)

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """p_i = (|TD_i| + eps)^alpha for the given slots (a repeated slot keeps its last TD)."""
        td = np.abs(np.asarray(td_errors, dtype=np.float64))
        if not np.all(np.isfinite(td)):
            raise ValueError("update_priorities: TD errors must be finite")
        priorities = (td + self.eps) ** self.alpha
        self.tree.update(np.asarray(indices, dtype=np.int64), priorities)
        if priorities.size:
            self.max_priority = max(self.max_priority, float(priorities.max()))

    def state_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            **self.storage.state_dict(),
            "priorities": self.tree.priorities,
            "max_priority": self.max_priority,
            "n_sampled": self.n_sampled,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        _check_kind(state, self.kind)
        self.storage.load_state_dict(state, self.kind)
        self.tree.load_state_dict(
            {"capacity": state["capacity"], "priorities": state["priorities"]}
        )
        self.max_priority = float(state["max_priority"])
        self.n_sampled = int(state["n_sampled"])
