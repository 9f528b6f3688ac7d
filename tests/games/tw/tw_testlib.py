"""Small TextWorld tasks of every family, and the skip mark of tests that need TextWorld."""

import importlib.util

import numpy as np
import pytest

TEXTWORLD_MISSING = importlib.util.find_spec("textworld") is None
needs_textworld = pytest.mark.skipif(
    TEXTWORLD_MISSING, reason="TextWorld is not installed: pip install 'vias[textworld]'"
)

# one small task per family: a few games each, so a test run generates them in seconds
COIN = "tw-coin:3:train=2:test=2"
TREASURE = "tw-treasure:2:train=1:test=1"
COOKING = "tw-cooking:1:train=1:test=1"
FAMILY_TASKS = (COIN, TREASURE, COOKING)


def random_walk(env, instance_seed: int, steps: int, rng: np.random.Generator):
    """(observation, info) of every step of a uniformly random walk, the reset's first."""
    observation, info = env.reset(options={"instance_seed": instance_seed})
    seen = [(observation, info)]
    for _ in range(steps):
        choice = info["admissible"][int(rng.integers(len(info["admissible"])))]
        observation, _, terminated, truncated, info = env.step(choice)
        seen.append((observation, info))
        if terminated or truncated:
            observation, info = env.reset(options={"instance_seed": instance_seed})
            seen.append((observation, info))
    return seen
