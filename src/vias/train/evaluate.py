"""The paper's evaluation protocol (Section 5.3): greedy episodes on held-out instances.

Every evaluation plays the same ``episodes`` test instances (instance seeds 0, 1, ...),
exploration off and no learning, so successive points of a learning curve are comparable.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vias.home.env import HouseholdEnv


@dataclass
class Evaluation:
    success_rate: float
    mean_return: float  # discounted: gamma ** (steps - 1) on success, 0 otherwise
    mean_length: float
    episodes: int
    optimal_length: float


Chooser = Callable[[str, dict], int]  # (observation, info) -> index into info["admissible"]


def evaluate(env: HouseholdEnv, choose: Chooser, episodes: int, gamma: float) -> Evaluation:
    successes, returns, lengths, optimal = [], [], [], []
    for instance_seed in range(episodes):
        observation, info = env.reset(options={"instance_seed": instance_seed})
        optimal.append(info["instance"]["optimal_length"])
        done = False
        while not done:
            action = info["admissible"][choose(observation, info)]
            observation, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        successes.append(float(info["success"]))
        returns.append(gamma ** (info["steps"] - 1) if info["success"] else 0.0)
        lengths.append(info["steps"])
    return Evaluation(
        success_rate=float(np.mean(successes)),
        mean_return=float(np.mean(returns)),
        mean_length=float(np.mean(lengths)),
        episodes=episodes,
        optimal_length=float(np.mean(optimal)),
    )
