"""Reward shaping by a critic's rating (Chu et al. 2023, "Lafite-RL"): r + eta * rating."""

from __future__ import annotations


def shaped_reward(reward: float, rating: int | None, eta: float) -> float:
    """The environment reward plus eta times the rating (+1 good, 0 neutral, -1 bad)."""
    if rating is None:
        return reward
    return reward + eta * rating
