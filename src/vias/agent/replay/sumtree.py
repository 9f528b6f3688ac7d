"""Sum tree: priorities of a fixed number of slots with O(log n) update and prefix-sum search.

Leaves hold the priorities of slots 0..capacity-1 (padded with zeros to a power of two);
each inner node holds the sum of its two children, the root the total. Both update and
find take whole arrays of indices / values and walk the levels together (numpy, no Python
loop over the batch).
"""

from __future__ import annotations

import math

import numpy as np


class SumTree:
    def __init__(self, capacity: int):
        if capacity < 1:
            raise ValueError(f"SumTree capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self._leaves = 1 << (self.capacity - 1).bit_length()  # power of two >= capacity
        self._depth = self._leaves.bit_length() - 1
        self._tree = np.zeros(2 * self._leaves, dtype=np.float64)  # node i: children 2i, 2i+1
        self._view = memoryview(self._tree)  # same memory, element access as Python floats

    @property
    def total(self) -> float:
        return float(self._tree[1])

    @property
    def priorities(self) -> np.ndarray:
        """A copy of the priorities of all slots [capacity]."""
        return self._tree[self._leaves : self._leaves + self.capacity].copy()

    def get(self, indices: np.ndarray | int) -> np.ndarray:
        return self._tree[self._leaves + self._check(indices)]

    def update(self, indices: np.ndarray | int, priorities: np.ndarray | float) -> None:
        """Set the priorities of slots; with repeated indices the last value wins."""
        if isinstance(indices, int | np.integer) and isinstance(priorities, float | int):
            self._update_one(int(indices), float(priorities))
            return
        idx = self._check(indices).reshape(-1)
        p = np.broadcast_to(np.asarray(priorities, dtype=np.float64), idx.shape)
        if not np.all(np.isfinite(p)) or np.any(p < 0):
            raise ValueError("SumTree priorities must be finite and >= 0")
        tree = self._tree
        node = idx + self._leaves
        tree[node] = p
        # recompute (not add deltas to) each touched parent, level by level: no float drift
        for _ in range(self._depth):
            node = node >> 1  # a parent listed twice is just written twice, same value
            tree[node] = tree[2 * node] + tree[2 * node + 1]

    def _update_one(self, index: int, priority: float) -> None:
        """One slot (each add): Python floats through a memoryview, ~10x faster than numpy."""
        if not 0 <= index < self.capacity:
            raise IndexError(f"SumTree index out of range [0, {self.capacity})")
        if not 0 <= priority < math.inf:
            raise ValueError("SumTree priorities must be finite and >= 0")
        view = self._view
        node = index + self._leaves
        view[node] = priority
        for _ in range(self._depth):
            node >>= 1
            view[node] = view[2 * node] + view[2 * node + 1]

    def find(self, values: np.ndarray | float) -> np.ndarray:
        """For each value v, the slot i with prefix(i) <= v < prefix(i + 1), prefix(i) being the
        sum of the priorities of slots before i; i.e. the first i whose cumulative sum exceeds
        v. Values outside [0, total) give the first / last slot of positive priority."""
        if self.total <= 0:
            raise ValueError("SumTree.find on a tree whose priorities are all zero")
        v = np.maximum(np.array(values, dtype=np.float64, ndmin=1), 0.0)
        node = np.ones(v.shape, dtype=np.int64)
        for _ in range(self._depth):
            left = 2 * node
            left_sum = self._tree[left]
            # go right only where v is past the left subtree and the right one has mass,
            # so float round-off can never land on an empty slot
            right = (v >= left_sum) & (self._tree[left + 1] > 0)
            v = np.where(right, v - left_sum, v)
            node = left + right
        return node - self._leaves

    def _check(self, indices: np.ndarray | int) -> np.ndarray:
        idx = np.asarray(indices, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= self.capacity):
            raise IndexError(f"SumTree index out of range [0, {self.capacity})")
        return idx

    def state_dict(self) -> dict:
        return {"capacity": self.capacity, "priorities": self.priorities}

    def load_state_dict(self, state: dict) -> None:
        if int(state["capacity"]) != self.capacity:
            raise ValueError(
                f"SumTree capacity mismatch: checkpoint {state['capacity']}, tree {self.capacity}"
            )
        self._tree[:] = 0
        self.update(np.arange(self.capacity), state["priorities"])
