"""D_init of VIS (Sec. 4.1): the critic's values of every admissible action of the observations
collected before training, kept for the whole run.

VIS pre-trains on it (Eq. 3). The learner may also keep it in the loss during training, as a
second replay that nothing evicts, so that the values fitted before training are not
forgotten where training data does not reach (see ``AgentConfig.init_weight``).

A sample is a set of observations with all their answered actions: ``InitBatch`` holds each
observation once (padded tokens) and the (observation row, action, f) of every pair.

The critic's values are kept as answered; what a batch carries is the target
``prior + trust (f - prior)`` (``shrink``; by default trust 1, f itself), so that a critic
whose values are not returns moves the network only as far as it is trusted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from vias.agent.replay.base import _flatten_actions, _ids, _tensors_to
from vias.agent.tokenizer import pad_sequences


@dataclass
class InitBatch:
    """Observations of D_init and all their answered (action, f) pairs, as tensors."""

    obs_tokens: torch.Tensor  # [U, T] long, the sampled observations, padded
    obs_lengths: torch.Tensor  # [U] long
    obs_index: torch.Tensor  # [M] long, row of obs_tokens of each pair
    actions: torch.Tensor  # [M, 3] long
    f: torch.Tensor  # [M] float32, the critic's values (never NaN)

    def __len__(self) -> int:
        return len(self.actions)

    def to(self, device: torch.device) -> InitBatch:
        """The batch with its tensors on ``device`` (itself when they are there already)."""
        return _tensors_to(self, device)


class InitBuffer:
    """(o, A(o), f(o, .)) rows; ``sample`` draws observations without replacement."""

    def __init__(self) -> None:
        self.obs: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.values: list[np.ndarray] = []
        self.prior = 0.0  # the target of a critic trusted not at all
        self.trust = 1.0

    def shrink(self, prior: float, trust: float) -> None:
        """Batches from now on carry ``prior + trust (f - prior)`` in place of f."""
        if not (np.isfinite(prior) and 0.0 <= trust <= 1.0):
            raise ValueError(f"InitBuffer.shrink: need a finite prior and trust in [0, 1], "
                             f"got {prior!r} and {trust!r}")
        self.prior, self.trust = float(prior), float(trust)

    def add(self, obs_tokens: np.ndarray, actions: np.ndarray, f: np.ndarray) -> bool:
        """Store the answered actions of one observation (NaN values are dropped).

        Returns whether anything was stored (False when the critic answered none).
        """
        actions = _ids(actions, 2)
        f = np.asarray(f, dtype=np.float64).reshape(-1)
        if len(f) != len(actions):
            raise ValueError(f"InitBuffer.add: {len(actions)} actions but {len(f)} values")
        known = ~np.isnan(f)
        if not known.any():
            return False
        self.obs.append(_ids(obs_tokens, 1))
        self.actions.append(_ids(actions[known], 2))
        self.values.append(f[known])
        return True

    def __len__(self) -> int:
        return len(self.obs)

    @property
    def n_pairs(self) -> int:
        return sum(len(a) for a in self.actions)

    def mean_value(self) -> float:
        """The critic's mean answer over every stored pair (as answered, before ``shrink``)."""
        if not self.values:
            raise ValueError("D_init is empty: no answers to average")
        return float(np.mean(np.concatenate(self.values)))

    def batch(self, rows: np.ndarray) -> InitBatch:
        rows = np.asarray(rows, dtype=np.int64)
        tokens, lengths = pad_sequences([self.obs[r] for r in rows])
        obs_index, actions = _flatten_actions([self.actions[r] for r in rows])
        f = np.concatenate([self.values[r] for r in rows]) if len(rows) else np.zeros(0)
        if self.trust != 1.0:
            f = self.prior + self.trust * (f - self.prior)
        return InitBatch(tokens, lengths, obs_index, actions,
                         torch.from_numpy(f.astype(np.float32)))

    def sample(self, n_observations: int, rng: np.random.Generator) -> InitBatch:
        """``n_observations`` distinct observations (all of them if fewer are stored)."""
        if not self.obs:
            raise ValueError("cannot sample from an empty D_init")
        if n_observations < 1:
            raise ValueError(f"n_observations must be >= 1, got {n_observations}")
        size = min(n_observations, len(self.obs))
        return self.batch(rng.choice(len(self.obs), size=size, replace=False))

    def state_dict(self) -> dict[str, Any]:
        return {"obs": self.obs, "actions": self.actions, "values": self.values,
                "prior": self.prior, "trust": self.trust}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.obs = [_ids(o, 1) for o in state["obs"]]
        self.actions = [_ids(a, 2) for a in state["actions"]]
        self.values = [np.asarray(v, dtype=np.float64) for v in state["values"]]
        self.shrink(state.get("prior", 0.0), state.get("trust", 1.0))  # absent: saved before
