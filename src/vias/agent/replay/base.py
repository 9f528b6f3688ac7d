"""Replay data: what a buffer stores (Transition), samples (Batch), and the collate to tensors.

Each transition keeps (o, a, r, o', terminated, admissible(o'), f) as in the paper's
D <- D U {(o, a, r, o', f)} (Sec. 4.2), plus admissible(o) and the critic's values of every
admissible action of o (a query answers all of them): for VAS on all answered actions and
TDQN's optional validity loss. f is the critic's estimate of Q(o, a), NaN when the critic
was not asked.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import torch

from vias.agent.tokenizer import pad_sequences

_NO_ACTIONS = np.zeros((0, 3), dtype=np.int64)
_NO_ACTIONS.setflags(write=False)
_NO_VALUES = np.zeros(0, dtype=np.float64)
_NO_VALUES.setflags(write=False)


def _ids(a: Any, ndim: int) -> np.ndarray:
    """Read-only int64 array; arrays that are already so (the tokenizer's) are kept, not copied."""
    if isinstance(a, np.ndarray) and a.dtype == np.int64 and not a.flags.writeable:
        out = a
    else:
        out = np.array(a, dtype=np.int64)
        if ndim == 2 and out.size == 0:
            out = out.reshape(0, 3)
        out.setflags(write=False)
    if out.ndim != ndim or (ndim == 2 and out.shape[1] != 3):
        raise ValueError(
            f"expected an int array of {'[N, 3]' if ndim == 2 else '[T]'}, got shape {out.shape}"
        )
    return out


def _values(a: Any) -> np.ndarray:
    """Read-only float64 vector (kept as is when it already is one)."""
    if isinstance(a, np.ndarray) and a.dtype == np.float64 and not a.flags.writeable:
        out = a
    else:
        out = np.array(a, dtype=np.float64).reshape(-1)
        out.setflags(write=False)
    if out.ndim != 1:
        raise ValueError(f"expected a float vector, got shape {out.shape}")
    return out


@dataclass(eq=False)
class Transition:
    """One step (o, a, r, o', terminated, admissible(o'), f[, admissible(o), f(o, .)]).

    obs / next_obs: token ids [T]; action: (template, arg0, arg1); next_admissible: [N', 3].
    terminated: the episode ended in a terminal state (success). An episode cut at the step
    limit (truncation) is not terminated: its o' is still bootstrapped.
    f_admissible: the critic's values of the rows of ``admissible`` when it was asked about o
    (NaN where it could not say), empty when it was not asked.
    bootstrap_steps: k of a multi-step transition (``n_step``): reward is the discounted sum
    of k rewards and o' is k steps on, so the target bootstraps with gamma^k; 1 by default.
    """

    obs: np.ndarray
    action: tuple[int, int, int]
    reward: float
    next_obs: np.ndarray
    terminated: bool
    next_admissible: np.ndarray
    f: float = math.nan
    admissible: np.ndarray = field(default_factory=lambda: _NO_ACTIONS)
    f_admissible: np.ndarray = field(default_factory=lambda: _NO_VALUES)
    bootstrap_steps: int = 1

    def __post_init__(self):
        self.obs = _ids(self.obs, 1)
        self.next_obs = _ids(self.next_obs, 1)
        self.next_admissible = _ids(self.next_admissible, 2)
        self.admissible = _ids(self.admissible, 2)
        self.f_admissible = _values(self.f_admissible)
        if len(self.f_admissible) not in (0, len(self.admissible)):
            raise ValueError(
                f"f_admissible has {len(self.f_admissible)} values for "
                f"{len(self.admissible)} admissible actions (give one per action, or none)"
            )
        u, x, y = (int(v) for v in self.action)
        self.action = (u, x, y)
        self.reward = float(self.reward)
        self.terminated = bool(self.terminated)
        self.f = float(self.f)
        self.bootstrap_steps = int(self.bootstrap_steps)
        if self.bootstrap_steps < 1:
            raise ValueError(f"bootstrap_steps must be >= 1, got {self.bootstrap_steps}")

    def to_dict(self) -> dict[str, Any]:
        """Plain data (numpy arrays and Python scalars) for checkpoints."""
        return {
            "obs": self.obs,
            "action": self.action,
            "reward": self.reward,
            "next_obs": self.next_obs,
            "terminated": self.terminated,
            "next_admissible": self.next_admissible,
            "f": self.f,
            "admissible": self.admissible,
            "f_admissible": self.f_admissible,
            "bootstrap_steps": self.bootstrap_steps,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Transition:
        """Inverse of to_dict. The arrays are taken over (made read-only, not copied), so
        observations shared between transitions in a checkpoint stay shared in memory."""
        for key in ("obs", "next_obs", "next_admissible", "admissible", "f_admissible"):
            if key not in d:  # f_admissible: checkpoints from before it existed
                continue
            a = d[key]
            if isinstance(a, np.ndarray) and a.flags.writeable:
                a.setflags(write=False)
        return cls(**d)


@dataclass
class Batch:
    """A sampled mini-batch as tensors, ready for ``TDQNLearner.update``.

    Observations are deduplicated: ``obs_tokens`` holds each distinct o once and
    ``obs_index[i]`` is the row of transition i's o (likewise for o'). The admissible next
    actions of all transitions are flattened: ``next_actions[j]`` belongs to transition
    ``next_row[j]``, so the max over a' is one scatter, not a loop.
    """

    obs_tokens: torch.Tensor  # [U, T] long, distinct observations o, padded
    obs_lengths: torch.Tensor  # [U] long
    obs_index: torch.Tensor  # [B] long, row of obs_tokens for each transition
    actions: torch.Tensor  # [B, 3] long
    rewards: torch.Tensor  # [B] float32
    next_tokens: torch.Tensor  # [U', T'] long, distinct next observations o'
    next_lengths: torch.Tensor  # [U'] long
    next_index: torch.Tensor  # [B] long
    next_keys: list[bytes]  # [U'] identity of each distinct o' (its token bytes)
    terminated: torch.Tensor  # [B] float32, 1.0 where o' is terminal
    next_row: torch.Tensor  # [M] long, transition of each admissible next action
    next_actions: torch.Tensor  # [M, 3] long
    f: torch.Tensor  # [B] float32, NaN where the critic was not asked
    weights: torch.Tensor  # [B] float32 importance weights (all 1 without PER)
    indices: np.ndarray  # [B] int64 buffer indices, for update_priorities
    adm_row: torch.Tensor  # [K] long, transition of each admissible action of o
    adm_actions: torch.Tensor  # [K, 3] long
    adm_f: torch.Tensor  # [K] float32, the critic's value of each, NaN where not asked
    bootstrap_steps: torch.Tensor  # [B] float32, k of gamma^k in each target (1: one step)

    def __len__(self) -> int:
        return len(self.actions)

    def to(self, device: torch.device) -> Batch:
        """The batch with its tensors on ``device`` (itself when they are there already)."""
        return _tensors_to(self, device)


def _tensors_to(batch, device: torch.device):
    if batch.actions.device == device:
        return batch
    return dataclasses.replace(batch, **{
        f.name: getattr(batch, f.name).to(device) for f in dataclasses.fields(batch)
        if isinstance(getattr(batch, f.name), torch.Tensor)
    })


def dedup_sequences(seqs: Sequence[np.ndarray]) -> tuple[list[np.ndarray], np.ndarray, list[bytes]]:
    """Distinct sequences (first-seen order), the index of each input in them, and their keys."""
    first: dict[bytes, int] = {}
    unique: list[np.ndarray] = []
    index = np.empty(len(seqs), dtype=np.int64)
    for i, s in enumerate(seqs):
        key = s.tobytes()
        j = first.get(key)
        if j is None:
            j = first[key] = len(unique)
            unique.append(s)
        index[i] = j
    return unique, index, list(first)


def _flatten_actions(lists: Sequence[np.ndarray]) -> tuple[torch.Tensor, torch.Tensor]:
    counts = np.fromiter((len(a) for a in lists), dtype=np.int64, count=len(lists))
    rows = np.repeat(np.arange(len(lists), dtype=np.int64), counts)
    actions = np.concatenate(lists) if counts.sum() else np.zeros((0, 3), dtype=np.int64)
    return torch.from_numpy(rows), torch.from_numpy(np.ascontiguousarray(actions))


def collate(
    transitions: Sequence[Transition], indices: np.ndarray, weights: np.ndarray | None = None
) -> Batch:
    """Pad, deduplicate and flatten transitions into a Batch (no per-item loop in torch)."""
    n = len(transitions)
    obs_u, obs_index, _ = dedup_sequences([t.obs for t in transitions])
    next_u, next_index, next_keys = dedup_sequences([t.next_obs for t in transitions])
    obs_tokens, obs_lengths = pad_sequences(obs_u)
    next_tokens, next_lengths = pad_sequences(next_u)
    next_row, next_actions = _flatten_actions([t.next_admissible for t in transitions])
    adm_row, adm_actions = _flatten_actions([t.admissible for t in transitions])
    adm_f = np.concatenate(
        [np.zeros(0)]
        + [t.f_admissible if len(t.f_admissible) else np.full(len(t.admissible), np.nan)
           for t in transitions]
    ).astype(np.float32)
    scalars = np.array(
        [(t.reward, float(t.terminated), t.f, t.bootstrap_steps) for t in transitions],
        dtype=np.float32,
    ).reshape(n, 4)
    if weights is None:
        weights = np.ones(n, dtype=np.float32)
    return Batch(
        obs_tokens=obs_tokens,
        obs_lengths=obs_lengths,
        obs_index=torch.from_numpy(obs_index),
        actions=torch.tensor([t.action for t in transitions], dtype=torch.long).reshape(n, 3),
        rewards=torch.from_numpy(np.ascontiguousarray(scalars[:, 0])),
        next_tokens=next_tokens,
        next_lengths=next_lengths,
        next_index=torch.from_numpy(next_index),
        next_keys=next_keys,
        terminated=torch.from_numpy(np.ascontiguousarray(scalars[:, 1])),
        next_row=next_row,
        next_actions=next_actions,
        f=torch.from_numpy(np.ascontiguousarray(scalars[:, 2])),
        weights=torch.as_tensor(np.asarray(weights, dtype=np.float32)),
        indices=np.asarray(indices, dtype=np.int64),
        adm_row=adm_row,
        adm_actions=adm_actions,
        adm_f=torch.from_numpy(adm_f),
        bootstrap_steps=torch.from_numpy(np.ascontiguousarray(scalars[:, 3])),
    )


class ReplayBuffer(Protocol):
    """The interface every buffer implements (uniform, prioritized, reward_split)."""

    capacity: int

    def add(self, transition: Transition) -> None: ...

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch: ...

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None: ...

    def __len__(self) -> int: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


def check_sample_args(n_stored: int, batch_size: int) -> None:
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    if n_stored == 0:
        raise ValueError("cannot sample from an empty replay buffer")
