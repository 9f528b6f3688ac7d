"""``nn.GRU`` over one sequence at a time, resumed from the prefix it shares with the last one.

Acting reads one observation a step, and consecutive observations share most of their text:
the goal, then the room and what lies in it come first, what is held and the previous action
last (on a random walk two thirds of the tokens are a prefix shared with the observation
before). The state after a prefix depends on the prefix and the weights alone, so while the
weights are those the last sequence was read with, only the new sequence's own tail is run,
from the state after the shared prefix. The same function of the same parameters.

Whether the weights are unchanged is read from the weights themselves (``torch.equal`` with
a copy taken when the states were computed): the learner changes them in many ways (Adam,
whose fused step leaves the tensors' version counters alone, Polyak averages, loading a
checkpoint or a shared VIS), and a comparison cannot miss one. A comparison costs a few
microseconds; a GRU step about fifty.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


class LastSequenceStates:
    """The states ``gru`` reached after each token of the last sequence it read here."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self._weights: list[torch.Tensor] = []
        self._tokens = np.empty(0, dtype=np.int64)
        self._states: torch.Tensor | None = None

    def final_state(self, gru: nn.GRU, embedding: nn.Embedding,
                    tokens: torch.Tensor) -> torch.Tensor:
        """The state after the last of ``tokens`` (one sequence [T], on the CPU): [1, H]."""
        weights = [embedding.weight, *gru.parameters()]
        ids = tokens.numpy()
        shared = 0
        if self._states is not None and self._same(weights):
            shared = _common_prefix(self._tokens, ids)
        else:
            self.clear()
        if shared == len(ids):  # the sequence is a prefix of the last one (or is it)
            return self._states[shared - 1 : shared]
        start = None if shared == 0 else self._states[shared - 1].view(1, 1, -1)
        tail, _ = gru(embedding(tokens[shared:]).unsqueeze(0), start)
        states = tail[0] if shared == 0 else torch.cat([self._states[:shared], tail[0]])
        if not self._weights:
            self._weights = [w.detach().clone() for w in weights]
        self._tokens, self._states = ids.copy(), states
        return states[-1:]

    def _same(self, weights: list[torch.Tensor]) -> bool:
        return len(weights) == len(self._weights) and all(
            torch.equal(now, then) for now, then in zip(weights, self._weights, strict=True))


def _common_prefix(a: np.ndarray, b: np.ndarray) -> int:
    """Length of the longest common prefix of two 1-D arrays."""
    n = min(len(a), len(b))
    differ = np.flatnonzero(a[:n] != b[:n])
    return int(differ[0]) if len(differ) else n
